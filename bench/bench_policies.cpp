// Fixed structure (none) vs the heuristic re-splitting policy on a problem set, through the same
// ResplitEnv cadence and budget. Prints a markdown row per policy.
//   atrs_bench_policies PROBLEMS.json [decision_interval]
#include <cstdio>
#include <cstdlib>
#include <string>

#include "atrs/rl/env.hpp"
#include "atrs/rl/policy.hpp"
#include "atrs/solver/json_io.hpp"

using namespace atrs;
using namespace atrs::rl;

int main(int argc, char** argv) {
  if (argc < 2) {
    std::fprintf(stderr, "usage: %s PROBLEMS.json [decision_interval]\n", argv[0]);
    return 2;
  }
  const std::vector<Problem> problems = load_problem_set(argv[1]);
  EnvSettings st;
  if (argc > 2) st.decision_interval = std::atoi(argv[2]);
  std::vector<int> k_base;
  for (const Problem& pb : problems) k_base.push_back(solve_problem(pb, st.solver).info.iterations);
  std::printf("| policy | decision interval | successes | mean iterations | mean splits | mean energy |\n|---|---|---|---|---|---|\n");
  NonePolicy none;
  HeuristicPolicy heuristic;
  for (auto [name, policy] : {std::pair<const char*, Policy*>{"none (TOP)", &none}, {"heuristic", &heuristic}}) {
    int ok = 0;
    double its = 0, splits = 0, energy = 0;
    for (size_t k = 0; k < problems.size(); ++k) {
      ResplitEnv env(problems[k], k_base[k], st);
      const EpisodeResult r = run_episode(env, *policy);
      ok += r.success;
      its += r.iterations;
      splits += r.splits;
      energy += r.energy;
    }
    const double n = static_cast<double>(problems.size());
    std::printf("| %s | %d | %d/%zu | %.0f | %.1f | %.3f |\n", name, st.decision_interval, ok, problems.size(), its / n,
                splits / n, energy / n);
  }
  return 0;
}
