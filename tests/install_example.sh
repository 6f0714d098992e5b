#!/usr/bin/env bash
# Installs the already-built tree into a scratch prefix, builds examples/minimal out of tree against
# it with find_package(atrs), and plans a bundled problem with the shipped policy.
# Usage: install_example.sh BUILD_DIR SOURCE_DIR WORK_DIR [CXX_FLAGS [EXE_LINKER_FLAGS]]
# The flags are the parent build's: a sanitizer build (scripts/test.sh --sanitize) must build the
# example with the same -fsanitize flags, or the ASan runtime is not loaded first and it crashes.
set -euo pipefail
build=$1 src=$2 work=$3 cxxflags=${4:-} ldflags=${5:-}
rm -rf "$work"
mkdir -p "$work"
cmake --install "$build" --prefix "$work/prefix" > "$work/install.log"
# The public headers must not pull in LibTorch, oneTBB or nlohmann.
if grep -rEn '#include *[<"](torch|ATen|c10|tbb|oneapi|nlohmann)' "$work/prefix/include"; then
  echo "install_example: a heavy dependency leaks into the installed headers" >&2
  exit 1
fi
# Only Eigen may be needed at find_package time: no Torch/TBB/nlohmann prefix is passed here.
cmake -S "$src/examples/minimal" -B "$work/build" -DCMAKE_BUILD_TYPE=Release \
  -DCMAKE_PREFIX_PATH="$work/prefix" -DCMAKE_CXX_FLAGS="$cxxflags" -DCMAKE_EXE_LINKER_FLAGS="$ldflags" \
  > "$work/configure.log" || { cat "$work/configure.log"; exit 1; }
cmake --build "$work/build" > "$work/build.log" || { cat "$work/build.log"; exit 1; }
cd "$work"
./build/atrs_minimal prefix/share/atrs/problems/perlin_0.2_short.json 0 prefix/share/atrs/models/atrs_policy.pt
test "$(head -1 trajectory.csv)" = "t,px,py,pz,vx,vy,vz,ax,ay,az,jx,jy,jz"
test "$(wc -l < trajectory.csv)" -gt 10
grep -q '"format": *"atrs-trajectory/1"' trajectory.json
# (atrs_minimal also replans 8 cycles with atrs::Replanner and fails if one cycle fails)
# The Python module, imported from the install prefix alone.
module=$(find "$work/prefix" -name 'atrs.cpython-*.so' | head -1)
if [ -n "$module" ]; then
  PYTHONPATH=$(dirname "$module") /usr/bin/python3 -c "
import atrs
r = atrs.solve(atrs.load_problem_set('prefix/share/atrs/problems/perlin_0.2_short.json')[0])
assert r['success'], r
print('install_example: python module from the prefix solved in', r['iterations'], 'iterations')"
fi
echo "install_example: ok"
