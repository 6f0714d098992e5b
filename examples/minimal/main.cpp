// Plans one problem of a bundled problem set with the installed ATRS library.
// Usage: atrs_minimal PROBLEMS.json [INDEX [POLICY.pt]]   (no policy: the heuristic re-splitter)
// Writes trajectory.json and trajectory.csv (50 Hz) to the working directory.
#include <cstdio>
#include <string>

#include <atrs/planner.hpp>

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
    return r.success ? 0 : 1;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "atrs_minimal: error: %s\n", e.what());
    return 2;
  }
}
