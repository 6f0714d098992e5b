#include "atrs/rl/env.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>

#include "atrs/rl/policy.hpp"

namespace atrs::rl {

namespace {

double safe_log10(double x) { return std::log10(std::max(x, 1e-12)); }
double energy_density(const SegmentMetrics& m) { return safe_log10(m.energy / m.duration); }
// A peak-to-limit ratio as observed: clipped to [0, 4] (a NaN iterate reads 4, i.e. "far over").
double tightness(double ratio) { return std::isnan(ratio) ? 4.0 : std::clamp(ratio, 0.0, 4.0); }

}  // namespace

void EnvSettings::validate() const {
  solver.validate();
  auto bad = [](const std::string& f, const char* why) { throw std::invalid_argument("env." + f + ": " + why); };
  if (decision_interval < 1) bad("decision_interval", "must be >= 1");
  if (!(gate_threshold > -1 && gate_threshold < 1)) bad("gate_threshold", "must be in (-1, 1)");
  if (!(n_max_factor >= 1)) bad("n_max_factor", "must be >= 1");
  if (!(hard_cap_factor >= 1)) bad("hard_cap_factor", "must be >= 1");
  if (!(min_split_duration >= 0)) bad("min_split_duration", "must be >= 0");
  if (!(min_time_tightness >= 0 && min_time_tightness <= 4)) bad("min_time_tightness", "must be in [0, 4]");
  const RewardWeights& w = reward;
  for (double v : {w.progress, w.step, w.iteration_bonus, w.split, w.balance, w.inflation, w.guidance, w.success,
                   w.failure})
    if (!(std::isfinite(v) && v >= 0)) bad("reward", "every weight must be finite and >= 0");
}

SplitParams decode_action(const Action& raw) {
  auto c = [](float v) { return std::clamp(static_cast<double>(v), -1.0, 1.0); };
  SplitParams p;
  p.spatial_ratio = std::clamp(0.4 * c(raw[kActRatio]) + 0.5, 0.1, 0.9);  // clamp: 0.4 * -1 + 0.5 < 0.1 in floating point
  p.time_offset = 0.2 * c(raw[kActBias]);
  p.time_ratio = std::clamp(p.spatial_ratio + p.time_offset, 0.1, 0.9);
  p.inflation = std::max(0.0, 0.3 * c(raw[kActInflation]));
  return p;
}

std::optional<int> elect(const std::vector<Action>& actions, double gate_threshold) {
  std::optional<int> best;
  for (int i = 0; i < static_cast<int>(actions.size()); ++i)
    if (actions[i][kActGate] > gate_threshold && (!best || actions[i][kActGate] > actions[*best][kActGate])) best = i;
  return best;
}

double history_slope(const std::vector<double>& y) {
  const int n = static_cast<int>(y.size());
  if (n < 2) return 0.0;
  const double xm = 0.5 * (n - 1);
  double ym = 0;
  for (double v : y) ym += v;
  ym /= n;
  double sxy = 0, sxx = 0;
  for (int k = 0; k < n; ++k) {
    sxy += (k - xm) * (y[k] - ym);
    sxx += (k - xm) * (k - xm);
  }
  return sxy / sxx;
}

const char* to_string(ObservationSet s) { return s == ObservationSet::paper ? "paper" : "extended"; }

ObservationSet observation_set_from_string(const std::string& s, const std::string& field) {
  if (s == "paper") return ObservationSet::paper;
  if (s == "extended") return ObservationSet::extended;
  throw std::invalid_argument(field + ": must be \"paper\" or \"extended\", not \"" + s + "\"");
}

std::vector<Observation> build_observations(const std::vector<SegmentMetrics>& metrics, int n_max,
                                            int decision_interval, ObservationSet set) {
  const int n = static_cast<int>(metrics.size());
  std::vector<Observation> obs(n);
  if (n == 0) return obs;
  double max_eps = 0, max_y = 0, max_jbar = -1e300, mean_eps = 0;
  double max_mean = 0, max_peak = 0;
  for (const auto& m : metrics) {
    max_eps = std::max(max_eps, m.epsilon);
    max_y = std::max(max_y, m.dual_norm);
    max_jbar = std::max(max_jbar, energy_density(m));
    mean_eps += m.epsilon / n;
    max_mean = std::max(max_mean, tightness(m.mean_speed_ratio));
    max_peak = std::max(max_peak, tightness(m.peak_speed_ratio));
  }
  const double tau = time_tightness(metrics);
  const bool extended = set == ObservationSet::extended;
  for (int i = 0; i < n; ++i) {
    const SegmentMetrics& m = metrics[i];
    const double eps_l = m.left_residual * m.left_residual, eps_r = m.right_residual * m.right_residual;
    Observation& o = obs[i];
    o[kObsLogEps] = static_cast<float>(safe_log10(m.epsilon));
    o[kObsLogDualNorm] = static_cast<float>(safe_log10(m.dual_norm));
    o[kObsEnergyDensity] = static_cast<float>(energy_density(m));
    o[kObsEpsSlope] = static_cast<float>(std::tanh(history_slope(m.log_epsilon_history) * decision_interval));
    o[kObsDuration] = static_cast<float>(m.duration);
    o[kObsBoundaryBalance] = static_cast<float>(std::tanh(safe_log10(eps_r) - safe_log10(eps_l)));
    o[kObsLogMaxEps] = static_cast<float>(safe_log10(max_eps));
    o[kObsLogMaxDualNorm] = static_cast<float>(safe_log10(max_y));
    o[kObsMaxEnergyDensity] = static_cast<float>(max_jbar);
    o[kObsLogMeanEps] = static_cast<float>(safe_log10(mean_eps));
    o[kObsFill] = static_cast<float>(static_cast<double>(n) / n_max);
    o[kObsMeanSpeedRatio] = extended ? static_cast<float>(tightness(m.mean_speed_ratio)) : 0.0f;
    o[kObsPeakSpeedRatio] = extended ? static_cast<float>(tightness(m.peak_speed_ratio)) : 0.0f;
    o[kObsMaxMeanSpeedRatio] = extended ? static_cast<float>(max_mean) : 0.0f;
    o[kObsMaxPeakSpeedRatio] = extended ? static_cast<float>(max_peak) : 0.0f;
    o[kObsTimeTightness] = extended ? static_cast<float>(tau) : 0.0f;
  }
  return obs;
}

ResplitEnv::ResplitEnv(const Problem& problem, int k_base, EnvSettings settings)
    : st_(std::move(settings)), solver_(st_.solver), k_base_(k_base) {
  st_.validate();
  solver_.setup(problem);
  n_max_ = static_cast<int>(std::ceil(st_.n_max_factor * problem.num_segments()));
  const SolverStatus status = solver_.step(st_.decision_interval);
  done_ = status != SolverStatus::unsolved;
  success_ = status == SolverStatus::solved && solver_.result().success;
  observe();
}

SplitParams ResplitEnv::resolve(int segment, const Action& a) const {
  SplitParams p = decode_action(a);
  if (st_.time_ratio_from_arc)
    p.time_ratio = std::clamp(solver_.split_time_fraction(segment, p.spatial_ratio) + p.time_offset, 0.1, 0.9);
  return p;
}

double time_tightness(const std::vector<SegmentMetrics>& metrics) {
  double cruise = 0, time = 0;  // cruise: sum_i L_i / v_max (s)
  for (const auto& m : metrics) {
    cruise += tightness(m.mean_speed_ratio) * m.duration;
    time += m.duration;
  }
  return time > 0 ? tightness((cruise + metrics.front().speed_up_time) / time) : 0.0;
}

bool ResplitEnv::splits_allowed() const {
  if (done_) return false;
  if (num_segments() >= static_cast<int>(std::ceil(st_.hard_cap_factor * n_max_))) return false;
  const StoppingCriteria& stop = st_.solver.stop;
  if (st_.split_after_refinement && stop.polish && stop.refine_interval > 0 &&
      iterations() < structure_since_ + stop.refine_interval)
    return false;
  return st_.min_time_tightness <= 0 || time_tightness(solver_.segment_metrics()) >= st_.min_time_tightness;
}

std::optional<int> ResplitEnv::elect_eligible(const std::vector<Action>& actions,
                                              std::vector<SplitParams>& params) const {
  if (!splits_allowed()) return std::nullopt;  // the hard cap and the time-tightness gate
  const int n = num_segments();
  // Agents whose split would create a too-short child do not take part in the election.
  std::vector<Action> eligible = actions;
  params.assign(n, SplitParams{});
  const auto& metrics = solver_.segment_metrics();
  for (int j = 0; j < n; ++j) {
    if (!(actions[j][kActGate] > st_.gate_threshold)) continue;
    params[j] = resolve(j, actions[j]);
    const SplitParams& p = params[j];
    const double T = (1.0 + p.inflation) * metrics[j].duration;
    if (std::min(p.time_ratio, 1.0 - p.time_ratio) * T < st_.min_split_duration) eligible[j][kActGate] = -1.0f;
  }
  return elect(eligible, st_.gate_threshold);
}

std::optional<int> ResplitEnv::elected(const std::vector<Action>& actions) const {
  if (static_cast<int>(actions.size()) != num_segments())
    throw std::invalid_argument("ResplitEnv::elected: " + std::to_string(actions.size()) + " actions for " +
                                std::to_string(num_segments()) + " segments");
  if (done_) return std::nullopt;
  std::vector<SplitParams> params;
  return elect_eligible(actions, params);
}

Outcome ResplitEnv::outcome() const { return {iterations(), success_}; }

Outcome ResplitEnv::continue_without_splits() const {
  if (done_) return outcome();
  ResplitEnv copy(*this);
  const std::vector<Action> none(static_cast<std::size_t>(copy.num_segments()), kNoSplitAction);
  while (!copy.done()) copy.step(none);
  return copy.outcome();
}

void ResplitEnv::observe() {
  obs_ = build_observations(solver_.segment_metrics(), n_max_, st_.decision_interval, st_.observation);
}

StepResult ResplitEnv::step(const std::vector<Action>& actions, double guidance_decay) {
  const int n = num_segments();
  if (static_cast<int>(actions.size()) != n)
    throw std::invalid_argument("ResplitEnv::step: " + std::to_string(actions.size()) + " actions for " +
                                std::to_string(n) + " segments");
  if (done_) throw std::logic_error("ResplitEnv::step: episode is over");
  const RewardWeights& w = st_.reward;
  StepResult res;
  res.rewards.assign(n, 0.0f);
  res.next_index.resize(n);
  for (int j = 0; j < n; ++j) res.next_index[j] = j;
  const double log_max_before = obs_.front()[kObsLogMaxEps];

  double r_act = 0.0;
  std::vector<SplitParams> params;
  res.split = elect_eligible(actions, params);
  std::vector<Action> fallback;
  if (!res.split && st_.split_if_infeasible && solver_.info().infeasible) {
    RuleSettings longest;
    longest.key = kObsDuration;
    longest.eta = 0.3;
    fallback = RulePolicy(longest).act(obs_);
    res.split = elect_eligible(fallback, params);
  }
  const std::vector<Action>& acted = fallback.empty() ? actions : fallback;
  if (res.split) {
    const int i = *res.split;
    const SplitParams p = params[i];  // resolved above: the elected gate is above the threshold
    solver_.split({i, p.spatial_ratio, p.time_ratio, p.inflation});
    structure_since_ = iterations();
    const auto& m = solver_.segment_metrics();
    const double balance = std::abs(energy_density(m[i]) - energy_density(m[i + 1]));
    const double delta = obs_[i][kObsBoundaryBalance];
    const double toward = std::max(0.0, delta * (std::clamp(static_cast<double>(acted[i][kActRatio]), -1.0, 1.0) +
                                                 std::clamp(static_cast<double>(acted[i][kActBias]), -1.0, 1.0)));
    r_act = -w.split - w.balance * balance - w.inflation * p.inflation - w.guidance * toward * guidance_decay;
    res.split_reward = r_act;
    for (int j = i + 1; j < n; ++j) res.next_index[j] = j + 1;
  }

  const SolverStatus status = solver_.step(st_.decision_interval);
  if (status != SolverStatus::unsolved) {
    done_ = true;
    res.success = status == SolverStatus::solved && solver_.result().success;
    success_ = res.success;
  } else if (solver_.info().iterations >= st_.solver.max_iterations) {
    done_ = true;
  }
  res.done = done_;
  observe();
  if (res.split) {  // the split agent continues as its child with the larger residual
    const int i = *res.split;
    res.next_index[i] = obs_[i + 1][kObsLogEps] > obs_[i][kObsLogEps] ? i + 1 : i;
  }
  double r_sys = w.progress * (log_max_before - obs_.front()[kObsLogMaxEps]) - w.step;
  if (done_) {
    if (!res.success) r_sys -= w.failure;
    else if (num_segments() >= n_max_) r_sys += 0.5 * w.success;
    else r_sys += w.success + w.iteration_bonus * (k_base_ - iterations());
  }
  for (int j = 0; j < n; ++j) res.rewards[j] = static_cast<float>(r_sys + (res.split && j == *res.split ? r_act : 0.0));
  return res;
}

}  // namespace atrs::rl
