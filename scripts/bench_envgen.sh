#!/usr/bin/env bash
# Generation time per stage and fixed-structure solver success for every map kind, density and
# length class. Prints a markdown table (for docs/BENCHMARKS.md). Sets go to runs/bench_envgen/.
# Usage: scripts/bench_envgen.sh [COUNT]   (default 50 instances per setting; after scripts/build.sh)
#        PLAN_ONLY=1 scripts/bench_envgen.sh [COUNT]   re-solve the sets of an earlier run (generation
#        columns then show "-")
set -euo pipefail
cd "$(dirname "$0")/.."
count=${1:-50}
atrs=build/apps/atrs
dir=runs/bench_envgen
mkdir -p "$dir"
echo "| map | density | length | generated | generation wall (s): map / instances | A* / corridors CPU (s) | TOP success | mean iterations (successful) |"
echo "|---|---|---|---|---|---|---|---|"
for setting in "perlin 0.2" "perlin 0.3" "perlin 0.4" "forest -" "maze -"; do
  set -- $setting
  kind=$1 density=$2
  for length in short medium long; do
    file="$dir/${kind}_${density}_${length}.json"
    args=(--map "$kind" --length "$length" --count "$count" --seed 1 --out "$file")
    [ "$density" != - ] && args+=(--density "$density")
    if [ -n "${PLAN_ONLY:-}" ] && [ -f "$file" ]; then
      summary=$("$atrs" plan --problem "$file" | tail -1 || true)
      succ=$(echo "$summary" | sed -n 's/summary: \([0-9]*\) of \([0-9]*\).*/\1\/\2/p')
      its=$(echo "$summary" | sed -n 's/.*mean iterations \([0-9]*\), of the successful \([0-9]*\)/\1 (\2)/p')
      echo "| $kind | $density | $length | - | - | - | $succ | $its |"
      continue
    fi
    log=$("$atrs" generate "${args[@]}" 2>&1 >/dev/null | tr '\r' '\n')
    map_s=$(echo "$log" | sed -n 's/.*(\([0-9.]*\) s)$/\1/p' | head -1)
    gen=$(echo "$log" | sed -n 's/.*wrote \([0-9]*\) problems.*instances \([0-9.]*\) s wall, A\* \([0-9.]*\) s, corridors \([0-9.]*\) s.*/\1 \2 \3 \4/p')
    set -- $gen
    n=$1 inst=$2 astar=$3 corr=$4
    summary=$("$atrs" plan --problem "$file" | tail -1 || true)
    succ=$(echo "$summary" | sed -n 's/summary: \([0-9]*\) of \([0-9]*\).*/\1\/\2/p')
    its=$(echo "$summary" | sed -n 's/.*mean iterations \([0-9]*\), of the successful \([0-9]*\)/\1 (\2)/p')
    echo "| $kind | $density | $length | $n/$count | $map_s / $inst | $astar / $corr | $succ | $its |"
  done
done
