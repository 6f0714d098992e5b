// libFuzzer harness: load, then solve, small fuzzed problems. Loading must either succeed or throw
// an input error; a loaded problem must solve to some status (any of solved, max_iterations,
// diverged, time_limit) without a crash, a sanitizer report or a non-finite residual that is not
// reported as diverged. Sizes are bounded so that one input stays fast. Built by scripts/fuzz.sh.
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <stdexcept>
#include <string>

#include "atrs/solver/cadmm.hpp"
#include "atrs/solver/json_io.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  if (size > 8192) return 0;
  std::vector<atrs::Problem> problems;
  try {
    problems = atrs::problem_set_from_json(std::string(reinterpret_cast<const char*>(data), size));
  } catch (const std::invalid_argument&) {
    return 0;
  }
  atrs::CadmmSettings st;
  st.num_threads = 1;
  st.max_iterations = 300;
  st.time_limit = 2.0;
  st.dense_samples = 20;
  for (const atrs::Problem& pb : problems) {
    if (pb.num_segments() > 8) continue;
    atrs::CadmmResult r;
    try {
      r = atrs::solve_problem(pb, st);
    } catch (const std::invalid_argument&) {
      __builtin_trap();  // the set was read, so it is valid
    }
    if (r.info.status == atrs::SolverStatus::unsolved) __builtin_trap();
    const bool finite = std::isfinite(r.info.primal_residual) && std::isfinite(r.info.dual_residual);
    if (!finite && r.info.status != atrs::SolverStatus::diverged) __builtin_trap();
  }
  return 0;
}
