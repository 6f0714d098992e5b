#!/usr/bin/env bash
# Fresh machine to a solved example: installs dependencies, builds, solves bundled problems with
# the fixed-structure CADMM solver and prints the solver info and trajectory summaries.
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/setup.sh
scripts/build.sh
mkdir -p runs/demo
status=0
build/apps/atrs plan --problem data/problems/perlin_0.2_short.json --index 0 --config configs/solver.json \
  --out runs/demo/trajectory.json || status=$?
# Exit status 3 means "solved without success" (a result, reported above), anything else is an error.
if [ "$status" -ne 0 ] && [ "$status" -ne 3 ]; then exit "$status"; fi
echo "demo: trajectory written to runs/demo/trajectory.json"
