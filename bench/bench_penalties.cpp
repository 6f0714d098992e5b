// Penalty selection under the certified stop with the ADMM alone (CadmmSettings::admm_only(): the
// MDP's and `atrs evaluate`'s settings; with polishing every candidate stops at the first
// refinement). For each problem set and each candidate (rho consensus, rho for the three
// constraint families, over-relaxation alpha, adaptive-rho band mu) it solves every instance on
// one thread, cap 2000, and prints the mean iterations (failures counted at the cap), the
// successes and the mean wall time per solve, relative to the first candidate (the previous
// defaults). The certified stop bounds every success's energy within 1 % of the optimum, so no
// energy check is needed.
//   atrs_bench_penalties SET.json[:COUNT] ...   (generated sets; COUNT: the first COUNT instances)
//   atrs_bench_penalties                         six synthetic 10-segment chains
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <iterator>
#include <string>
#include <vector>

#include "atrs/solver/cadmm.hpp"
#include "atrs/solver/json_io.hpp"
#include "support/synthetic.hpp"

using namespace atrs;
using namespace atrs::testing;

namespace {

struct Candidate {
  double consensus, constraints, relaxation, mu;
};

CadmmSettings settings_of(const Candidate& c) {
  CadmmSettings st = CadmmSettings::admm_only();
  st.rho = {c.consensus, c.constraints, c.constraints, c.constraints};
  st.relaxation = c.relaxation;
  st.adaptive_rho_mu = c.mu;
  st.num_threads = 1;
  return st;
}

}  // namespace

int main(int argc, char** argv) {
  const CadmmSettings defaults;
  const Candidate candidates[] = {
      {10, 3, 1.6, 10},  // the earlier defaults, chosen under a residual stopping test
      {defaults.rho.consensus, defaults.rho.corridor, defaults.relaxation, defaults.adaptive_rho_mu},  // today's
      {10, 1, 1.6, 10}, {3, 0.7, 1.8, 10}, {3, 0.7, 1.8, 3}, {3, 0.7, 1.8, 7}, {3, 0.7, 1.6, 5},
      {5, 1, 1.8, 5},   {3, 0.5, 1.8, 5},  {3, 1, 1.8, 5},   {10, 3, 1.6, 5}};
  std::vector<std::pair<std::string, std::vector<Problem>>> sets;
  if (argc > 1) {
    for (int a = 1; a < argc; ++a) {
      std::string path = argv[a];
      std::size_t count = 0;
      if (const auto colon = path.rfind(':'); colon != std::string::npos) {
        count = static_cast<std::size_t>(std::atoi(path.c_str() + colon + 1));
        path.resize(colon);
      }
      std::vector<Problem> set = load_problem_set(path);
      if (count > 0 && count < set.size()) set.resize(count);
      sets.emplace_back(path.substr(path.find_last_of('/') + 1), std::move(set));
    }
  } else {
    std::vector<Problem> set;
    for (std::uint64_t seed = 1; seed <= 6; ++seed) {
      ChainOptions opt;
      opt.segments = 10;
      opt.seed = seed;
      set.push_back(make_chain(opt));
    }
    sets.emplace_back("synthetic N = 10", std::move(set));
  }
  std::printf("Candidates (rho consensus / rho constraints / alpha / mu); cells: mean iterations (cap counted) relative to the "
              "first, successes, ms per solve relative to the first.\n\n| set | n | first: iterations, ms |");
  for (const Candidate& c : candidates) std::printf(" %g / %g / %g / %g |", c.consensus, c.constraints, c.relaxation, c.mu);
  std::printf("\n|---|---|---|");
  for (std::size_t k = 0; k < std::size(candidates); ++k) std::printf("---|");
  std::printf("\n");
  for (const auto& [name, set] : sets) {
    const double n = static_cast<double>(set.size());
    double first_iterations = 0, first_ms = 0;
    std::printf("| %s | %zu |", name.c_str(), set.size());
    std::string cells;
    for (const Candidate& c : candidates) {
      const CadmmSettings st = settings_of(c);
      double iterations = 0;
      int ok = 0;
      const auto t0 = std::chrono::steady_clock::now();
      for (const Problem& pb : set) {
        const CadmmResult r = solve_problem(pb, st);
        iterations += r.info.iterations;
        ok += r.success ? 1 : 0;
      }
      const double ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count() / n;
      iterations /= n;
      if (&c == &candidates[0]) first_iterations = iterations, first_ms = ms;
      char buf[96];
      std::snprintf(buf, sizeof buf, " %.2f, %d/%zu, %.2f |", iterations / first_iterations, ok, set.size(), ms / first_ms);
      cells += buf;
    }
    std::printf(" %.0f, %.1f |%s\n", first_iterations, first_ms, cells.c_str());
    std::fflush(stdout);
  }
  return 0;
}
