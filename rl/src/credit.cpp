#include "atrs/rl/credit.hpp"

#include <algorithm>

namespace atrs::rl {

double continuation_cost(const Outcome& o, const CreditSettings& credit, int max_iterations) {
  return o.success ? static_cast<double>(o.iterations) : credit.failure_factor * max_iterations;
}

SplitCredit::SplitCredit(double c0) : c0_(std::max(1.0, c0)), previous_(c0_) {}

double SplitCredit::credit(double cost, double act_reward, const CreditSettings& settings) {
  const double r = settings.saving * (previous_ - cost) / c0_ + act_reward;
  previous_ = cost;
  return r;
}

double SplitCredit::credit_fork(double cost, double act_reward, const CreditSettings& settings) const {
  return settings.saving * (c0_ - cost) / c0_ + act_reward;
}

}  // namespace atrs::rl
