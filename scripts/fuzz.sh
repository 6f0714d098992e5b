#!/usr/bin/env bash
# Bounded libFuzzer campaign on the problem loader and on load-then-solve (tests/fuzz/).
#   scripts/fuzz.sh [SECONDS_PER_HARNESS]      default 90
# Builds the harnesses with clang++ -fsanitize=fuzzer,address,undefined into build-fuzz/ (a
# standalone build of the solver sources: no CMake tree, no LibTorch), starts from the seed corpus
# tests/fuzz/corpus/ (plus the problem files of tests/data/bad/problems/), and prints the
# executions and crashes of each harness. Crash inputs of the last run land in build-fuzz/crashes/; the grown
# corpus in build-fuzz/corpus-<harness>/ (not tracked). Exit status 1 if any harness crashed.
set -euo pipefail
cd "$(dirname "$0")/.."
seconds="${1:-90}"
command -v clang++ >/dev/null || { echo "fuzz: clang++ not found (scripts/setup.sh installs clang)" >&2; exit 1; }
out=build-fuzz
mkdir -p "$out/crashes"
flags=(-std=c++17 -O1 -g -fno-omit-frame-pointer -fsanitize=fuzzer,address,undefined -fno-sanitize-recover=undefined
       -DNDEBUG -Isolver/include -I/usr/include/eigen3)
srcs=(solver/src/polynomial.cpp solver/src/problem.cpp solver/src/trajectory.cpp solver/src/feasibility.cpp
      solver/src/cadmm.cpp solver/src/json_io.cpp)
status=0
for h in fuzz_problem_loader fuzz_solve; do
  if [ ! -x "$out/$h" ] || [ -n "$(find "${srcs[@]}" "tests/fuzz/$h.cpp" solver/include -newer "$out/$h" | head -1)" ]; then
    echo "fuzz: building $h"
    clang++ "${flags[@]}" "tests/fuzz/$h.cpp" "${srcs[@]}" -ltbb -o "$out/$h"
  fi
  corpus="$out/corpus-$h"
  mkdir -p "$corpus"
  cp -n tests/fuzz/corpus/* tests/data/bad/problems/*.json "$corpus/" 2>/dev/null || true
  log="$out/$h.log"
  rm -f "$out/crashes/$h-"*  # artifacts of this run only
  set +e
  ASAN_OPTIONS="detect_leaks=1:halt_on_error=1" UBSAN_OPTIONS="halt_on_error=1:print_stacktrace=1" \
    "$out/$h" "$corpus" -dict=tests/fuzz/json.dict -max_total_time="$seconds" -max_len=8192 -timeout=10 \
    -rss_limit_mb=2048 -artifact_prefix="$out/crashes/$h-" -print_final_stats=1 >"$log" 2>&1
  rc=$?
  set -e
  runs=$(grep -Eo 'stat::number_of_executed_units: *[0-9]+' "$log" | grep -Eo '[0-9]+$' || echo 0)
  crashes=$(ls "$out/crashes" | grep -c "^$h-" || true)
  echo "fuzz: $h: $runs executions in ${seconds} s, exit $rc, crash/timeout artifacts $crashes (log $log)"
  [ "$rc" -eq 0 ] || status=1
done
exit $status
