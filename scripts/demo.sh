#!/usr/bin/env bash
# Fresh machine to a solved example: installs dependencies, builds, solves the bundled problems
# with the fixed-structure CADMM solver and prints the solver info and trajectory summary.
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/setup.sh
scripts/build.sh
mkdir -p runs/demo
build/apps/atrs plan data/examples/chains.json --config configs/solver.json --out runs/demo/trajectory.json
echo "demo: trajectory of the last problem written to runs/demo/trajectory.json"
