#!/usr/bin/env bash
# Trains the shipped policy in one command (after scripts/build.sh): the training sets (Map A,
# density 0.2, seeds 101-103: no evaluation set uses them), `atrs train` with
# configs/train_policy.json, the export and the learning curves.
# Usage: scripts/train_policy.sh [OUT_DIR] [POLICY]   (defaults: runs/policy, data/models/atrs_policy.pt)
# Same seed and thread count reproduce the same weights; Ctrl-C checkpoints, and running the script
# again resumes.
set -euo pipefail
cd "$(dirname "$0")/.."
out=${1:-runs/policy}
policy=${2:-data/models/atrs_policy.pt}
atrs=build/apps/atrs
mkdir -p "$out"
for spec in short:101:200 medium:102:100 long:103:50; do
  IFS=: read -r length seed count <<<"$spec"
  f="$out/train_$length.json"
  [ -f "$f" ] || "$atrs" generate --map perlin --density 0.2 --length "$length" --count "$count" --seed "$seed" --out "$f"
done
resume=()
if [ -f "$out/checkpoint.pt" ]; then resume=(--resume); fi
"$atrs" train --config configs/train_policy.json --problems "$out/train_short.json" "$out/train_medium.json" \
  "$out/train_long.json" --out "$out" --threads 2 "${resume[@]}"
"$atrs" export --checkpoint "$out/checkpoint.pt" --out "$policy"
/usr/bin/python3 scripts/plot_training.py "$out/log.csv" --out docs/training.png --smooth 10 \
  --title "atrs train (configs/train_policy.json): 10 000 episodes, counterfactual credit, rule demonstrations"
