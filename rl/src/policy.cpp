#include "atrs/rl/policy.hpp"

#include <algorithm>
#include <stdexcept>

namespace atrs::rl {

std::vector<Action> NonePolicy::act(const std::vector<Observation>& obs) {
  return std::vector<Action>(obs.size(), kNoSplitAction);
}

std::vector<Action> HeuristicPolicy::act(const std::vector<Observation>& obs) {
  std::vector<Action> a = NonePolicy().act(obs);
  if (obs.empty()) return a;
  const auto worst = std::max_element(obs.begin(), obs.end(), [](const Observation& x, const Observation& y) { return x[kObsLogEps] < y[kObsLogEps]; });
  a[static_cast<size_t>(worst - obs.begin())][kActGate] = 1.0f;
  return a;
}

void RuleSettings::validate() const {
  if (!(key == kObsLogEps || key == kObsLogDualNorm || key == kObsEnergyDensity || key == kObsDuration ||
        key == kObsMeanSpeedRatio || key == kObsPeakSpeedRatio))
    throw std::invalid_argument("rule.key: must be 0, 1, 2, 4, 11 or 12");
  if (!(slope >= -1.0 && slope <= 1.0)) throw std::invalid_argument("rule.slope: must be in [-1, 1]");
  if (!(eta >= 0.0 && eta <= 0.3)) throw std::invalid_argument("rule.eta: must be in [0, 0.3]");
  if (!(max_fill > 0.0 && max_fill <= 1.0)) throw std::invalid_argument("rule.max_fill: must be in (0, 1]");
  if (!(min_time_tightness >= 0.0 && min_time_tightness <= 4.0))
    throw std::invalid_argument("rule.min_time_tightness: must be in [0, 4]");
}

RulePolicy::RulePolicy(RuleSettings settings) : st_(settings) { st_.validate(); }

std::vector<Action> RulePolicy::act(const std::vector<Observation>& obs) {
  // Graded gates: 1 at the largest key entry, falling by 2 per unit of it below (a decade of the
  // logarithmic entries, a second of the duration; clipped at -1), so
  // the election picks the rule's segment (or, if that one is too short to split, the next in
  // line); ratio, bias and inflation are the same for every agent. Smooth targets make the rule
  // easy to clone; only the elected agent's split parameters matter.
  std::vector<Action> a = NonePolicy().act(obs);
  if (obs.empty()) return a;
  const std::size_t k = static_cast<std::size_t>(st_.key);
  const auto w = static_cast<std::size_t>(
      std::max_element(obs.begin(), obs.end(), [k](const Observation& x, const Observation& y) { return x[k] < y[k]; }) -
      obs.begin());
  const Observation& o = obs[w];
  if (!(o[kObsFill] < static_cast<float>(st_.max_fill) && (st_.slope <= -1.0 || o[kObsEpsSlope] > st_.slope) &&
        o[kObsTimeTightness] >= static_cast<float>(st_.min_time_tightness)))
    return a;
  for (std::size_t j = 0; j < obs.size(); ++j) {
    const float gate = std::clamp(1.0f - 2.0f * (obs[w][k] - obs[j][k]), -1.0f, 1.0f);
    a[j] = Action{gate, 0.0f, 0.0f, static_cast<float>(st_.eta / 0.3)};
  }
  return a;
}

const std::vector<BuiltinPolicy>& builtin_policies() {
  static const std::vector<BuiltinPolicy> table = {
      {"none", [](const RuleSettings&) { return std::unique_ptr<Policy>(std::make_unique<NonePolicy>()); }},
      {"heuristic", [](const RuleSettings&) { return std::unique_ptr<Policy>(std::make_unique<HeuristicPolicy>()); }},
      {"rule", [](const RuleSettings& rule) { return std::unique_ptr<Policy>(std::make_unique<RulePolicy>(rule)); }},
  };
  return table;
}

std::string builtin_policy_names() {
  std::string out;
  for (const BuiltinPolicy& p : builtin_policies())
    out += (out.empty() ? "'" : ", '") + p.name + (p.name == "none" ? "' (or 'top')" : "'");
  return out;
}

std::unique_ptr<Policy> make_builtin_policy(const std::string& name, const RuleSettings& rule) {
  const std::string key = name == "top" ? "none" : name;
  for (const BuiltinPolicy& p : builtin_policies())
    if (p.name == key) return p.make(rule);
  return nullptr;
}

EpisodeResult run_episode(ResplitEnv& env, Policy& policy, const std::function<void(const ResplitEnv&)>& on_step) {
  EpisodeResult r;
  if (on_step) on_step(env);
  while (!env.done()) {
    // Where no split can happen the actions are ignored: the policy is not asked.
    const StepResult s = env.step(env.splits_allowed()
                                      ? policy.act(env.observations())
                                      : std::vector<Action>(static_cast<std::size_t>(env.num_segments()), kNoSplitAction));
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
