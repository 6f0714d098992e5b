// Solver benchmarks: per-iteration cost vs N and threads, CADMM vs centralized Ipopt, and
// iterations to convergence vs N. Prints markdown tables for docs/BENCHMARKS.md.
//   atrs_bench_solver [--quick] [--problems SET.json ...]
// The per-iteration cost is measured on synthetic chains (0.6 m boxes: 6 corridor faces per
// segment) and on generated instances (default: the bundled sets under data/problems, when run
// from the repository's root; 8-13 corridor faces per segment on average).
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstring>
#include <exception>
#include <filesystem>
#include <string>
#include <thread>
#include <vector>

#include "atrs/solver/cadmm.hpp"
#include "atrs/solver/json_io.hpp"
#include "support/ipopt_reference.hpp"
#include "support/synthetic.hpp"

using namespace atrs;
using namespace atrs::testing;
using Clock = std::chrono::steady_clock;

namespace {

// The synthetic chains' tight 0.6 m boxes converge fastest at rho = 30 for every family (penalty
// table in docs/BENCHMARKS.md); the defaults are tuned on generated map instances instead.
CadmmSettings chain_settings() {
  CadmmSettings st;
  st.rho = Penalties{30.0, 30.0, 30.0, 30.0};
  return st;
}

Problem chain(int N, std::uint64_t seed) {
  ChainOptions opt;
  opt.segments = N;
  opt.seed = seed;
  return make_chain(opt);
}

// bare: the ADMM iteration alone (no stopping checks, no refinement); otherwise the certified
// test runs as in a solve that never certifies (checks every 5 iterations, refinements as the
// schedule allows).
double us_per_segment_iteration(const Problem& pb, int threads, int iterations, int repeats, bool bare,
                                const CadmmSettings& base) {
  double best = 1e300;
  for (int r = 0; r < repeats; ++r) {
    CadmmSettings st = base;
    st.num_threads = threads;
    if (bare) {
      st.check_interval = iterations + 1;
      st.stop.refine_interval = 0;
    } else {
      // A dense check nothing passes: every check and refinement runs, none stops the loop.
      st.feasibility.corridor = 1e-300;
    }
    st.max_iterations = iterations + 1;
    st.stop.gap_rel = st.stop.gap_abs = 1e-300;  // never stop early: time exactly `iterations` iterations
    st.stop.polish = false;                       // (a polished candidate can sit below its own bound)
    CadmmSolver solver(st);
    solver.setup(pb);
    const auto t0 = Clock::now();
    solver.step(iterations);
    const double s = std::chrono::duration<double>(Clock::now() - t0).count();
    best = std::min(best, 1e6 * s / (static_cast<double>(iterations) * pb.num_segments()));
  }
  return best;
}

// The four columns of a per-iteration row: alone and with the test, on 1 and 2 threads.
struct IterationCosts {
  double bare1 = 0, bare2 = 0, test1 = 0, test2 = 0;
};
IterationCosts iteration_costs(const Problem& pb, int iterations, int repeats,
                               const CadmmSettings& base = chain_settings()) {
  return {us_per_segment_iteration(pb, 1, iterations, repeats, true, base),
          us_per_segment_iteration(pb, 2, iterations, repeats, true, base),
          us_per_segment_iteration(pb, 1, iterations, repeats, false, base),
          us_per_segment_iteration(pb, 2, iterations, repeats, false, base)};
}

// The same columns on generated instances, with the solver's defaults (ADMM alone): the mean over
// the first `count` instances of a set of each instance's best of `repeats`.
void per_iteration_on_sets(const std::vector<std::string>& paths, bool quick) {
  std::printf("\n## Per-iteration cost on generated instances (K = 10, defaults, best of %d runs per instance)\n\n",
              quick ? 1 : 3);
  std::printf(
      "| set | instances | mean N | corridor faces per segment | ADMM iteration alone, us/segment-iteration, 1 thread "
      "| 2 threads | with the certified test (never certifying), 1 thread | 2 threads |\n|---|---|---|---|---|---|---|---|\n");
  const int count = quick ? 2 : 5, repeats = quick ? 1 : 3;
  for (const std::string& path : paths) {
    const std::vector<Problem> set = load_problem_set(path);
    const int n = std::min<int>(count, static_cast<int>(set.size()));
    double segs = 0, faces = 0, b1 = 0, b2 = 0, t1 = 0, t2 = 0;
    for (int k = 0; k < n; ++k) {
      const Problem& pb = set[static_cast<std::size_t>(k)];
      const int N = pb.num_segments();
      segs += N;
      for (const auto& seg : pb.segments) faces += static_cast<double>(seg.corridor.A.rows()) / N;
      const int iters = std::max(50, (quick ? 20000 : 100000) / N);
      const IterationCosts c = iteration_costs(pb, iters, repeats, CadmmSettings{});
      b1 += c.bare1;
      b2 += c.bare2;
      t1 += c.test1;
      t2 += c.test2;
    }
    if (n == 0) continue;
    std::printf("| %s | %d | %.1f | %.1f | %.3f | %.3f | %.3f | %.3f |\n",
                std::filesystem::path(path).stem().string().c_str(), n, segs / n, faces / n, b1 / n, b2 / n, t1 / n,
                t2 / n);
    std::fflush(stdout);
  }
}

}  // namespace

