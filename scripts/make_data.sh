#!/usr/bin/env bash
# Regenerates the bundled problem sets in data/problems/ (deterministic: same files every run).
# Usage: scripts/make_data.sh              (after scripts/build.sh)
#        scripts/make_data.sh legacy DIR   the same instances from the front end before short-piece
#                                          removal and the duration floor (tiny, stiff segments kept;
#                                          the solver-side measurements of docs/BENCHMARKS.md use them)
#        scripts/make_data.sh draw2 DIR    a second draw: seeds 2 (and 52 for the tight set)
set -euo pipefail
cd "$(dirname "$0")/.."
atrs=build/apps/atrs
out=data/problems
legacy=()
seed=1
tight_seed=51
if [ "${1:-}" = legacy ]; then
  out=${2:?usage: scripts/make_data.sh legacy DIR}
  legacy=(--min-piece 0 --duration-ratio 0)
elif [ "${1:-}" = draw2 ]; then
  out=${2:?usage: scripts/make_data.sh draw2 DIR}
  seed=2
  tight_seed=52
fi
mkdir -p "$out"
for kind in perlin forest maze; do
  for length in short medium long; do
    case $length in short|medium) count=20 ;; long) count=10 ;; esac
    name=$kind
    [ "$kind" = perlin ] && name=perlin_0.2
    echo "== $name $length ($count)"
    "$atrs" generate --map "$kind" --density 0.2 --length "$length" --count "$count" --seed "$seed" \
      "${legacy[@]}" --out "$out/${name}_${length}.json"
  done
done
# Tight initial durations (cruise at 0.9 v_max): the regime where re-splitting with inflation pays.
echo "== perlin_0.2 short, tight (20)"
"$atrs" generate --map perlin --density 0.2 --length short --count 20 --seed "$tight_seed" --speed-factor 0.9 \
  "${legacy[@]}" --out "$out/perlin_0.2_short_tight.json"
du -sh "$out"
