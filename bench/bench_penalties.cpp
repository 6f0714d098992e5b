// Penalty selection: for each candidate (rho_consensus, rho_constraints, the adaptive-rho balance
// scales, adaptive), solve a set of instances with default settings otherwise (iteration cap 2000, the
// paper's budget) and report mean iterations, successes and the worst relative energy error of
// the successful solves against a tightly converged reference (certified gap 1e-5, cap 100000).
//   atrs_bench_penalties                 six synthetic 10-segment chains
//   atrs_bench_penalties PROBLEMS.json   a generated problem set (atrs generate)
#include <algorithm>
#include <cmath>
#include <cstdio>

#include "atrs/solver/cadmm.hpp"
#include "atrs/solver/json_io.hpp"
#include "support/synthetic.hpp"

using namespace atrs;
using namespace atrs::testing;

int main(int argc, char** argv) {
  struct Candidate {
    double rz, rc, eps, rel;
    bool adaptive;
  };
  const Candidate candidates[] = {
      {10, 3, 1e-4, 1e-2, false}, {30, 30, 1e-4, 1e-2, false}, {10, 3, 1e-4, 1e-2, true}, {10, 3, 3e-4, 1e-2, true},
      {10, 3, 1e-4, 3e-2, true},  {10, 3, 3e-4, 3e-2, true},   {10, 3, 1e-3, 3e-2, true}, {10, 3, 3e-4, 1e-1, true},
      {10, 3, 1e-3, 1e-1, true},  {10, 3, 5e-4, 1e-2, true},   {10, 3, 5e-4, 2e-2, true}};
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
  // Reference: the same solver certified to 1e-5 of the sampled optimum with adaptive rho (which
  // gets there far sooner than fixed rho on map instances), cap 100000; instances it does not
  // solve are left out.
  std::vector<double> reference;
  int referenced = 0;
  for (const Problem& pb : problems) {
    CadmmSettings ref;
    ref.stop.gap_rel = 1e-5;  // certified to 1e-5 of the sampled problem's optimum
    ref.dense_samples = ref.samples_per_segment;
    ref.feasibility = {1e-6, 1e-5, 1e-5, 1e-5};
    ref.adaptive_rho = true;
    ref.max_iterations = 100000;
    const CadmmResult r = solve_problem(pb, ref);
    reference.push_back(r.success ? r.trajectory.energy() : std::nan(""));
    referenced += r.success ? 1 : 0;
  }
  std::printf("Reference solved for %d of %zu instances.\n\n", referenced, problems.size());
  std::printf("| rho consensus | rho constraints | adaptive_rho_primal_scale | adaptive_rho_dual_rel | adaptive | mean iterations | successes | "
              "median / worst energy error | successes > 1 %% off |\n");
  std::printf("|---|---|---|---|---|---|---|---|---|\n");
  for (const Candidate& c : candidates) {
    int total = 0, ok = 0, off = 0;
    std::vector<double> errs;
    for (size_t k = 0; k < problems.size(); ++k) {
      CadmmSettings st;
      st.rho = {c.rz, c.rc, c.rc, c.rc};
      st.adaptive_rho_primal_scale = c.eps;
      st.adaptive_rho_dual_rel = c.rel;
      st.adaptive_rho = c.adaptive;
      const CadmmResult r = solve_problem(problems[k], st);
      total += r.info.iterations;
      ok += r.success ? 1 : 0;
      if (r.success && std::isfinite(reference[k])) {
        errs.push_back(std::abs(r.trajectory.energy() / reference[k] - 1.0));
        off += errs.back() > 0.01 ? 1 : 0;
      }
    }
    std::sort(errs.begin(), errs.end());
    std::printf("| %g | %g | %g | %g | %s | %.0f | %d/%zu | %.2e / %.2e | %d |\n", c.rz, c.rc, c.eps, c.rel,
                c.adaptive ? "yes" : "no", static_cast<double>(total) / problems.size(), ok, problems.size(),
                errs.empty() ? 0.0 : errs[errs.size() / 2], errs.empty() ? 0.0 : errs.back(), off);
  }
  return 0;
}