int main(int argc, char** argv) {
  bool quick = false;
  std::vector<std::string> sets;
  for (int a = 1; a < argc; ++a) {
    if (std::strcmp(argv[a], "--quick") == 0) {
      quick = true;
    } else if (std::strcmp(argv[a], "--problems") == 0) {
      while (a + 1 < argc && argv[a + 1][0] != '-') sets.emplace_back(argv[++a]);
    } else {
      std::fprintf(stderr, "usage: atrs_bench_solver [--quick] [--problems SET.json ...]\n");
      return 2;
    }
  }
  if (sets.empty())
    for (const char* name : {"perlin_0.2_short", "perlin_0.2_medium", "perlin_0.2_long", "forest_long", "maze_long"}) {
      const std::string path = std::string("data/problems/") + name + ".json";
      if (std::filesystem::exists(path)) sets.push_back(path);
    }
  std::printf("hardware threads: %u\n\n", std::thread::hardware_concurrency());

  std::printf("## Per-iteration cost (K = 10, best of %d runs)\n\n", quick ? 1 : 5);
  std::printf(
      "| N | ADMM iteration alone, us/segment-iteration, 1 thread | 2 threads | speed-up | with the certified "
      "test (never certifying), 1 thread | 2 threads |\n|---|---|---|---|---|---|\n");
  for (int N : {10, 50, 200, 1000}) {
    const Problem pb = chain(N, 7);
    const int iters = std::max(50, (quick ? 20000 : 100000) / N);
    const IterationCosts c = iteration_costs(pb, iters, quick ? 1 : 5);
    std::printf("| %d | %.3f | %.3f | %.2fx | %.3f | %.3f |\n", N, c.bare1, c.bare2, c.bare1 / c.bare2, c.test1,
                c.test2);
    std::fflush(stdout);
  }
  if (sets.empty()) {
    std::printf("\n(no generated instances: run from the repository's root or pass --problems)\n");
  } else {
    try {
      per_iteration_on_sets(sets, quick);
    } catch (const std::exception& e) {
      std::fprintf(stderr, "atrs_bench_solver: %s\n", e.what());
      return 1;
    }
  }

  std::printf("\n## CADMM (rho 30, 1 and 2 threads) vs centralized Ipopt (tol 1e-8), same instance\n\n");
  std::printf("| N | CADMM iters | CADMM 1 thr (ms) | CADMM 2 thr (ms) | Ipopt iters | Ipopt (ms) | Ipopt / CADMM-2 | energy diff |\n");
  std::printf("|---|---|---|---|---|---|---|---|\n");
  for (int N : {10, 50, 100}) {
    if (quick && N > 10) break;
    const Problem pb = chain(N, 3);
    CadmmSettings st1 = chain_settings();
    st1.num_threads = 1;
    st1.max_iterations = 20000;
    CadmmSettings st2 = st1;
    st2.num_threads = 2;
    const CadmmResult r1 = solve_problem(pb, st1);
    const CadmmResult r2 = solve_problem(pb, st2);
    const IpoptReferenceResult ref = solve_with_ipopt(pb, st1.samples_per_segment, 1e-8);
    const double c1 = 1e3 * (r1.info.setup_time + r1.info.solve_time);
    const double c2 = 1e3 * (r2.info.setup_time + r2.info.solve_time);
    std::printf("| %d | %d (%s) | %.1f | %.1f | %d (%s) | %.1f | %.1fx | %+.3f %% |\n", N, r1.info.iterations,
                r1.success ? "success" : to_string(r1.info.status), c1, c2, ref.iterations, ref.status.c_str(),
                1e3 * ref.solve_time, 1e3 * ref.solve_time / c2,
                100.0 * (r1.trajectory.energy() / ref.energy - 1.0));
    std::fflush(stdout);
  }

  std::printf("\n## Iterations to convergence vs N (rho 30, cap 20000, seeds 1-4)\n\n");
  std::printf("| N | mean iterations | min | max | successes |\n|---|---|---|---|---|\n");
  for (int N : {5, 10, 20, 40, 80}) {
    if (quick && N > 20) break;
    int lo = 1 << 30, hi = 0, ok = 0;
    double sum = 0;
    for (std::uint64_t seed = 1; seed <= 4; ++seed) {
      CadmmSettings st = chain_settings();
      st.max_iterations = 20000;
      const CadmmResult r = solve_problem(chain(N, seed), st);
      lo = std::min(lo, r.info.iterations);
      hi = std::max(hi, r.info.iterations);
      sum += r.info.iterations;
      ok += r.success;
    }
    std::printf("| %d | %.0f | %d | %d | %d/4 |\n", N, sum / 4, lo, hi, ok);
    std::fflush(stdout);
  }
  return 0;
}
