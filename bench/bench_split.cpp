// How much a split perturbs a converged chain: solve, split the middle segment at its arc-length
// midpoint (no inflation) with the neutral time ratio (split_time_fraction) and with 0.5, and
// count the iterations to re-converge. Prints a markdown table.
//   atrs_bench_split PROBLEMS.json [COUNT]
#include <algorithm>
#include <cstdio>
#include <cstdlib>

#include "atrs/solver/cadmm.hpp"
#include "atrs/solver/json_io.hpp"

using namespace atrs;

namespace {

struct Probe {
  double first_primal = 0;
  int extra = 0;
};

Probe probe(const Problem& pb, bool neutral, int* first) {
  CadmmSettings st;
  st.max_iterations = 20000;
  CadmmSolver s(st);
  s.setup(pb);
  s.solve();
  *first = s.info().iterations;
  const int seg = s.num_segments() / 2;
  const double tr = neutral ? std::clamp(s.split_time_fraction(seg, 0.5), 0.1, 0.9) : 0.5;
  s.split({seg, 0.5, tr, 0.0});
  s.step(1);
  Probe p;
  p.first_primal = s.info().primal_residual;
  while (s.info().status == SolverStatus::unsolved && s.info().iterations < 40000) s.step(1);
  p.extra = s.info().iterations - *first;
  return p;
}

}  // namespace

int main(int argc, char** argv) {
  if (argc < 2) {
    std::fprintf(stderr, "usage: %s PROBLEMS.json [COUNT]\n", argv[0]);
    return 2;
  }
  const auto set = load_problem_set(argv[1]);
  const int count = std::min<int>(argc > 2 ? std::atoi(argv[2]) : 8, static_cast<int>(set.size()));
  std::printf("| instance | N | first solve | neutral time ratio: primal after 1 it / re-converge | r_t = 0.5: primal / re-converge |\n");
  std::printf("|---|---|---|---|---|\n");
  for (int i = 0; i < count; ++i) {
    int first = 0;
    const Probe a = probe(set[i], true, &first);
    const Probe b = probe(set[i], false, &first);
    std::printf("| %d | %d | %d | %.2e m / +%d | %.2e m / +%d |\n", i, set[i].num_segments(), first, a.first_primal, a.extra,
                b.first_primal, b.extra);
  }
  return 0;
}
