// atrs plan: solve one or all problems of a problem set with the fixed-structure CADMM solver, or
// (--map) plan start -> goal on the user's own point cloud (PLY): voxelize, front end, solve.
// Exit status: 0 every solve succeeded, 3 some solve ended without success, 2 bad input (a start
// or goal inside an obstacle included).
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <optional>
#include <sstream>
#include <string>
#include <utility>
#include <vector>

#include "atrs/envgen/point_cloud.hpp"
#ifdef ATRS_WITH_TORCH
#include "atrs/planner.hpp"
#endif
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
  // --map mode
  std::string map, start, goal, bounds, method = "top", policy;
  double resolution = 0, robot_radius = 0.3, clearance = 0.5;
};

int plan_on_map(const PlanOptions& o) {
#ifndef ATRS_WITH_TORCH
  (void)o;
  throw std::invalid_argument("--map: this atrs was built without LibTorch (the planner library)");
#else
  if (o.start.empty() || o.goal.empty()) throw std::invalid_argument("--map: --start and --goal are required");
  const auto s = parse_numbers(o.start, 3, "--start"), g = parse_numbers(o.goal, 3, "--goal");
  State start, goal;
  start.p = Eigen::Vector3d(s[0], s[1], s[2]);
  goal.p = Eigen::Vector3d(g[0], g[1], g[2]);
  PlannerOptions popt;
  popt.method = planner_method_from_string(o.method);
  popt.policy_path = o.policy;
  popt.solver = o.config.empty() ? CadmmSettings{} : load_settings(o.config);
  popt.threads = o.threads;
  Planner planner(popt);  // validates the options and loads the policy before the map work
  if (!o.out.empty()) check_writable_file(o.out, "--out");
  // Sizes from the command line against the grid caps, before the cloud is read or anything allocated.
  envgen::CloudMapRequest req;
  req.path = o.map;
  req.resolution = o.resolution;
  if (!o.bounds.empty()) {
    const auto b = parse_numbers(o.bounds, 6, "--bounds");
    req.bounds = envgen::Bounds{Eigen::Vector3d(b[0], b[1], b[2]), Eigen::Vector3d(b[3], b[4], b[5])};
  }
  req.keep_inside = {start.p, goal.p};
  req.robot_radius = o.robot_radius;
  req.clearance = o.clearance;
  const envgen::CloudMap cm = envgen::load_cloud_map(req, kCloudOptionNames);
  const envgen::VoxelMap& raw = cm.raw;
  std::printf("map %s: %zu points -> %d x %d x %d voxels of %.3g m, %.1f %% occupied\n", o.map.c_str(),
              cm.points, raw.nx(), raw.ny(), raw.nz(), raw.resolution(), 100.0 * raw.density());
  for (const auto& [name, p] : {std::pair<const char*, Eigen::Vector3d>{"--start", start.p}, {"--goal", goal.p}}) {
    if (!raw.contains(p))
      throw std::invalid_argument(std::string(name) + ": lies outside the map's bounds");
    if (raw.occupied_at(p)) throw std::invalid_argument(std::string(name) + ": lies inside an obstacle of the map");
  }
  const PlanningMap pm = PlanningMap::from_raw(raw, o.robot_radius, o.clearance);
  const MapPlanResult r = planner.plan(pm, start, goal);
  const FrontEndResult& fe = r.front_end;
  if (fe.status == FrontEndStatus::start_blocked)
    throw std::invalid_argument("--start: within --robot-radius of an obstacle (no free voxel nearby)");
  if (fe.status == FrontEndStatus::goal_blocked)
    throw std::invalid_argument("--goal: within --robot-radius of an obstacle");
  std::printf("front end: %s, %zu path points, %d segments (A* %.1f ms, corridors %.1f ms)%s%s\n",
              to_string(fe.status), fe.path.size(), fe.problem.num_segments(), fe.astar_ms, fe.corridor_ms,
              fe.message.empty() ? "" : ": ", fe.message.c_str());
  if (fe.status != FrontEndStatus::ok) return 3;
  const PlanResult& p = r.plan;
  std::printf("plan: method %s, status %s, success %s, %d iterations, %d splits, %.2f ms (inference %.2f ms)\n",
              to_string(popt.method), to_string(p.status), p.success ? "yes" : "no", p.iterations, p.num_splits,
              p.total_ms, p.inference_ms);
  std::printf("  trajectory: %d segments, duration %.3f s, energy %.6g; feasibility: %s\n", p.trajectory.num_segments(),
              p.trajectory.total_duration(), p.trajectory.energy(), p.feasibility.to_string().c_str());
  if (!o.out.empty()) write_trajectory_json(o.out, p.trajectory);
  return r.success ? 0 : 3;
#endif
}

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
  // Exactly one input: a problem set, or a point cloud to plan on (a parse error with usage otherwise).
  auto* input = app.add_option_group("input", "What to plan: a problem set or a point cloud (one of them)");
  input->add_option("-p,--problem,--problems,problems", opt->problems, "Problem set (atrs-problems/1 JSON)")
      ->check(CLI::ExistingFile);
  CLI::Option* map = input->add_option("--map", opt->map, "Plan start -> goal on this point cloud (PLY: ascii or binary) instead")
      ->check(CLI::ExistingFile);
  input->require_option(1);
  // The point-cloud options are a parse error with a problem set (solved by the fixed structure).
  app.add_option("--start", opt->start, "With --map: start position x,y,z (at rest)")->needs(map);
  app.add_option("--goal", opt->goal, "With --map: goal position x,y,z (at rest)")->needs(map);
  app.add_option("--resolution", opt->resolution, "With --map: voxel edge (m; default: the file's atrs comment, else 0.25)")
      ->needs(map);
  app.add_option("--bounds", opt->bounds, "With --map: grid bounds x0,y0,z0,x1,y1,z1 (default: the file's, else the cloud's box)")
      ->needs(map);
  app.add_option("--robot-radius", opt->robot_radius, "With --map: obstacle inflation (m)")->check(CLI::NonNegativeNumber)->needs(map);
  app.add_option("--clearance", opt->clearance, "With --map: extra clearance A* prefers (m)")->check(CLI::NonNegativeNumber)->needs(map);
  app.add_option("--method", opt->method, "With --map: top, heuristic, rule or atrs (needs --policy)")
      ->check(CLI::IsMember({"top", "none", "heuristic", "rule", "atrs", "policy"}))
      ->needs(map);
  app.add_option("--policy", opt->policy, "With --map: TorchScript policy for --method atrs")->needs(map);
  app.add_option("-i,--index", opt->index, "Solve only this problem (default: all)");
  app.add_option("-c,--config", opt->config, "Solver settings JSON (default: built-in defaults)")->check(CLI::ExistingFile);
  app.add_option("-o,--out", opt->out, "Write the trajectory of the (last) solved problem as JSON");
  app.add_option("--trace", opt->trace, "Write the residuals of every iteration of the (last) problem as CSV");
  app.add_option("-t,--threads", opt->threads, "Worker threads (0 = all)")->check(CLI::NonNegativeNumber);
  return [opt]() {
    if (!opt->map.empty()) return plan_on_map(*opt);
    if (opt->problems.empty()) throw std::invalid_argument("--problems: a problem set (or --map) is required");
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
      CadmmResult r;
      try {
        r = opt->trace.empty() ? solve_problem(problems[i], settings) : solve_traced(problems[i], settings, &trace);
      } catch (const std::invalid_argument& e) {
        throw std::invalid_argument("problems[" + std::to_string(i) + "]: " + e.what());
      }
      if (!opt->trace.empty()) write_text_file(opt->trace, trace);
      print_result(i, problems[i], r);
      failures += r.success ? 0 : 1;
      ++attempted;
      iterations += r.info.iterations;
      success_iterations += r.success ? r.info.iterations : 0;
      if (!opt->out.empty())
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

const CommandRegistration kPlanCommand{{"plan", register_plan,
                                       "Solve problems of a problem set with the CADMM solver, or plan start -> goal on a point cloud (--map)", 10, false}};
}  // namespace atrs::apps
