#!/usr/bin/env bash
# Fresh machine to the main job: installs dependencies, builds, then on two bundled Map A problem
# sets (20 short instances each: tight initial durations and the generator's default generous
# ones) compares the fixed structure (top), the heuristic
# re-splitter, the fixed rule and the shipped learned policy (data/models/atrs_policy.pt) with
# `atrs evaluate`, prints the tables, and solves one instance with the fixed structure to write a
# trajectory.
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
echo "demo: results in runs/demo/eval_{tight,generous}/{results.json,instances.csv,table.md,convergence.csv}"
status=0
build/apps/atrs plan --problem data/problems/perlin_0.2_short.json --index 0 --config configs/solver.json \
  --out runs/demo/trajectory.json >/dev/null || status=$?
# Exit status 3 means "solved without success" (a result), anything else is an error.
if [ "$status" -ne 0 ] && [ "$status" -ne 3 ]; then exit "$status"; fi
echo "demo: trajectory of problem 0 written to runs/demo/trajectory.json"
