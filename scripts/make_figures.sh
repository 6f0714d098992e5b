#!/usr/bin/env bash
# Renders docs/problem_{perlin,forest,maze}.png: top and side view of a map, the front-end path,
# the corridors and the CADMM trajectory coloured by segment density. Inputs are regenerated in
# runs/figures/ (maps are tens of MB, not tracked). Usage: scripts/make_figures.sh (after build)
set -euo pipefail
cd "$(dirname "$0")/.."
atrs=build/apps/atrs
dir=runs/figures
mkdir -p "$dir" docs
# Pictures show the converged optimum: same settings as configs/solver.json, larger iteration cap.
sed 's/"max_iterations": [0-9]*/"max_iterations": 30000/' configs/solver.json > "$dir/solver.json"
for kind in perlin forest maze; do
  length=medium
  "$atrs" generate --map "$kind" --density 0.2 --length "$length" --count 1 --seed 3 \
    --out "$dir/$kind.json" --map-out "$dir/$kind.ply" 2>/dev/null
  "$atrs" plan --problem "$dir/$kind.json" --index 0 --config "$dir/solver.json" --out "$dir/${kind}_traj.json" > "$dir/${kind}_plan.txt" || true
  /usr/bin/python3 scripts/plot_problem.py --problems "$dir/$kind.json" --index 0 --map "$dir/$kind.ply" \
    --trajectory "$dir/${kind}_traj.json" --out "docs/problem_$kind.png" --dpi 110
  echo "docs/problem_$kind.png: $(grep -E 'status|iterations' "$dir/${kind}_plan.txt" | head -2 | tr '\n' ' ')"
done
