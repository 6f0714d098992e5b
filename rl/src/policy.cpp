#include "atrs/rl/policy.hpp"

#include <algorithm>

namespace atrs::rl {

std::vector<Action> NonePolicy::act(const std::vector<Observation>& obs) {
  return std::vector<Action>(obs.size(), Action{-1.0f, 0.0f, 0.0f, -1.0f});
}

std::vector<Action> HeuristicPolicy::act(const std::vector<Observation>& obs) {
  std::vector<Action> a = NonePolicy().act(obs);
  if (obs.empty()) return a;
  const auto worst = std::max_element(obs.begin(), obs.end(), [](const Observation& x, const Observation& y) { return x[0] < y[0]; });
  a[static_cast<size_t>(worst - obs.begin())][0] = 1.0f;
  return a;
}

EpisodeResult run_episode(ResplitEnv& env, Policy& policy, const std::function<void(const ResplitEnv&)>& on_step) {
  EpisodeResult r;
  if (on_step) on_step(env);
  while (!env.done()) {
    const StepResult s = env.step(policy.act(env.observations()));
    r.splits += s.split ? 1 : 0;
    r.success = s.success;
    if (on_step) on_step(env);
  }
  const CadmmSolver& solver = env.solver();
  r.iterations = solver.info().iterations;
  r.segments = solver.num_segments();
  r.energy = solver.trajectory().energy();
  r.solve_time = solver.info().solve_time;
  return r;
}

}  // namespace atrs::rl
