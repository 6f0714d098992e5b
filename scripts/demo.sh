#!/usr/bin/env bash
# Fresh machine to the main job: installs dependencies, builds, then on a bundled Map A problem set
# compares the fixed structure (top), the heuristic re-splitter and the shipped learned policy
# (data/models/atrs_policy.pt) with `atrs evaluate`, prints the table, and solves one instance with
# the fixed structure to write a trajectory.
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/setup.sh
scripts/build.sh
mkdir -p runs/demo
build/apps/atrs evaluate --problems data/problems/perlin_0.2_short.json data/problems/perlin_0.2_medium.json \
  --methods top,heuristic,atrs --policy data/models/atrs_policy.pt --out runs/demo/eval
echo "demo: results in runs/demo/eval/{results.json,instances.csv,table.md,convergence.csv}"
status=0
build/apps/atrs plan --problem data/problems/perlin_0.2_short.json --index 0 --config configs/solver.json \
  --out runs/demo/trajectory.json >/dev/null || status=$?
# Exit status 3 means "solved without success" (a result), anything else is an error.
if [ "$status" -ne 0 ] && [ "$status" -ne 3 ]; then exit "$status"; fi
echo "demo: trajectory of problem 0 written to runs/demo/trajectory.json"
