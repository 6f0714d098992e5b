#!/usr/bin/env bash
# Fresh machine to the main job: installs dependencies, builds, then on two bundled Map A problem
# sets (20 short instances each: tight initial durations and the generator's default generous
# ones) compares the fixed structure (top), the heuristic re-splitter, the policy's teacher rule and
# the shipped learned policy (data/models/atrs_policy.pt) with `atrs evaluate`; then the same on the
# bundled chains with durations at the speed limit; prints the tables, and solves one instance with
# the fixed structure to write a trajectory.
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
    --methods top,heuristic,rule,atrs --policy data/models/atrs_policy.pt --config configs/train_policy.json \
    --out "runs/demo/eval_$name"
done
# Durations at the speed limit, where re-splitting pays: the bundled short chains generated with
# cruise at v_max (seed 121, unused in training), the same policy, and the tight preset without
# polishing for every method (the fixed structure's best ADMM-alone settings there).
echo "demo: initial durations at the speed limit (data/problems/perlin_0.2_short_limit.json)"
build/apps/atrs config --preset tight --admm-only > runs/demo/solver_limit.json
build/apps/atrs evaluate --problems data/problems/perlin_0.2_short_limit.json --solver runs/demo/solver_limit.json \
  --methods top,heuristic,rule,atrs --policy data/models/atrs_policy.pt --config configs/train_policy.json \
  --out runs/demo/eval_limit
echo "demo: results in runs/demo/eval_{tight,generous,limit}/{results.json,instances.csv,table.md,convergence.csv}"
status=0
build/apps/atrs plan --problem data/problems/perlin_0.2_short.json --index 0 --config configs/solver.json \
  --out runs/demo/trajectory.json >/dev/null || status=$?
# Exit status 3 means "solved without success" (a result), anything else is an error.
if [ "$status" -ne 0 ] && [ "$status" -ne 3 ]; then exit "$status"; fi
echo "demo: trajectory of problem 0 written to runs/demo/trajectory.json"
