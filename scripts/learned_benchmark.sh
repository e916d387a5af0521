#!/usr/bin/env bash
# The learned-agents benchmark on FluidGrip-v4: the residual PPO (it corrects the Petri net's
# references; baselines/hyperparams/ppo_residual.yml) and the residual RecurrentPPO on 3 seeds
# each, then every run and both scripted baselines on the six paper scenarios and 200 held-out
# random objects, every PPO checkpoint on the same objects, and success maps of the Petri net
# beside a learned agent. The other agent kinds (PPO in the reference and phase modes, a
# 4-frame stack) were trained on FluidGrip-v3: benchmarks/learned/v3/README.md has them.
# FluidGrip-v5's benchmark is made by the commands in benchmarks/learned/v5/README.md.
#   bash scripts/learned_benchmark.sh [RUNS_DIR] [OUT_DIR] [MAP_RUN]
# The matrix keeps finished runs: after an interruption the same script goes on. OUT_DIR is a
# folder of runs/ unless named (benchmarks/learned for the committed results); the benchmark
# in it is replaced on every run of the script.
set -euo pipefail
RUNS=${1:-runs/learned-v4}
OUT=${2:-runs/learned-v4-benchmark}
MAP_RUN=${3:-ppo-residual_s0}
mkdir -p "$RUNS" "$OUT"
start=$(date +%s)
fluidgrip train-matrix --env FluidGrip-v4 --algos ppo --modes residual --seeds 0 1 2 \
    --timesteps 2000000 --out "$RUNS" --workers 2
fluidgrip train-matrix --env FluidGrip-v4 --algos rppo --modes residual --seeds 0 1 2 \
    --timesteps 100000 --out "$RUNS" --workers 2
trained=$(date +%s)
fluidgrip benchmark --env FluidGrip-v4 --runs "$RUNS"/*_s[0-9] --heldout 200 --out "$OUT" \
    --workers 2 --overwrite
python scripts/eval_checkpoints.py "$RUNS"/ppo-residual_s[0-9] --out "$OUT"
benched=$(date +%s)
fluidgrip sweep --env FluidGrip-v4 --policy petri-net --policy "$RUNS/$MAP_RUN/model.zip" --radius-cm 0.8:2.6:20 \
    --x-cm -1.0:1.0:20 --out "$OUT/maps" --workers 2 --no-progress
end=$(date +%s)
echo "wall: training $((trained - start)) s, benchmark and checkpoints $((benched - trained)) s, maps $((end - benched)) s"
