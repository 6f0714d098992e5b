#!/usr/bin/env bash
# Online replanning and offline global routes (docs/BENCHMARKS.md, "Deployment"). After
# scripts/build.sh. Prints two markdown tables; runs go to runs/bench_replan/.
#   1. `atrs replan` for 80 cycles on Map A (perlin, rho 0.2) and Map B (forest), seeds SEEDS
#      (default "1 2 3"), and Map C (maze), seed 1 only (drawing a maze route of the requested length
#      takes up to minutes: maze A* is slow); horizon 10 m, period 0.25 s, the shipped policy.
#   2. The whole ~85 m route of each run (first draw within 5 % of 85 m) with TOP, the heuristic and
#      ATRS, same solver settings (cap 2000 iterations).
#   SOLVER: solver settings for the local solves and the global routes (default
#   configs/solver_tight.json, atrs replan's built-in default; docs/BENCHMARKS.md "Deployment" has its figures;
#   configs/solver.json = the solver's general defaults).
#   BRAKING: on (default) or off, atrs replan's --braking-piece (the braking-aware start).
#   METHOD: atrs (default, with POLICY) or top / heuristic, atrs replan's --method for the cycles
#   (the global-route table runs all three either way).
# Usage: scripts/bench_replan.sh     SEEDS="1 2 3 4 5" POLICY=other.pt DIR=runs/other SOLVER=configs/solver.json scripts/bench_replan.sh
set -euo pipefail
cd "$(dirname "$0")/.."
atrs=${ATRS:-build/apps/atrs}  # ATRS=path: another build (e.g. the previous main) for a side-by-side run
policy=${POLICY:-data/models/atrs_policy.pt}
dir=${DIR:-runs/bench_replan}
seeds=${SEEDS:-1 2 3}
solver=${SOLVER:-configs/solver_tight.json}
braking=${BRAKING:-on}
method=${METHOD:-atrs}
mkdir -p "$dir"
for setting in "perlin 0.2" "forest -" "maze -"; do
  set -- $setting
  run_seeds=$seeds
  [ "$1" = maze ] && run_seeds=$(echo $seeds | cut -d' ' -f1)
  for seed in $run_seeds; do
    args=(replan --map "$1" --seed "$seed" --horizon 10 --cycles 80 --method "$method" --policy "$policy" -c "$solver" --braking-piece "$braking" --out "$dir/$1_$seed")
    [ "$2" != - ] && args+=(--density "$2")
    "$atrs" "${args[@]}" > /dev/null 2>&1
  done
done
/usr/bin/python3 - "$dir" $seeds <<'PY'
import json, sys
d, seeds = sys.argv[1], sys.argv[2:]
maps = [("perlin", "A (perlin, ρ = 0.2)"), ("forest", "B (forest)"), ("maze", "C (maze)")]
print("| map | seed | cycles | failed | braking pieces | splits | latency median (ms) | p99 (ms) | max (ms) | CPU median / p99 (ms) | A* / corridors / solve / inference median (ms) |")
print("|---|---|---|---|---|---|---|---|---|---|---|")
runs = {}
for k, name in maps:
    for s in seeds:
        if k == "maze" and s != seeds[0]:
            continue
        j = json.load(open(f"{d}/{k}_{s}/summary.json"))
        runs[(k, s)] = j
        st = j["stage_ms_median"]
        print(f"| {name} | {s} | {j['cycles']} | {j['failed_cycles']} | {j.get('braking_piece_cycles', 0)} | {j['splits']} | {j['latency_ms_median']:.2f} | "
              f"{j['latency_ms_p99']:.2f} | {j['latency_ms_max']:.2f} | {j['latency_cpu_ms_median']:.2f} / {j['latency_cpu_ms_p99']:.2f} | "
              f"{st['astar']:.2f} / {st['corridor']:.2f} / {st['solve']:.2f} / {st['inference']:.2f} |")
print()
print("| map | seed | route (m) | segments | TOP iterations | heuristic iterations (splits) | ATRS iterations (splits) | TOP / ATRS time (ms) |")
print("|---|---|---|---|---|---|---|---|")
def it(r):
    return f"{r['iterations']}{'' if r['success'] else ' (fail)'}"
for k, name in maps:
    for s in seeds:
        if (k, s) not in runs:
            continue
        g = runs[(k, s)]["global"]
        print(f"| {name} | {s} | {g['length_m']:.1f} | {g['segments']} | {it(g['top'])} | {it(g['heuristic'])} ({g['heuristic']['splits']}) | "
              f"{it(g['atrs'])} ({g['atrs']['splits']}) | {g['top']['total_ms']:.1f} / {g['atrs']['total_ms']:.1f} |")
PY
