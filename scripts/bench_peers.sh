#!/usr/bin/env bash
# ATRS against Ipopt and cvxopt on the same sampled problem (docs/BENCHMARKS.md, "Peers").
#   scripts/bench_peers.sh [--limit L] [--repeats R] [--peer-repeats R] [SET.json ...]
# Defaults: the nine bundled sets data/problems/{perlin_0.2,forest,maze}_{short,medium,long}.json,
# the first 10 instances of each; ATRS best of 3 wall times, Ipopt and cvxopt best of 1.
# Step 1, atrs_bench_peers: ATRS (CadmmSettings{}, 1 thread) and Ipopt (tol 1e-8) per instance,
# and each instance's sampled problem as a cone QP, into runs/peers/. Step 2,
# scripts/bench_peers.py: cvxopt's coneqp (tolerances 1e-8) on those QPs and the merged markdown
# table (stdout and runs/peers/table.md; every instance in runs/peers/peers.csv).
# OpenBLAS (Ipopt's MUMPS, cvxopt) runs on one thread, like the solver: a single-core comparison.
# Builds build/bench/atrs_bench_peers (only that target) if it is missing; needs scripts/setup.sh's
# packages (python3-cvxopt for step 2). JOBS (default nproc) sets that build's parallelism.
set -euo pipefail
cd "$(dirname "$0")/.."
tool=build/bench/atrs_bench_peers
out=runs/peers

bench_opts=() py_opts=() sets=()
while [ $# -gt 0 ]; do
  case $1 in
    --limit|--repeats) bench_opts+=("$1" "${2:?$1 needs a value}"); shift 2 ;;
    --peer-repeats)
      bench_opts+=(--ipopt-repeats "${2:?$1 needs a value}"); py_opts+=(--repeats "$2"); shift 2 ;;
    -*) echo "bench_peers.sh: unknown option $1" >&2; exit 2 ;;
    *) sets+=("$1"); shift ;;
  esac
done
if [ ${#sets[@]} -eq 0 ]; then
  for map in perlin_0.2 forest maze; do
    for len in short medium long; do sets+=("data/problems/${map}_${len}.json"); done
  done
fi

if [ ! -x "$tool" ]; then
  if [ ! -f build/CMakeCache.txt ]; then
    cmake -S . -B build -DCMAKE_BUILD_TYPE=Release > build-configure.log 2>&1 || { cat build-configure.log; exit 1; }
    rm -f build-configure.log
  fi
  cmake --build build --target atrs_bench_peers -j "${JOBS:-$(nproc)}"
fi

export OPENBLAS_NUM_THREADS=1 OMP_NUM_THREADS=1
rm -rf "$out"
mkdir -p "$out"
echo "== ATRS and Ipopt" >&2
"$tool" "$out" "${sets[@]}" "${bench_opts[@]}" > "$out/atrs_ipopt.md"
cat "$out/atrs_ipopt.md" >&2
echo "== cvxopt" >&2
/usr/bin/python3 scripts/bench_peers.py "$out" "${py_opts[@]}" | tee "$out/table.md"
