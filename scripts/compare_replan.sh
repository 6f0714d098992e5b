#!/usr/bin/env bash
# Replanning latency of the shipped policy against the fixed structure, interleaved: the seven
# runs of scripts/bench_replan.sh (Maps A and B seeds 1-3, Map C seed 1; 80 cycles, horizon 10 m,
# configs/solver_tight.json), each run REPEATS times (default 3) with --method atrs and --method top
# alternating, so that both see the same machine state. Prints per run the median over repeats of
# each method's median cycle latency, their ratio, failed cycles and splits. After scripts/build.sh.
# Usage: scripts/compare_replan.sh     REPEATS=5 POLICY=other.pt DIR=runs/other scripts/compare_replan.sh
set -euo pipefail
cd "$(dirname "$0")/.."
atrs=build/apps/atrs
policy=${POLICY:-data/models/atrs_policy.pt}
dir=${DIR:-runs/compare_replan}
repeats=${REPEATS:-3}
mkdir -p "$dir"
for run in perlin:1 perlin:2 perlin:3 forest:1 forest:2 forest:3 maze:1; do
  map=${run%%:*} seed=${run##*:}
  extra=()
  [ "$map" = perlin ] && extra=(--density 0.2)
  for r in $(seq 1 "$repeats"); do
    for m in atrs top; do
      "$atrs" replan --map "$map" --seed "$seed" "${extra[@]}" --horizon 10 --cycles 80 --method "$m" \
        --policy "$policy" -c configs/solver_tight.json --out "$dir/${m}_${map}_${seed}_$r" > /dev/null 2>&1
    done
  done
done
/usr/bin/python3 - "$dir" "$repeats" <<'PY'
import json, statistics, sys
d, repeats = sys.argv[1], int(sys.argv[2])
print("| run | ATRS median latency (ms) | TOP (ms) | ATRS / TOP | failed cycles ATRS / TOP | ATRS splits | ATRS inference median (ms) |")
print("|---|---|---|---|---|---|---|")
ratios = []
for run in ["perlin_1", "perlin_2", "perlin_3", "forest_1", "forest_2", "forest_3", "maze_1"]:
    s = {m: [json.load(open(f"{d}/{m}_{run}_{r}/summary.json")) for r in range(1, repeats + 1)] for m in ("atrs", "top")}
    med = {m: statistics.median(x["latency_ms_median"] for x in s[m]) for m in s}
    ratios.append(med["atrs"] / med["top"])
    fail = {m: sum(x["failed_cycles"] for x in s[m]) for m in s}
    print(f"| {run} | {med['atrs']:.2f} | {med['top']:.2f} | {ratios[-1]:.2f} | {fail['atrs']} / {fail['top']} | "
          f"{sum(x['splits'] for x in s['atrs'])} | {statistics.median(x['stage_ms_median']['inference'] for x in s['atrs']):.2f} |")
print(f"\nATRS / TOP median latency: {min(ratios):.2f}-{max(ratios):.2f} over the runs, median {statistics.median(ratios):.2f}")
PY
