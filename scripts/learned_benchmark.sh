#!/usr/bin/env bash
# Trains PPO, SAC and TD3 (3 seeds each) and benchmarks them against both scripted baselines on
# the six paper scenarios and 200 held-out random objects. Budgets sized for a 2-core machine
# without GPU: PPO 1e5 steps, SAC and TD3 3e4 steps per seed.
#   bash scripts/learned_benchmark.sh [RUNS_DIR] [OUT_DIR]
set -euo pipefail
RUNS=${1:-runs/learned}
OUT=${2:-benchmarks/learned}
mkdir -p "$RUNS" "$OUT"
start=$(date +%s)
for seed in 0 1 2; do
    fluidgrip train --algo ppo --timesteps 100000 --seed $seed --out "$RUNS/ppo_s$seed" --no-progress
    fluidgrip train --algo sac --timesteps 30000 --seed $seed --out "$RUNS/sac_s$seed" --no-progress
    fluidgrip train --algo td3 --timesteps 30000 --seed $seed --out "$RUNS/td3_s$seed" --no-progress
done
trained=$(date +%s)
fluidgrip benchmark --runs "$RUNS"/*_s* --heldout 200 --out "$OUT" --workers 2
end=$(date +%s)
{
    echo "Command: \`bash scripts/learned_benchmark.sh $RUNS $OUT\`"
    echo
    echo "Wall time: training $((trained - start)) s, evaluation $((end - trained)) s."
    echo
    for f in "$RUNS"/*_s*/train.json; do
        python -c "import json,sys; m=json.load(open('$f')); print(f\"- {m['algo']} seed {m['seed']}: {m['timesteps']} steps in {m['wall_s']:.0f} s\")"
    done
} > "$OUT/README.md"
cat "$OUT/summary.md" >> "$OUT/README.md"
