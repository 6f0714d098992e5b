#!/usr/bin/env bash
# One policy in every regime: held-out instances at several initial-duration regimes (speed
# factors), each evaluated in both solver modes, ADMM alone (the paper's comparison) and polished
# (what users run), against the fixed structure TOP with the same solver settings.
# Usage: scripts/eval_regimes.sh [COUNT] [POLICY]   (after scripts/build.sh; default 50, the shipped policy)
# Environment: DIR (default runs/regimes), FACTORS (default "0.6 0.8 1.0"), MODES (default
# "admm polished"), METHODS (default top,rule,atrs), CONFIG (training settings whose decision
# cadence, observation and demo.rule, the rule method, are used; default the shipped policy's
# configs/train_policy.json, so that the rule column is its teacher). Map A and Maps B/C run side
# by side, one per core, each single-threaded, so that times compare like with like.
# Sets: Map A densities 0.2 / 0.3 / 0.4 x short / medium / long (seeds 201-209), Map B forest
# (211-213) and Map C maze (221-223): the held-out seeds of scripts/eval_paper_table.sh, unused
# by every training command; the same seeds at every speed factor (same corridors, other durations).
# Solver per regime, each the fixed structure's best: the tight preset at speed factor >= 0.95,
# the defaults below, in one `atrs evaluate --modes` run per regime and map group: `admm` is that
# preset with stop.polish off (the ADMM alone), `polished` the preset as shipped.
# Output: DIR/sf<F>/eval_{a,bc}/<mode>/ (atrs evaluate's files), DIR/table.md (scripts/regime_table.py:
# per setting and run, the mean with failures at the cap, the mean over both-solved, the median) and
# DIR/table_compact.md (--compact, the one in docs/BENCHMARKS.md).
set -euo pipefail
cd "$(dirname "$0")/.."
count=${1:-50}
policy=${2:-data/models/atrs_policy.pt}
atrs=build/apps/atrs
dir=${DIR:-runs/regimes}
factors=${FACTORS:-0.6 0.8 1.0}
modes=${MODES-admm polished}  # MODES="" only generates the sets
methods=${METHODS:-top,rule,atrs}
config=${CONFIG:-configs/train_policy.json}
mkdir -p "$dir"
dirs=()
labels=()
for sf in $factors; do
  sets_a=() sets_bc=()
  seed=201
  for density in 0.2 0.3 0.4; do
    for length in short medium long; do
      f="$dir/sf$sf/perlin_${density}_${length}.json"
      sets_a+=("$f")
      mkdir -p "$dir/sf$sf"
      [ -f "$f" ] || "$atrs" generate --map perlin --density "$density" --length "$length" --count "$count" \
        --seed "$seed" --speed-factor "$sf" --out "$f" 2>/dev/null &
      seed=$((seed + 1))
    done
    wait
  done
  for kind in forest:211 maze:221; do
    k=${kind%%:*} s=${kind##*:}
    for length in short medium long; do
      f="$dir/sf$sf/${k}_${length}.json"
      sets_bc+=("$f")
      [ -f "$f" ] || "$atrs" generate --map "$k" --length "$length" --count "$count" --seed "$s" \
        --speed-factor "$sf" --out "$f" 2>/dev/null &
      s=$((s + 1))
    done
    wait
  done
  preset=default
  if awk "BEGIN { exit !($sf >= 0.95) }"; then preset=tight; fi
  [ -n "$modes" ] || continue
  out="$dir/sf$sf"
  "$atrs" config --preset "$preset" > "$out/solver.json"  # each mode sets its stop.polish
  echo "eval_regimes.sh: speed factor $sf, modes $modes ($preset preset)" >&2
  "$atrs" evaluate --problems "${sets_a[@]}" --methods "$methods" --policy "$policy" --config "$config" \
    --solver "$out/solver.json" --modes "${modes// /,}" --out "$out/eval_a" 2>"$out/eval_a.log" &
  "$atrs" evaluate --problems "${sets_bc[@]}" --methods "$methods" --policy "$policy" --config "$config" \
    --solver "$out/solver.json" --modes "${modes// /,}" --out "$out/eval_bc" 2>"$out/eval_bc.log" &
  wait
  for mode in $modes; do
    dirs+=("$out/eval_a/$mode" "$out/eval_bc/$mode")
    labels+=(--label "sf $sf $mode" --label "sf $sf $mode")
  done
done
[ ${#dirs[@]} -gt 0 ] || exit 0
/usr/bin/python3 scripts/regime_table.py "${labels[@]}" "${dirs[@]}" > "$dir/table.md"
/usr/bin/python3 scripts/regime_table.py --compact "${labels[@]}" "${dirs[@]}" | tee "$dir/table_compact.md"
if [[ ",$methods," == *,rule,* ]]; then
  /usr/bin/python3 scripts/regime_table.py --method rule "${labels[@]}" "${dirs[@]}" > "$dir/table_rule.md"
fi
