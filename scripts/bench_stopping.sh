#!/usr/bin/env bash
# Validation of the stopping test against reference optima (docs/BENCHMARKS.md, "Stopping and success").
#   scripts/bench_stopping.sh refs  DIR [IPOPT_MAX]   reference optima for every DIR/*.json problem
#                                                     set into DIR/references/ (Ipopt up to IPOPT_MAX
#                                                     segments, default 40; certified CADMM beyond)
#   scripts/bench_stopping.sh eval  DIR [CONFIG]      the stopping test on every set of DIR with its
#                                                     references: one markdown row per set, CSVs in
#                                                     DIR/stopping/
# data/problems with data/references is the bundled reference set:
#   scripts/bench_stopping.sh eval data/problems      (references looked up in data/references)
# Run after scripts/build.sh. ATRS_SOLVER_THREADS (default 1) sets the solver's thread count.
set -euo pipefail
cd "$(dirname "$0")/.."
tool=build/bench/atrs_bench_stopping
mode=${1:?usage: scripts/bench_stopping.sh refs|eval DIR [...]}
dir=${2:?problem-set directory}
refs=$dir/references
[ "$dir" = data/problems ] && refs=data/references
case $mode in
  refs)
    mkdir -p "$refs"
    for f in "$dir"/*.json; do
      name=$(basename "$f" .json)
      echo "== $name" >&2
      "$tool" reference "$f" "$refs/$name.json" --ipopt-max-segments "${3:-40}"
    done
    ;;
  eval)
    config=()
    [ -n "${3:-}" ] && config=(--config "$3")
    out=runs/stopping/$(echo "$dir" | tr / _)
    mkdir -p "$out"
    echo "| set | instances | solved | oracle met | false success | false failure | mean stop | mean oracle | stop / oracle | worst excess |"
    echo "|---|---|---|---|---|---|---|---|---|---|"
    for f in "$dir"/*.json; do
      name=$(basename "$f" .json)
      [ -f "$refs/$name.json" ] || continue
      "$tool" evaluate "$f" "$refs/$name.json" "${config[@]}" --csv "$out/$name.csv"
    done
    ;;
  *) echo "unknown mode $mode" >&2; exit 2 ;;
esac
