// Penalty and tolerance selection: for each candidate (rho_consensus, rho_constraints, eps_abs,
// adaptive), solve a set of instances with default settings otherwise (iteration cap 2000, the
// paper's budget) and report mean iterations, successes and the worst relative energy error of
// the successful solves against a tightly converged reference (eps 1e-7, cap 100000).
//   atrs_bench_penalties                 six synthetic 10-segment chains
//   atrs_bench_penalties PROBLEMS.json   a generated problem set (atrs generate)
#include <cmath>
#include <cstdio>

#include "atrs/solver/cadmm.hpp"
#include "atrs/solver/json_io.hpp"
#include "support/synthetic.hpp"

using namespace atrs;
using namespace atrs::testing;

int main(int argc, char** argv) {
  struct Candidate {
    double rz, rc, eps;
    bool adaptive = false;
  };
  const Candidate candidates[] = {{10, 3, 1e-4},  {10, 1, 1e-4},  {10, 10, 1e-4}, {30, 3, 1e-4},
                                  {30, 10, 1e-4}, {30, 30, 1e-4}, {100, 30, 1e-4}, {10, 3, 3e-4},
                                  {30, 30, 3e-4}, {10, 3, 1e-4, true}};
  std::vector<Problem> problems;
  if (argc > 1) {
    problems = load_problem_set(argv[1]);
  } else {
    for (std::uint64_t seed = 1; seed <= 6; ++seed) {
      ChainOptions opt;
      opt.segments = 10;
      opt.seed = seed;
      problems.push_back(make_chain(opt));
    }
  }
  std::vector<double> reference;
  for (const Problem& pb : problems) {
    CadmmSettings ref;
    ref.eps_abs = 1e-7;
    ref.eps_rel = 1e-7;
    ref.max_iterations = 100000;
    reference.push_back(solve_problem(pb, ref).trajectory.energy());
  }
  std::printf("| rho consensus | rho constraints | eps_abs | adaptive | mean iterations | successes | worst energy error (successes) |\n");
  std::printf("|---|---|---|---|---|---|---|\n");
  for (const Candidate& c : candidates) {
    int total = 0, ok = 0;
    double worst = 0;
    for (size_t k = 0; k < problems.size(); ++k) {
      CadmmSettings st;
      st.rho = {c.rz, c.rc, c.rc, c.rc};
      st.eps_abs = c.eps;
      st.adaptive_rho = c.adaptive;
      const CadmmResult r = solve_problem(problems[k], st);
      total += r.info.iterations;
      ok += r.success ? 1 : 0;
      if (r.success) worst = std::max(worst, std::abs(r.trajectory.energy() / reference[k] - 1.0));
    }
    std::printf("| %g | %g | %g | %s | %.0f | %d/%zu | %.2e |\n", c.rz, c.rc, c.eps, c.adaptive ? "yes" : "no",
                static_cast<double>(total) / problems.size(), ok, problems.size(), worst);
    std::fflush(stdout);
  }
  return 0;
}
