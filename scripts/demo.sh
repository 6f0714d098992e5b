#!/usr/bin/env bash
# Fresh machine to the main job: installs dependencies, builds, then on two bundled Map A problem
# sets (20 short instances each: tight initial durations and the generator's default generous
# ones) compares the fixed structure (top), the heuristic re-splitter, the fixed rule and the
# general learned policy (data/models/atrs_policy.pt) with `atrs evaluate`; then the same on 20
# generated chains with durations at the speed limit and the at-limit policy; prints the tables,
# and solves one instance with the fixed structure to write a trajectory.
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/setup.sh
scripts/build.sh
mkdir -p runs/demo
# Every method runs with the same solver settings: the best fixed ones found for each regime
# (docs/BENCHMARKS.md): configs/solver_tight.json for tight durations, the defaults otherwise.
for set in tight:perlin_0.2_short_tight:configs/solver_tight.json generous:perlin_0.2_short:configs/solver.json; do
  IFS=: read -r name file solver <<<"$set"
  echo "demo: $name initial durations (data/problems/$file.json, solver settings $solver)"
  build/apps/atrs evaluate --problems "data/problems/$file.json" --solver "$solver" \
    --methods top,heuristic,rule,atrs --policy data/models/atrs_policy.pt --out "runs/demo/eval_$name"
done
# Durations at the speed limit, where re-splitting pays: 20 generated short chains (cruise at v_max),
# the at-limit policy, and the tight preset without polishing for every method (the settings that
# policy was trained on, and the fixed structure's best ADMM-alone settings there).
echo "demo: initial durations at the speed limit (20 generated chains, data/models/atrs_policy_limit.pt)"
build/apps/atrs generate --map perlin --density 0.2 --length short --count 20 --seed 131 --speed-factor 1.0 \
  --out runs/demo/limit_short.json 2>/dev/null
build/apps/atrs config --preset tight --admm-only > runs/demo/solver_limit.json
build/apps/atrs evaluate --problems runs/demo/limit_short.json --solver runs/demo/solver_limit.json \
  --methods top,heuristic,rule,atrs --policy data/models/atrs_policy_limit.pt --out runs/demo/eval_limit
echo "demo: results in runs/demo/eval_{tight,generous,limit}/{results.json,instances.csv,table.md,convergence.csv}"
status=0
build/apps/atrs plan --problem data/problems/perlin_0.2_short.json --index 0 --config configs/solver.json \
  --out runs/demo/trajectory.json >/dev/null || status=$?
# Exit status 3 means "solved without success" (a result), anything else is an error.
if [ "$status" -ne 0 ] && [ "$status" -ne 3 ]; then exit "$status"; fi
echo "demo: trajectory of problem 0 written to runs/demo/trajectory.json"
