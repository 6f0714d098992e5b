#!/usr/bin/env bash
# Fresh machine to green: installs dependencies, builds, runs every test through CTest.
#   scripts/test.sh              Release build in build/, the whole suite
#   scripts/test.sh --sanitize   AddressSanitizer + UndefinedBehaviorSanitizer build in
#                                build-sanitize/ (benchmarks off), the whole suite under it
# Sanitizer options and why (docs/ROBUSTNESS.md):
#   detect_leaks=0              LibTorch, oneTBB and OpenMP keep process-lifetime allocations
#                               (thread pools, registries) that LeakSanitizer reports as leaks
#   halt_on_error / abort       any ASan or UBSan finding fails the test that triggered it
set -euo pipefail
cd "$(dirname "$0")/.."
mode=release
for arg in "$@"; do
  case "$arg" in
    --sanitize) mode=sanitize ;;
    *) echo "usage: scripts/test.sh [--sanitize]" >&2; exit 2 ;;
  esac
done
scripts/setup.sh
if [ "$mode" = release ]; then
  scripts/build.sh
  cd build
  ctest --output-on-failure -j "$(nproc)" --timeout 900
  exit 0
fi

flags="-fsanitize=address,undefined -fno-sanitize-recover=undefined -fno-omit-frame-pointer"
# The Python module is left out: an ASan-instrumented extension cannot load into an uninstrumented
# interpreter without preloading the runtime.
cmake -S . -B build-sanitize -DCMAKE_BUILD_TYPE=RelWithDebInfo -DATRS_BUILD_BENCHMARKS=OFF -DATRS_BUILD_PYTHON=OFF \
  -DCMAKE_CXX_FLAGS_RELWITHDEBINFO="-O1 -g" -DCMAKE_CXX_FLAGS="$flags" \
  -DCMAKE_EXE_LINKER_FLAGS="-fsanitize=address,undefined" \
  -DCMAKE_SHARED_LINKER_FLAGS="-fsanitize=address,undefined" > build-sanitize-configure.log 2>&1 ||
  { cat build-sanitize-configure.log; exit 1; }
rm -f build-sanitize-configure.log
cmake --build build-sanitize -j "$(nproc)"
export ASAN_OPTIONS="detect_leaks=0:halt_on_error=1:abort_on_error=0:strict_string_checks=1:detect_stack_use_after_return=0"
export UBSAN_OPTIONS="halt_on_error=1:print_stacktrace=1"
cd build-sanitize
ctest --output-on-failure -j "$(nproc)" --timeout 1800
