// atrs plan: solve one or all problems of a problem set with the fixed-structure CADMM solver.
// Exit status: 0 every solve succeeded, 3 some solve ended without success, 2 bad input.
#include <cstdio>
#include <string>

#include "atrs/solver/cadmm.hpp"
#include "atrs/solver/json_io.hpp"
#include "commands.hpp"

namespace atrs::apps {

namespace {

struct PlanOptions {
  std::string problems;
  std::string config;
  std::string out;
  int index = -1;
  int threads = 0;
  std::string trace;
};

/// Solves with the step-wise API, recording the residuals of every iteration (CSV).
CadmmResult solve_traced(const Problem& pb, const CadmmSettings& st, std::string* csv) {
  CadmmSolver solver(st);
  solver.setup(pb);
  // One row per stopping check: the certificate's figures are computed only there.
  *csv += "iteration,primal_residual,dual_residual,energy,lower_bound,relative_gap,sample_violation\n";
  char row[200];
  while (solver.info().status == SolverStatus::unsolved && solver.info().iterations < st.max_iterations) {
    solver.step(st.check_interval);
    const CadmmInfo& in = solver.info();
    std::snprintf(row, sizeof row, "%d,%.6e,%.6e,%.9e,%.9e,%.6e,%.6e\n", in.iterations, in.primal_residual,
                  in.dual_residual, in.energy, in.lower_bound, in.relative_gap, in.sample_violation);
    *csv += row;
  }
  return solver.result();
}

void print_result(int index, const Problem& pb, const CadmmResult& r) {
  const CadmmInfo& in = r.info;
  std::printf("problem %d: %d segments, status %s, success %s\n", index, pb.num_segments(),
              to_string(in.status), r.success ? "yes" : "no");
  std::printf("  iterations %d, energy %.6g, certified gap %.2e (lower bound %.6g), primal residual %.3e\n",
              in.iterations, in.energy, in.relative_gap, in.lower_bound, in.primal_residual);
  std::printf("  setup %.3f ms, solve %.3f ms (%.2f us/segment-iteration)\n", 1e3 * in.setup_time,
              1e3 * in.solve_time, 1e6 * in.solve_time / std::max(1, in.iterations * in.num_segments));
  std::printf("  trajectory: %d segments, duration %.3f s, energy %.6g\n", r.trajectory.num_segments(),
              r.trajectory.total_duration(), r.trajectory.energy());
  std::printf("  feasibility: %s\n", r.feasibility.to_string().c_str());
}

}  // namespace

Command register_plan(CLI::App& app) {
  auto opt = std::make_shared<PlanOptions>();
  app.add_option("-p,--problem,--problems,problems", opt->problems, "Problem set (atrs-problems/1 JSON)")
      ->required()
      ->check(CLI::ExistingFile);
  app.add_option("-i,--index", opt->index, "Solve only this problem (default: all)");
  app.add_option("-c,--config", opt->config, "Solver settings JSON (default: built-in defaults)")->check(CLI::ExistingFile);
  app.add_option("-o,--out", opt->out, "Write the trajectory of the (last) solved problem as JSON");
  app.add_option("--trace", opt->trace, "Write the residuals of every iteration of the (last) problem as CSV");
  app.add_option("-t,--threads", opt->threads, "Worker threads (0 = all)")->check(CLI::NonNegativeNumber);
  return [opt]() {
    CadmmSettings settings = opt->config.empty() ? CadmmSettings{} : load_settings(opt->config);
    settings.num_threads = opt->threads;
    const std::vector<Problem> problems = load_problem_set(opt->problems);
    // Unwritable outputs fail here, before any solve.
    if (!opt->out.empty()) check_writable_file(opt->out, "--out");
    if (!opt->trace.empty()) check_writable_file(opt->trace, "--trace");
    if (opt->index >= static_cast<int>(problems.size()))
      throw std::invalid_argument("--index: " + std::to_string(opt->index) + " out of range, the set has " +
                                  std::to_string(problems.size()) + " problems");
    int failures = 0, attempted = 0;
    long iterations = 0, success_iterations = 0;
    for (int i = 0; i < static_cast<int>(problems.size()); ++i) {
      if (opt->index >= 0 && i != opt->index) continue;
      std::string trace;
      const CadmmResult r = opt->trace.empty() ? solve_problem(problems[i], settings)
                                               : solve_traced(problems[i], settings, &trace);
      if (!opt->trace.empty()) write_text_file(opt->trace, trace);
      if (r.info.status == SolverStatus::invalid_input)
        throw std::invalid_argument("problems[" + std::to_string(i) + "]: " + r.info.message);
      print_result(i, problems[i], r);
      failures += r.success ? 0 : 1;
      ++attempted;
      iterations += r.info.iterations;
      success_iterations += r.success ? r.info.iterations : 0;
      if (!opt->out.empty() && r.info.status != SolverStatus::invalid_input)
        write_text_file(opt->out, trajectory_to_json(r.trajectory, 1));
    }
    const int successes = attempted - failures;
    std::printf("summary: %d of %d problems successful (solved and densely feasible); mean iterations %.0f, "
                "of the successful %.0f\n",
                successes, attempted, attempted ? static_cast<double>(iterations) / attempted : 0.0,
                successes ? static_cast<double>(success_iterations) / successes : 0.0);
    return failures > 0 ? 3 : 0;  // 3: a solve ended without success; 2 (bad input) comes from main
  };
}

}  // namespace atrs::apps
