#!/usr/bin/env bash
# The paper's Table II / Fig. 8 comparison on held-out instances: Map A at densities 0.2/0.3/0.4 x
# short/medium/long, plus Map B (forest) and Map C (maze), COUNT instances each (default 100),
# every method in one `atrs evaluate` run per solver mode, then the pictures and the tables. Seeds
# 201-209 (Map A), 211-213 (forest), 221-223 (maze) are not used by any training command in the docs.
# Usage: scripts/eval_paper_table.sh [COUNT] [POLICY]   (after scripts/build.sh)
# Environment: SPEED_FACTOR (initial durations, cruise speed as a fraction of v_max; default the
# generator's 0.6; the tight regime of docs/BENCHMARKS.md uses 0.9), DIR (output directory,
# default runs/paper_table), LIMIT (evaluate only the first LIMIT instances of each set),
# METHODS (default top,heuristic,rule,atrs,atrs-noinflation), MODES (solver modes, default "admm
# polished": the ADMM alone, the paper's comparison, and polished, what users run; atrs evaluate
# --modes), SOLVER (solver settings JSON for every method, e.g. configs/solver_tight.json: the best
# fixed settings found for tight durations; its stop.polish is set by the mode), PRESET (instead of
# SOLVER: a preset of `atrs config --preset NAME`, written to DIR/solver.json; the at-limit regime
# uses PRESET=tight SPEED_FACTOR=1.0 and data/models/atrs_policy_limit.pt),
# CONFIG (training settings whose decision cadence and demo.rule, the rule method, are used; the
# policy's own training config, so that the rule column is its teacher; default: the built-in
# settings, whose cadence and rule are configs/train_policy.json's).
# Output: DIR/eval_{a,bc}/<mode>/ (atrs evaluate's files: table.md gives each method's mean with
# failures at the cap, mean over the instances every method solves, and median), their pictures in
# fig/, and DIR/table_<mode>.md (scripts/regime_table.py: ATRS against TOP per setting).
# The Map A evaluation starts as soon as its sets exist, while Maps B and C are generated.
set -euo pipefail
cd "$(dirname "$0")/.."
count=${1:-100}
policy=${2:-data/models/atrs_policy.pt}
atrs=build/apps/atrs
dir=${DIR:-runs/paper_table}
sf=()
if [ -n "${SPEED_FACTOR:-}" ]; then sf=(--speed-factor "$SPEED_FACTOR"); fi
mkdir -p "$dir"
config=()
if [ -n "${CONFIG:-}" ]; then config=(--config "$CONFIG"); fi
solver=()
if [ -n "${SOLVER:-}" ]; then solver=(--solver "$SOLVER"); fi
if [ -n "${PRESET:-}" ]; then
  if [ -n "${SOLVER:-}" ]; then echo "eval_paper_table.sh: PRESET and SOLVER are exclusive" >&2; exit 2; fi
  "$atrs" config --preset "$PRESET" > "$dir/solver.json"
  solver=(--solver "$dir/solver.json")
fi
sets_a=()
sets_bc=()
seed=201
for density in 0.2 0.3 0.4; do
  for length in short medium long; do
    f="$dir/perlin_${density}_${length}.json"
    [ -f "$f" ] || "$atrs" generate --map perlin --density "$density" --length "$length" --count "$count" \
      --seed "$seed" "${sf[@]}" --out "$f" 2>/dev/null
    sets_a+=("$f")
    seed=$((seed + 1))
  done
done
# Two single-threaded evaluations side by side (Map A; Maps B and C), one per core.
methods=${METHODS:-top,heuristic,rule,atrs,atrs-noinflation}
limit=${LIMIT:-0}
modes=${MODES:-admm polished}
modes=${modes// /,}
"$atrs" evaluate --problems "${sets_a[@]}" --methods "$methods" --policy "$policy" --limit "$limit" "${config[@]}" "${solver[@]}" --modes "$modes" --out "$dir/eval_a" 2>"$dir/eval_a.log" &
for kind in forest:211 maze:221; do
  k=${kind%%:*}
  s=${kind##*:}
  for length in short medium long; do
    f="$dir/${k}_${length}.json"
    [ -f "$f" ] || "$atrs" generate --map "$k" --length "$length" --count "$count" --seed "$s" "${sf[@]}" --out "$f" 2>/dev/null
    sets_bc+=("$f")
    s=$((s + 1))
  done
done
"$atrs" evaluate --problems "${sets_bc[@]}" --methods "$methods" --policy "$policy" --limit "$limit" "${config[@]}" "${solver[@]}" --modes "$modes" --out "$dir/eval_bc" 2>"$dir/eval_bc.log" &
wait
for mode in ${modes//,/ }; do
  /usr/bin/python3 scripts/plot_eval.py "$dir/eval_a/$mode" --out "$dir/eval_a/$mode/fig" --title "Map A (held-out), $mode"
  /usr/bin/python3 scripts/plot_eval.py "$dir/eval_bc/$mode" --out "$dir/eval_bc/$mode/fig" \
    --title "Maps B and C (never seen in training), $mode"
  if [[ ",$methods," == *,top,* && ",$methods," == *,atrs,* ]]; then
    /usr/bin/python3 scripts/regime_table.py --label "Map A" --label "Maps B and C" "$dir/eval_a/$mode" "$dir/eval_bc/$mode" \
      > "$dir/table_$mode.md"
  fi
done
