// Plans one problem of a bundled problem set with the installed ATRS library.
// Usage: atrs_minimal PROBLEMS.json [INDEX [POLICY.pt]]   (no policy: the heuristic re-splitter)
// Writes trajectory.json and trajectory.csv (50 Hz) to the working directory, then replans along a
// straight route through an empty 40 m box for 8 cycles with atrs::Replanner (receding horizon,
// a wall added and removed between cycles), printing each cycle's latency.
#include <cstdio>
#include <string>

#include <atrs/planner.hpp>
#include <atrs/replanner.hpp>

namespace {

int replan_demo(const atrs::PlannerOptions& base) {
  atrs::ReplannerOptions ro;
  ro.planner.method = base.method;
  ro.planner.policy_path = base.policy_path;
  const atrs::envgen::VoxelMap empty(Eigen::Vector3d::Zero(), 0.25, 160, 40, 16);  // 40 x 10 x 4 m
  atrs::Replanner replanner(empty, {Eigen::Vector3d(2, 5, 2), Eigen::Vector3d(36, 5, 2)}, ro);
  atrs::State x = replanner.reference(0.0);
  int failed = 0;
  for (int c = 0; c < 8; ++c) {
    const double t = 0.25 * c;
    if (c == 4) replanner.update_map(Eigen::Vector3d(x.p.x() + 5, 0, 0), Eigen::Vector3d(x.p.x() + 5.5, 6, 4), true);
    const atrs::ReplanResult r = replanner.replan(x, t);
    failed += r.success ? 0 : 1;
    std::printf("replan cycle %d: %s, %d iterations, %.2f ms (A* %.2f, corridors %.2f, solve %.2f, inference %.2f)\n",
                c, r.success ? "switched" : "kept the previous trajectory", r.plan.iterations, r.total_ms, r.astar_ms,
                r.corridor_ms, r.solve_ms, r.inference_ms);
    x = replanner.reference(t + 0.25);  // a perfect tracker
  }
  return failed == 0 ? 0 : 1;
}

}  // namespace

int main(int argc, char** argv) {
  if (argc < 2) {
    std::fprintf(stderr, "usage: %s PROBLEMS.json [INDEX [POLICY.pt]]\n", argv[0]);
    return 2;
  }
  try {
    const std::vector<atrs::Problem> problems = atrs::load_problem_set(argv[1]);
    const std::size_t index = argc > 2 ? std::stoul(argv[2]) : 0;
    atrs::PlannerOptions options;
    options.method = atrs::PlannerMethod::heuristic;
    if (argc > 3) {
      options.method = atrs::PlannerMethod::policy;
      options.policy_path = argv[3];
    }
    atrs::Planner planner(options);
    const atrs::PlanResult r = planner.plan(problems.at(index));
    std::printf("method %s: %s after %d iterations, %d splits, %d segments; solve %.2f ms, inference %.2f ms\n",
                atrs::to_string(options.method), r.success ? "success" : "no success", r.iterations, r.num_splits,
                r.trajectory.num_segments(), r.solve_ms, r.inference_ms);
    std::printf("feasibility: %s\n", r.feasibility.to_string().c_str());
    atrs::write_trajectory_json("trajectory.json", r.trajectory);
    atrs::write_trajectory_csv("trajectory.csv", r.trajectory, 50.0);
    if (!r.success) return 1;
    return replan_demo(options);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "atrs_minimal: error: %s\n", e.what());
    return 2;
  }
}
