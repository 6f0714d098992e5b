// Reference optima for problem sets, and the validation of the stopping test against them.
//
//   atrs_bench_stopping reference PROBLEMS.json OUT.json [--ipopt-max-segments N] [--limit L]
//   [--fill OLD.json]
//     Per instance: a long, tightly certified CADMM run (gap <= 1e-5: the certificate brackets the
//     optimum of the sampled problem between its lower bound and the rebuilt trajectory's energy)
//     and, for chains of at most N segments (default 70), Ipopt (tol 1e-9) on the same sampled
//     problem. The reference optimum is Ipopt's energy where Ipopt ran and succeeded, else the
//     certified CADMM energy. Both are written, with their agreement. Format atrs-references/1.
//     --fill OLD.json keeps OLD's entries that have a reference and redoes the others with Ipopt.
//
//   atrs_bench_stopping table SETS.json... [--config S.json] [--cap 2000] [--csv OUT.csv]
//     The fixed structure on whole sets: success, iteration distribution and time, a row per set;
//     --csv also writes one row per instance (set, index, segments, shortest duration, status,
//     success, iterations, ms), the input of scripts/plot_iterations.py.
//
//   atrs_bench_stopping evaluate PROBLEMS.json REFS.json [--config S.json] [--cap 2000] [--csv
//   OUT.csv]
//     Per instance, with the given settings: where the stopping test stops and with what, and the
//     oracle iteration: the first check at which the rebuilt trajectory is densely feasible within
//     the success tolerances AND within 1 % of the reference optimum. Prints the false-success and
//     false-failure counts and the mean iterations, stop vs oracle.
//
// ATRS_SOLVER_THREADS (default 1) sets the solver's thread count.
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <limits>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "atrs/solver/cadmm.hpp"
#include "atrs/solver/json_io.hpp"
#include "support/ipopt_reference.hpp"

using namespace atrs;
using json = nlohmann::json;

