#pragma once
// Policies that drive a ResplitEnv: none (the fixed-structure TOP baseline), heuristic (split the
// segment with the largest residual at 0.5 / 0.5 without inflation at every decision step), and,
// in atrs_rl, the learned TorchScript policy. All share the env's cadence and iteration budget.

#include <functional>
#include <memory>
#include <vector>

#include "atrs/rl/env.hpp"

namespace atrs::rl {

class Policy {
 public:
  virtual ~Policy() = default;
  /// One action per observation (same order).
  virtual std::vector<Action> act(const std::vector<Observation>& obs) = 0;
};

/// Never splits: the fixed structure.
class NonePolicy final : public Policy {
 public:
  std::vector<Action> act(const std::vector<Observation>& obs) override;
};

/// Highest log10 eps_i gets gate 1 and ratio/bias/inflation that decode to 0.5 / 0.5 / 0.
class HeuristicPolicy final : public Policy {
 public:
  std::vector<Action> act(const std::vector<Observation>& obs) override;
};

struct EpisodeResult {
  bool success = false;
  int iterations = 0;
  int splits = 0;
  int segments = 0;
  double energy = 0.0;
  double solve_time = 0.0;  ///< s, solver time of the episode
};

/// Runs the env to its end with the policy; `on_step` (optional) sees the env after its first
/// interval and after every decision step.
EpisodeResult run_episode(ResplitEnv& env, Policy& policy, const std::function<void(const ResplitEnv&)>& on_step = {});

}  // namespace atrs::rl
