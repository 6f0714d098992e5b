#!/usr/bin/env bash
# The paper's Table II / Fig. 8 comparison on held-out instances: Map A at densities 0.2/0.3/0.4 x
# short/medium/long, plus Map B (forest) and Map C (maze), COUNT instances each (default 100),
# every method in one `atrs evaluate` run, then the pictures. Seeds 201-209 (Map A), 211-213
# (forest), 221-223 (maze) are not used by any training command in the docs.
# Usage: scripts/eval_paper_table.sh [COUNT] [POLICY]   (after scripts/build.sh)
set -euo pipefail
cd "$(dirname "$0")/.."
count=${1:-100}
policy=${2:-data/models/atrs_policy.pt}
atrs=build/apps/atrs
dir=runs/paper_table
mkdir -p "$dir"
sets=()
seed=201
for density in 0.2 0.3 0.4; do
  for length in short medium long; do
    f="$dir/perlin_${density}_${length}.json"
    [ -f "$f" ] || "$atrs" generate --map perlin --density "$density" --length "$length" --count "$count" \
      --seed "$seed" --out "$f" 2>/dev/null
    sets+=("$f")
    seed=$((seed + 1))
  done
done
for kind in forest:211 maze:221; do
  k=${kind%%:*}
  s=${kind##*:}
  for length in short medium long; do
    f="$dir/${k}_${length}.json"
    [ -f "$f" ] || "$atrs" generate --map "$k" --length "$length" --count "$count" --seed "$s" --out "$f" 2>/dev/null
    sets+=("$f")
    s=$((s + 1))
  done
done
"$atrs" evaluate --problems "${sets[@]}" --methods top,heuristic,atrs,atrs-noinflation --policy "$policy" \
  --out "$dir/eval"
/usr/bin/python3 scripts/plot_eval.py "$dir/eval" --out "$dir/eval/fig"
