#pragma once
// Counterfactual credit of splits (CreditSettings; docs/METHOD.md, "counterfactual credit").
// Torch-free.
//
// An episode's cost C is its continuation's iterations if it solves, else failure_factor times
// the iteration cap. C_0 is the cost with no split at all (the fixed structure's run), C_k the
// cost once the k-th split is made and no further one. The k-th split's reward is
//   r_k = saving (C_{k-1} - C_k) / C_0 + r_act,
// r_act the environment's split reward; the savings telescope, so an episode's splits together
// earn saving (C_0 - C_final) / C_0. An exploratory split made on a copy of the environment is
// credited against C_0 and leaves the episode's reference alone. A decision with no split changes
// nothing: its reward is 0.

#include "atrs/rl/env.hpp"
#include "atrs/rl/train_settings.hpp"

namespace atrs::rl {

/// C: iterations if `o` solved, else failure_factor * max_iterations.
double continuation_cost(const Outcome& o, const CreditSettings& credit, int max_iterations);

/// The credit of one episode's splits, in the order they are made.
class SplitCredit {
 public:
  /// c0: the episode's cost with no split (floored at 1, so that savings stay finite).
  explicit SplitCredit(double c0 = 1.0);
  double c0() const { return c0_; }
  /// C_{k-1}: the reference of the next split.
  double previous() const { return previous_; }
  /// The saving part (C_{k-1} - C_k) / C_0 of the split whose continuation costs `cost`.
  double saving(double cost) const { return (previous_ - cost) / c0_; }
  /// r_k for the split whose continuation costs `cost`; that cost becomes the next reference.
  double credit(double cost, double act_reward, const CreditSettings& settings);
  /// An exploratory split on a copy: saving (C_0 - cost) / C_0 + r_act; the reference is unchanged.
  double credit_fork(double cost, double act_reward, const CreditSettings& settings) const;

 private:
  double c0_ = 1, previous_ = 1;
};

}  // namespace atrs::rl
