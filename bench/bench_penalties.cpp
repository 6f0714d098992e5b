// Penalty and tolerance selection: for each candidate (rho_consensus, rho_constraints, eps_abs),
// solve six synthetic 10-segment chains with default settings otherwise and report total
// iterations, unsuccessful solves (of 6) and the worst relative energy error against a tightly
// converged reference (eps 1e-10) of the same instance.
//   atrs_bench_penalties
#include <cmath>
#include <cstdio>

#include "atrs/solver/cadmm.hpp"
#include "support/synthetic.hpp"

using namespace atrs;
using namespace atrs::testing;

int main() {
  struct Candidate {
    double rz, rc, eps;
    bool adaptive = false;
  };
  const Candidate candidates[] = {{10, 10, 3e-4}, {30, 10, 3e-4}, {30, 30, 3e-4}, {50, 50, 3e-4},
                                  {100, 30, 3e-4}, {30, 30, 1e-4}, {30, 30, 5e-4},
                                  {30, 30, 3e-4, true}, {1, 1, 3e-4, true}};
  std::vector<Problem> problems;
  std::vector<double> reference;
  for (std::uint64_t seed = 1; seed <= 6; ++seed) {
    ChainOptions opt;
    opt.segments = 10;
    opt.seed = seed;
    problems.push_back(make_chain(opt));
    CadmmSettings ref;
    ref.eps_abs = 1e-10;
    ref.eps_rel = 0;
    ref.max_iterations = 40000;
    reference.push_back(solve_problem(problems.back(), ref).trajectory.energy());
  }
  std::printf("| rho consensus | rho constraints | eps_abs | adaptive | total iterations (6 chains) | unsuccessful | worst energy error |\n");
  std::printf("|---|---|---|---|---|---|---|\n");
  for (const Candidate& c : candidates) {
    int total = 0, fails = 0;
    double worst = 0;
    for (size_t k = 0; k < problems.size(); ++k) {
      CadmmSettings st;
      st.rho = {c.rz, c.rc, c.rc, c.rc};
      st.eps_abs = c.eps;
      st.max_iterations = 20000;
      st.adaptive_rho = c.adaptive;
      const CadmmResult r = solve_problem(problems[k], st);
      total += r.info.iterations;
      fails += r.success ? 0 : 1;
      worst = std::max(worst, std::abs(r.trajectory.energy() / reference[k] - 1.0));
    }
    std::printf("| %g | %g | %g | %s | %d | %d | %.2e |\n", c.rz, c.rc, c.eps, c.adaptive ? "yes" : "no", total,
                fails, worst);
    std::fflush(stdout);
  }
  return 0;
}
