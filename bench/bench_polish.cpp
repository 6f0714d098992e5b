// Where a polished, certified solve's time goes (the solver's defaults, CadmmSettings{}).
//
//   atrs_bench_polish [SETS.json...] [--threads T] [--repeat R] [--limit L]
//     Per set (default: the nine bundled perlin_0.2 / forest / maze short / medium / long sets in
//     data/problems, found from the working directory): each instance solved R times (default 5),
//     its fastest run kept; medians over the instances of N, the whole solve (setup included), the
//     setup, the ADMM iterations with their checks, the dual refinement, and the refinement's
//     cutting-plane rounds, interior-point iterations and working-set size; the success count.
//     --threads runs the solver on T threads (default 1); "--threads 1,2" measures both in one
//     run, interleaved instance by instance, and prints the ratio. --config: solver settings
//     (atrs plan -c format) instead of the defaults; its thread count is replaced by --threads.
//
// Timing is wall time on a shared machine: compare ratios measured in one run.
#include <algorithm>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <limits>
#include <sstream>
#include <string>
#include <vector>

#include "atrs/solver/cadmm.hpp"
#include "atrs/solver/json_io.hpp"

using namespace atrs;

namespace {

struct Run {
  double total_ms = 0, setup_ms = 0, refine_ms = 0;
  int rounds = 0, ip_iterations = 0, rows = 0, iterations = 0;
  bool success = false;
  double energy = 0;
};

Run solve_fastest(const Problem& p, const CadmmSettings& base, int threads, int repeat) {
  Run best;
  best.total_ms = std::numeric_limits<double>::infinity();
  for (int r = 0; r < repeat; ++r) {
    CadmmSettings st = base;
    st.num_threads = threads;
    CadmmSolver solver(st);
    solver.setup(p);
    const CadmmResult res = solver.solve();
    const CadmmInfo& in = res.info;
    const double total = 1e3 * (in.setup_time + in.solve_time);
    if (total < best.total_ms) {
      best.total_ms = total;
      best.setup_ms = 1e3 * in.setup_time;
      best.refine_ms = 1e3 * in.refine_time;
      best.rounds = in.refine_rounds;
      best.ip_iterations = in.refine_iterations;
      best.rows = in.refine_rows;
      best.iterations = in.iterations;
      best.success = res.success;
      best.energy = res.trajectory.energy();
    }
  }
  return best;
}

double median(std::vector<double> v) {
  if (v.empty()) return 0;
  std::sort(v.begin(), v.end());
  const size_t n = v.size();
  return n % 2 ? v[n / 2] : 0.5 * (v[n / 2 - 1] + v[n / 2]);
}

template <typename F>
double median_of(const std::vector<Run>& runs, F f) {
  std::vector<double> v;
  for (const Run& r : runs) v.push_back(static_cast<double>(f(r)));
  return median(v);
}

}  // namespace

int main(int argc, char** argv) {
  std::vector<std::string> sets;
  std::vector<int> threads{1};
  int repeat = 5, limit = 0;
  CadmmSettings base;
  for (int a = 1; a < argc; ++a) {
    const std::string arg = argv[a];
    const auto value = [&]() -> std::string {
      if (a + 1 >= argc) {
        std::fprintf(stderr, "%s: missing value\n", arg.c_str());
        std::exit(2);
      }
      return argv[++a];
    };
    if (arg == "--threads") {
      threads.clear();
      std::stringstream ss(value());
      for (std::string t; std::getline(ss, t, ',');) threads.push_back(std::max(1, std::atoi(t.c_str())));
    } else if (arg == "--repeat") {
      repeat = std::max(1, std::atoi(value().c_str()));
    } else if (arg == "--config") {
      base = load_settings(value());
    } else if (arg == "--limit") {
      limit = std::max(0, std::atoi(value().c_str()));
    } else if (arg == "-h" || arg == "--help") {
      std::printf("usage: atrs_bench_polish [SETS.json...] [--threads T[,T2]] [--repeat R] [--limit L] [--config SOLVER.json]\n");
      return 0;
    } else {
      sets.push_back(arg);
    }
  }
  if (sets.empty()) {
    for (const char* len : {"short", "medium", "long"})
      for (const char* map : {"perlin_0.2", "forest", "maze"}) {
        const std::string path = std::string("data/problems/") + map + "_" + len + ".json";
        if (std::filesystem::exists(path)) sets.push_back(path);
      }
    if (sets.empty()) {
      std::fprintf(stderr, "atrs_bench_polish: no sets given and none in data/problems (run from the repository)\n");
      return 2;
    }
  }
  std::printf("# Polished solve (CadmmSettings{} defaults), fastest of %d runs per instance, medians per set\n\n", repeat);
  std::printf("| set | n | N | threads | solve ms | setup ms | ADMM + checks ms | refinement ms | rounds | IP iterations | "
              "working rows | iterations | success |\n|---|---|---|---|---|---|---|---|---|---|---|---|---|\n");
  for (const std::string& path : sets) {
    std::vector<Problem> set = load_problem_set(path);
    if (limit > 0 && static_cast<int>(set.size()) > limit) set.resize(static_cast<size_t>(limit));
    std::vector<std::vector<Run>> runs(threads.size());
    std::vector<double> N;
    for (const Problem& p : set) {
      N.push_back(p.num_segments());
      for (size_t t = 0; t < threads.size(); ++t) runs[t].push_back(solve_fastest(p, base, threads[t], repeat));
    }
    const std::string name = std::filesystem::path(path).stem().string();
    for (size_t t = 0; t < threads.size(); ++t) {
      const std::vector<Run>& r = runs[t];
      int ok = 0;
      for (const Run& x : r) ok += x.success ? 1 : 0;
      std::printf("| %s | %zu | %.1f | %d | %.2f | %.2f | %.2f | %.2f | %.1f | %.1f | %.0f | %.0f | %d/%zu |\n", name.c_str(),
                  r.size(), median(N), threads[t], median_of(r, [](const Run& x) { return x.total_ms; }),
                  median_of(r, [](const Run& x) { return x.setup_ms; }),
                  median_of(r, [](const Run& x) { return x.total_ms - x.setup_ms - x.refine_ms; }),
                  median_of(r, [](const Run& x) { return x.refine_ms; }),
                  median_of(r, [](const Run& x) { return x.rounds; }),
                  median_of(r, [](const Run& x) { return x.ip_iterations; }),
                  median_of(r, [](const Run& x) { return x.rows; }),
                  median_of(r, [](const Run& x) { return x.iterations; }), ok, r.size());
    }
    if (threads.size() > 1) {
      std::vector<double> ratio;
      for (size_t i = 0; i < set.size(); ++i) ratio.push_back(runs[0][i].total_ms / runs.back()[i].total_ms);
      std::printf("| %s | | | %d vs %d speed-up (median of per-instance ratios) | %.2fx | | | | | | | | |\n", name.c_str(),
                  threads.back(), threads[0], median(ratio));
    }
    std::fflush(stdout);
  }
  return 0;
}
