#pragma once
// Policies that drive a ResplitEnv: none (the fixed-structure TOP baseline), heuristic (split the
// segment with the largest residual at 0.5 / 0.5 without inflation at every decision step), and,
// in atrs_rl, the learned TorchScript policy. All share the env's cadence and iteration budget.

#include <functional>
#include <memory>
#include <string>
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

/// A fixed re-splitting rule, used as the trainer's demonstration teacher and as a baseline.
/// At every decision step: elect the segment with the largest observation entry `key`
/// (0 = log10 eps_i, 1 = log10 ||y_i||, 2 = energy density J_i/T_i, 4 = duration T_i, 11 / 12 = mean /
/// peak speed over v_max, ObsIndex), and split it at its
/// arc-length midpoint (r_s = 0.5, time ratio at that point) with inflation `eta` if its residual
/// history slope (entry 3) is above `slope` and N < max_fill N_max (entry 10 below max_fill). A pure function of
/// the observations, so a network can represent it. The gates are graded (1 at the elected
/// segment, 2 less per unit of `key` below it) so that the rule is smooth to clone.
struct RuleSettings {
  int key = 2;          ///< observation entry that elects the segment, in {0, 1, 2, 4, 11, 12}
  double slope = -1.0;  ///< split only if tanh(slope of log eps history) > this; -1 = always
  double eta = 0.3;     ///< inflation, in [0, 0.3]
  double max_fill = 1.0;  ///< split only while N / N_max (entry 10) is below this, in (0, 1]
  /// split only while the chain's time tightness (entry kObsTimeTightness, an extended
  /// observation) is at least this, in [0, 4]; 0 = regardless of it
  double min_time_tightness = 0.0;
  /// Throws std::invalid_argument naming the bad field.
  void validate() const;
};
class RulePolicy final : public Policy {
 public:
  explicit RulePolicy(RuleSettings settings = {});
  std::vector<Action> act(const std::vector<Observation>& obs) override;

 private:
  RuleSettings st_;
};

/// The built-in policies, one entry each in policy.cpp: make_builtin_policy, the error messages
/// and `atrs evaluate`'s methods read this list, so a new policy is its class and its entry.
struct BuiltinPolicy {
  std::string name;
  std::function<std::unique_ptr<Policy>(const RuleSettings&)> make;
};
const std::vector<BuiltinPolicy>& builtin_policies();
/// The built-in names, as error messages list them: 'none' (or 'top'), 'heuristic', 'rule'.
std::string builtin_policy_names();

/// The entry of builtin_policies() called `name` ("top" is "none", the fixed structure), made
/// with `rule` where it takes it; nullptr for any other name (rl::make_policy,
/// policy_factory.hpp, also reads policy files).
std::unique_ptr<Policy> make_builtin_policy(const std::string& name, const RuleSettings& rule = {});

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
