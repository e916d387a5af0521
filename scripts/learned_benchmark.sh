#!/usr/bin/env bash
# The learned-agents benchmark: the training matrix (PPO in the reference, phase and residual
# action modes; the residual mode with a 4-frame stack and with sb3-contrib's RecurrentPPO), 3
# seeds each (RecurrentPPO: one), then every run and both scripted baselines on the six paper scenarios and 200
# held-out random objects, and success maps of the Petri net beside a learned agent.
#   bash scripts/learned_benchmark.sh [RUNS_DIR] [OUT_DIR] [MAP_RUN]
# The matrix commands keep finished runs: after an interruption the same script goes on.
set -euo pipefail
RUNS=${1:-runs/learned}
OUT=${2:-benchmarks/learned}
MAP_RUN=${3:-ppo-residual_s0}
mkdir -p "$RUNS" "$OUT"
start=$(date +%s)
fluidgrip train-matrix --algos ppo --modes reference phase residual --seeds 0 1 2 \
    --timesteps 1000000 --out "$RUNS" --workers 2
fluidgrip train-matrix --algos ppo --modes residual --frame-stacks 4 --seeds 0 1 2 \
    --timesteps 500000 --out "$RUNS" --workers 2
# RecurrentPPO trains at ~200 env-steps/s here (PPO: ~2000): one seed, 1e5 steps
fluidgrip train-matrix --algos rppo --modes residual --seeds 0 \
    --timesteps 100000 --out "$RUNS"
trained=$(date +%s)
fluidgrip benchmark --runs "$RUNS"/*_s[0-9] --heldout 200 --out "$OUT" --workers 2
benched=$(date +%s)
fluidgrip sweep --policy petri-net --policy "$RUNS/$MAP_RUN/model.zip" --out "$OUT/maps" \
    --workers 2 --no-progress
end=$(date +%s)
echo "wall: training $((trained - start)) s, benchmark $((benched - trained)) s, maps $((end - benched)) s"