namespace {

constexpr double kOracleRel = 0.01;  // "within 1 % of the optimum"

double min_duration(const Problem& p) {
  double m = std::numeric_limits<double>::infinity();
  for (const auto& s : p.segments) m = std::min(m, s.duration);
  return m;
}

int threads() {
  const char* t = std::getenv("ATRS_SOLVER_THREADS");
  return t ? std::atoi(t) : 1;
}

int run_reference(const std::string& problems_path, const std::string& out, int ipopt_max,
                  int limit, const std::string& fill) {
  const std::vector<Problem> set = load_problem_set(problems_path);
  CadmmSettings tight;
  tight.stop.gap_rel = 1e-5;
  tight.max_iterations = 200000;
  tight.check_interval = 25;
  tight.num_threads = threads();
  // The reference is the optimum of the *sampled* problem (as Ipopt solves it): feasibility is
  // checked at the K constraint samples only, to 1e-5 (m, and relative for v and a).
  tight.dense_samples = tight.samples_per_segment;
  tight.feasibility = {1e-6, 1e-5, 1e-5, 1e-5};
  json entries = json::array();
  // --fill: keep the entries of an earlier run that have a reference, redo the others (with Ipopt
  // whatever their length).
  json earlier;
  if (!fill.empty()) std::ifstream(fill) >> earlier;
  const int n = limit > 0 ? std::min<int>(limit, set.size()) : static_cast<int>(set.size());
  for (int k = 0; k < n; ++k) {
    const Problem& pb = set[k];
    if (!earlier.is_null() && k < static_cast<int>(earlier.at("entries").size()) &&
        !earlier["entries"][k].at("reference").is_null()) {
      entries.push_back(earlier["entries"][k]);
      if (k + 1 < n) continue;  // the last instance falls through to the write below
    } else {
      if (!earlier.is_null()) ipopt_max = 1 << 30;
      const auto t0 = std::chrono::steady_clock::now();
      const CadmmResult c = solve_problem(pb, tight);
      const double tc =
          std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
      json e = {{"index", k},
                {"segments", pb.num_segments()},
                {"min_duration", min_duration(pb)},
                {"cadmm",
                 {{"status", to_string(c.info.status)},
                  {"success", c.success},
                  {"energy", c.info.energy},
                  {"lower_bound", c.info.lower_bound},
                  {"iterations", c.info.iterations},
                  {"seconds", tc}}}};
      double ref = c.success ? c.info.energy : NAN;
      std::string source = c.success ? "cadmm" : "none";
      if (pb.num_segments() <= ipopt_max) {
        const testing::IpoptReferenceResult ip =
            testing::solve_with_ipopt(pb, tight.samples_per_segment, 1e-9);
        e["ipopt"] = {{"ok", ip.ok},
                      {"status", ip.status},
                      {"energy", ip.energy},
                      {"seconds", ip.solve_time}};
        if (ip.ok) {
          ref = ip.energy;
          source = "ipopt";
          if (c.success) e["agreement_rel"] = (c.info.energy - ip.energy) / ip.energy;
        }
      }
      e["reference"] = std::isfinite(ref) ? json(ref) : json(nullptr);
      e["source"] = source;
      std::fprintf(stderr, "[%d/%d] N=%d ref %.6g (%s) cadmm %.6g [%.6g] %d it %.1fs%s\n", k + 1, n,
                   pb.num_segments(), ref, source.c_str(), c.info.energy, c.info.lower_bound,
                   c.info.iterations, tc,
                   e.contains("agreement_rel")
                       ? (" agree " + std::to_string(e["agreement_rel"].get<double>())).c_str()
                       : "");
      entries.push_back(e);
    }
    // Written after every instance: an interrupted run keeps what it has.
    json doc = {{"format", "atrs-references/1"},
                {"problems", problems_path},
                {"samples_per_segment", tight.samples_per_segment},
                {"entries", entries}};
    std::ofstream(out) << doc.dump(1) << "\n";
  }
  return 0;
}

struct Row {
  int index = 0, segments = 0, stop_iterations = 0, oracle_iterations = -1;
  double min_T = 0, reference = NAN, stop_energy = NAN, stop_excess = NAN, stop_gap = NAN;
  std::string status;
  bool success = false;
};

int run_evaluate(const std::string& problems_path, const std::string& refs_path,
                 const std::string& config, int cap, const std::string& csv_path) {
  const std::vector<Problem> set = load_problem_set(problems_path);
  json refs;
  std::ifstream(refs_path) >> refs;
  CadmmSettings st = config.empty() ? CadmmSettings{} : load_settings(config);
  st.max_iterations = cap;
  st.num_threads = threads();
  std::vector<Row> rows;
  for (const auto& e : refs.at("entries")) {
    const int k = e.at("index");
    if (e.at("reference").is_null() || k >= static_cast<int>(set.size())) continue;
    const Problem& pb = set[k];
    Row r;
    r.index = k;
    r.segments = pb.num_segments();
    r.min_T = min_duration(pb);
    r.reference = e.at("reference");
    // 1. The solver as shipped: where does its stopping test stop?
    const CadmmResult res = solve_problem(pb, st);
    r.status = to_string(res.info.status);
    r.success = res.success;
    r.stop_iterations = res.info.iterations;
    r.stop_energy = res.trajectory.energy();
    r.stop_excess = r.stop_energy / r.reference - 1.0;
    r.stop_gap = res.info.relative_gap;
    // 2. The oracle: the same iteration (it does not depend on the stopping test), never stopped,
    // checked densely against the reference at every check.
    // The oracle is defined on the ADMM's rebuilt trajectory: no refinement, and a sampled
    // tolerance no trajectory meets, so that the run never stops (the oracle's own dense check
    // uses the real tolerances).
    CadmmSettings never = st;
    never.stop.gap_rel = 1e-300;
    never.stop.gap_abs = 1e-300;
    never.stop.refine_interval = 0;
    never.feasibility.corridor = 1e-300;
    CadmmSolver s(never);
    s.setup(pb);
    while (s.info().iterations < cap && s.info().status == SolverStatus::unsolved) {
      s.step(st.check_interval);
      const Trajectory tr = s.trajectory();
      if (tr.energy() <= (1.0 + kOracleRel) * r.reference &&
          s.feasibility().within(st.feasibility)) {
        r.oracle_iterations = s.info().iterations;
        break;
      }
    }
    rows.push_back(r);
  }
  // Summary.
  int n = 0, solved = 0, false_success = 0, false_failure = 0, oracle_n = 0;
  double stop_sum = 0, oracle_sum = 0, both_stop = 0, both_oracle = 0, worst_excess = -1;
  int both = 0;
  for (const Row& r : rows) {
    ++n;
    if (r.success) {
      ++solved;
      stop_sum += r.stop_iterations;
      worst_excess = std::max(worst_excess, r.stop_excess);
      if (r.stop_excess > kOracleRel) ++false_success;
    }
    if (r.oracle_iterations >= 0) {
      ++oracle_n;
      oracle_sum += r.oracle_iterations;
      if (!r.success) ++false_failure;
      if (r.success) {
        ++both;
        both_stop += r.stop_iterations;
        both_oracle += r.oracle_iterations;
      }
    }
  }
  char worst[32] = "-";  // no success: no excess to report
  if (solved) std::snprintf(worst, sizeof worst, "%+.2f %%", 100 * worst_excess);
  std::printf("| %s | %d | %d | %d | %d | %d | %.0f | %.0f | %.2f | %s |\n", problems_path.c_str(), n, solved,
              oracle_n, false_success, false_failure, solved ? stop_sum / solved : NAN,
              oracle_n ? oracle_sum / oracle_n : NAN, both ? both_stop / both_oracle : NAN, worst);
  if (!csv_path.empty()) {
    std::ofstream f(csv_path);
    f << "index,segments,min_duration,status,success,stop_iterations,stop_energy,reference,stop_"
         "excess,"
         "stop_gap,oracle_iterations\n";
    for (const Row& r : rows)
      f << r.index << ',' << r.segments << ',' << r.min_T << ',' << r.status << ','
        << (r.success ? 1 : 0) << ',' << r.stop_iterations << ',' << r.stop_energy << ','
        << r.reference << ',' << r.stop_excess << ',' << r.stop_gap << ',' << r.oracle_iterations
        << '\n';
  }
  return 0;
}

/// The fixed structure on whole sets: one markdown row per set (success, iterations, time).
int run_table(const std::vector<std::string>& sets, const std::string& config, int cap, const std::string& csv) {
  std::ofstream rows;
  if (!csv.empty()) {
    rows.open(csv);
    if (!rows) throw std::runtime_error("--csv: cannot write " + csv);
    rows << "set,index,segments,min_duration,status,success,iterations,ms\n";
  }
  CadmmSettings st = config.empty() ? CadmmSettings{} : load_settings(config);
  st.max_iterations = cap;
  st.num_threads = threads();
  std::printf(
      "| set | instances | N mean | success | mean iterations (all, cap counted) | median | p90 | "
      "mean iterations (successes) | mean ms per solve |\n|---|---|---|---|---|---|---|---|---|\n");
  for (const std::string& path : sets) {
    const std::vector<Problem> set = load_problem_set(path);
    std::vector<int> its;
    int ok = 0;
    double ok_its = 0, ms = 0, nseg = 0;
    for (size_t k = 0; k < set.size(); ++k) {
      const Problem& pb = set[k];
      const CadmmResult r = solve_problem(pb, st);
      if (rows.is_open())
        rows << path << ',' << k << ',' << pb.num_segments() << ',' << min_duration(pb) << ','
             << to_string(r.info.status) << ',' << (r.success ? 1 : 0) << ',' << r.info.iterations << ','
             << 1e3 * (r.info.setup_time + r.info.solve_time) << '\n';
      its.push_back(r.info.iterations);
      nseg += pb.num_segments();
      ms += 1e3 * (r.info.setup_time + r.info.solve_time);
      if (r.success) {
        ++ok;
        ok_its += r.info.iterations;
      }
    }
    std::vector<int> sorted = its;
    std::sort(sorted.begin(), sorted.end());
    double sum = 0;
    for (int v : its) sum += v;
    const int n = static_cast<int>(its.size());
    std::printf("| %s | %d | %.1f | %d/%d (%.0f %%) | %.0f | %d | %d | %.0f | %.1f |\n",
                path.c_str(), n, nseg / n, ok, n, 100.0 * ok / n, sum / n, sorted[n / 2],
                sorted[std::min(n - 1, (9 * n) / 10)], ok ? ok_its / ok : NAN, ms / n);
    std::fflush(stdout);
  }
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  std::vector<std::string> a(argv + 1, argv + argc);
  auto opt = [&](const std::string& name, const std::string& dflt) {
    for (size_t i = 0; i + 1 < a.size(); ++i)
      if (a[i] == name) return a[i + 1];
    return dflt;
  };
  try {
    if (a.size() >= 3 && a[0] == "reference")
      return run_reference(a[1], a[2], std::stoi(opt("--ipopt-max-segments", "70")),
                           std::stoi(opt("--limit", "0")), opt("--fill", ""));
    if (a.size() >= 2 && a[0] == "table") {
      std::vector<std::string> sets;
      for (size_t i = 1; i < a.size(); ++i) {
        if (a[i] == "--config" || a[i] == "--cap" || a[i] == "--csv") {
          ++i;
          continue;
        }
        sets.push_back(a[i]);
      }
      return run_table(sets, opt("--config", ""), std::stoi(opt("--cap", "2000")), opt("--csv", ""));
    }
    if (a.size() >= 3 && a[0] == "evaluate")
      return run_evaluate(a[1], a[2], opt("--config", ""), std::stoi(opt("--cap", "2000")),
                          opt("--csv", ""));
  } catch (const std::exception& e) {
    std::fprintf(stderr, "atrs_bench_stopping: %s\n", e.what());
    return 1;
  }
  std::fprintf(
      stderr,
      "usage: %s reference PROBLEMS.json OUT.json [--ipopt-max-segments N] [--limit L]\n"
      "       %s evaluate PROBLEMS.json REFS.json [--config S.json] [--cap 2000] [--csv OUT.csv]\n"
      "       %s table SETS.json... [--config S.json] [--cap 2000] [--csv OUT.csv]\n",
      argv[0], argv[0], argv[0]);
  return 2;
}
