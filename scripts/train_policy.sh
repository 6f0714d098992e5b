#!/usr/bin/env bash
# Trains a shipped policy in one command (after scripts/build.sh): the training sets (Map A,
# density 0.2; no evaluation set uses their seeds), `atrs train`, the export and the learning curves.
# Usage: scripts/train_policy.sh [OUT_DIR] [POLICY]
# Environment: REGIME (default: the generator's durations)
#   default  seeds 101-103, configs/train_policy.json        -> runs/policy, data/models/atrs_policy.pt,
#            docs/training.png
#   limit    seeds 111-113 at speed factor 1.0 (initial durations at the speed limit),
#            configs/train_policy_limit.json (the tight solver preset, ADMM alone)
#            -> runs/policy_limit, data/models/atrs_policy_limit.pt, docs/training_limit.png
# Same seed and thread count reproduce the same weights; Ctrl-C checkpoints, and running the script
# again resumes.
set -euo pipefail
cd "$(dirname "$0")/.."
regime=${REGIME:-default}
case "$regime" in
  default)
    seeds=(101 102 103) sf=() config=configs/train_policy.json suffix= plot=docs/training.png
    title="atrs train (configs/train_policy.json): 10 000 episodes, counterfactual credit, rule demonstrations" ;;
  limit)
    seeds=(111 112 113) sf=(--speed-factor 1.0) config=configs/train_policy_limit.json suffix=_limit
    plot=docs/training_limit.png
    title="atrs train (configs/train_policy_limit.json): durations at the speed limit, 10 000 episodes" ;;
  *) echo "train_policy.sh: REGIME must be default or limit, not '$regime'" >&2; exit 2 ;;
esac
out=${1:-runs/policy$suffix}
policy=${2:-data/models/atrs_policy$suffix.pt}
atrs=build/apps/atrs
mkdir -p "$out"
i=0
for spec in short:200 medium:100 long:50; do
  IFS=: read -r length count <<<"$spec"
  f="$out/train_$length.json"
  [ -f "$f" ] || "$atrs" generate --map perlin --density 0.2 --length "$length" --count "$count" \
    --seed "${seeds[$i]}" "${sf[@]}" --out "$f"
  i=$((i + 1))
done
resume=()
if [ -f "$out/checkpoint.pt" ]; then resume=(--resume); fi
"$atrs" train --config "$config" --problems "$out/train_short.json" "$out/train_medium.json" \
  "$out/train_long.json" --out "$out" --threads 2 "${resume[@]}"
"$atrs" export --checkpoint "$out/checkpoint.pt" --out "$policy"
/usr/bin/python3 scripts/plot_training.py "$out/log.csv" --out "$plot" --smooth 10 --title "$title"
