#!/usr/bin/env bash
# Bounded libFuzzer campaign on the parsers that face user files (tests/fuzz/):
#   scripts/fuzz.sh [SECONDS_PER_HARNESS] [HARNESS...]      default 90 s, every harness
# Harnesses: fuzz_problem_loader (problem sets), fuzz_solve (load, then solve), fuzz_ply (PLY point
# clouds, then voxelize), fuzz_settings (solver and training settings JSON).
# Builds them with clang++ -fsanitize=fuzzer,address,undefined into build-fuzz/ (a standalone build
# of the solver, envgen point-cloud and training-settings sources: no CMake tree, no LibTorch; the
# objects are rebuilt when their source or a header is newer), starts each from its seed corpus
# (tests/fuzz/corpus/ for the JSON harnesses plus the matching files of tests/data/bad/ and
# configs/; tests/fuzz/corpus_ply/ plus tests/data/bad/clouds/ for fuzz_ply), and prints the
# executions and crashes of each harness. Crash inputs of the last run land in
# build-fuzz/crashes/; the grown corpus in build-fuzz/corpus-<harness>/ (not tracked). Exit
# status 1 if any harness crashed.
set -euo pipefail
cd "$(dirname "$0")/.."
seconds="${1:-90}"
shift || true
harnesses=("$@")
[ ${#harnesses[@]} -gt 0 ] || harnesses=(fuzz_problem_loader fuzz_solve fuzz_ply fuzz_settings)
command -v clang++ >/dev/null || { echo "fuzz: clang++ not found (scripts/setup.sh installs clang)" >&2; exit 1; }
out=build-fuzz
mkdir -p "$out/crashes" "$out/obj"
common=(-std=c++17 -O1 -g -fno-omit-frame-pointer -fsanitize=address,undefined -fno-sanitize-recover=undefined
        -DNDEBUG -Isolver/include -Ienvgen/include -Irl/include -I/usr/include/eigen3 -Wno-unknown-pragmas)
solver_srcs=(solver/src/polynomial.cpp solver/src/problem.cpp solver/src/trajectory.cpp solver/src/feasibility.cpp
             solver/src/cadmm.cpp solver/src/cadmm_split.cpp solver/src/cadmm_stopping.cpp solver/src/cadmm_metrics.cpp
             solver/src/cadmm_dual.cpp solver/src/cadmm_anderson.cpp solver/src/json_io.cpp)
ply_srcs=(envgen/src/point_cloud.cpp envgen/src/voxel_map.cpp)
settings_srcs=("${solver_srcs[@]}" rl/src/train_settings.cpp rl/src/env.cpp rl/src/policy.cpp)
headers=(solver/include solver/src/cadmm_impl.hpp envgen/include rl/include)

# One object per source, shared by the harnesses (-fsanitize=fuzzer-no-link: coverage without main).
object() {
  local src="$1" obj="$out/obj/$(echo "$1" | tr / _).o"
  if [ ! -f "$obj" ] || [ -n "$(find "$src" "${headers[@]}" -newer "$obj" | head -1)" ]; then
    echo "fuzz: compiling $src" >&2
    clang++ "${common[@]}" -fsanitize=fuzzer-no-link -c "$src" -o "$obj"
  fi
  echo "$obj"
}

status=0
for h in "${harnesses[@]}"; do
  case "$h" in
    fuzz_problem_loader|fuzz_solve) srcs=("${solver_srcs[@]}")
      seeds=(tests/fuzz/corpus/*.json tests/data/bad/problems/*.json) ;;
    fuzz_ply) srcs=("${ply_srcs[@]}")
      seeds=(tests/fuzz/corpus_ply/* tests/data/bad/clouds/*.ply) ;;
    fuzz_settings) srcs=("${settings_srcs[@]}")
      seeds=(configs/*.json tests/data/bad/solver/*.json tests/data/bad/train/*.json) ;;
    *) echo "fuzz: unknown harness $h" >&2; exit 2 ;;
  esac
  objs=()
  for s in "${srcs[@]}"; do objs+=("$(object "$s")"); done
  if [ ! -x "$out/$h" ] || [ -n "$(find "tests/fuzz/$h.cpp" "${objs[@]}" -newer "$out/$h" | head -1)" ]; then
    echo "fuzz: building $h"
    clang++ "${common[@]}" -fsanitize=fuzzer "tests/fuzz/$h.cpp" "${objs[@]}" -ltbb -o "$out/$h"
  fi
  corpus="$out/corpus-$h"
  mkdir -p "$corpus"
  cp -n "${seeds[@]}" "$corpus/" 2>/dev/null || true
  dict=()
  [ "$h" = fuzz_ply ] || dict=(-dict=tests/fuzz/json.dict)
  [ "$h" != fuzz_ply ] || dict=(-dict=tests/fuzz/ply.dict)
  log="$out/$h.log"
  rm -f "$out/crashes/$h-"*  # artifacts of this run only
  set +e
  ASAN_OPTIONS="detect_leaks=1:halt_on_error=1" UBSAN_OPTIONS="halt_on_error=1:print_stacktrace=1" \
    "$out/$h" "$corpus" "${dict[@]}" -max_total_time="$seconds" -max_len=8192 -timeout=10 \
    -rss_limit_mb=2048 -artifact_prefix="$out/crashes/$h-" -print_final_stats=1 >"$log" 2>&1
  rc=$?
  set -e
  runs=$(grep -Eo 'stat::number_of_executed_units: *[0-9]+' "$log" | grep -Eo '[0-9]+$' || echo 0)
  crashes=$(ls "$out/crashes" | grep -c "^$h-" || true)
  echo "fuzz: $h: $runs executions in ${seconds} s, exit $rc, crash/timeout artifacts $crashes (log $log)"
  [ "$rc" -eq 0 ] || status=1
done
exit $status
