// Fixed structure (none) vs the heuristic re-splitting policy on a problem set, through the same
// ResplitEnv cadence and budget. Prints a markdown row per policy.
//   atrs_bench_policies PROBLEMS.json [decision_interval]
// ATRS_SOLVER=settings.json: solver settings (atrs plan -c format) instead of the defaults;
// ATRS_NMAX=F: segment budget N_max = ceil(F * N_0) (EnvSettings::n_max_factor, default 1.5).
#include <cstdio>
#include <cstdlib>
#include <memory>
#include <string>
#include <utility>
#include <vector>

#include "atrs/rl/env.hpp"
#include "atrs/rl/policy.hpp"
#include "atrs/solver/json_io.hpp"

using namespace atrs;
using namespace atrs::rl;

namespace {

/// A fixed rule for comparison: split the segment with the largest residual when its residual
/// history is flat (tanh slope above `slope`) and its log10 eps is above `min_log_eps`, with
/// spatial/time ratio 0.5 and inflation `eta`, at most `max_splits` times.
class StagnationRule final : public Policy {
 public:
  StagnationRule(double slope, double min_log_eps, double eta, int max_splits, int key = 0)
      : slope_(slope), min_log_eps_(min_log_eps), eta_(eta), max_splits_(max_splits), key_(key) {}
  std::vector<Action> act(const std::vector<Observation>& obs) override {
    std::vector<Action> a = NonePolicy().act(obs);
    if (obs.empty() || splits_ >= max_splits_) return a;
    int w = 0;
    for (int i = 1; i < static_cast<int>(obs.size()); ++i)
      if (obs[i][key_] > obs[w][key_]) w = i;
    if (obs[w][rl::kObsEpsSlope] > slope_ && obs[w][rl::kObsLogEps] > min_log_eps_) {
      a[w] = Action{1.0f, 0.0f, 0.0f, static_cast<float>(eta_ / 0.3)};
      ++splits_;
    }
    return a;
  }
  void reset() { splits_ = 0; }

 private:
  double slope_, min_log_eps_, eta_;
  int max_splits_, key_, splits_ = 0;
};

}  // namespace

int main(int argc, char** argv) {
  if (argc < 2) {
    std::fprintf(stderr, "usage: %s PROBLEMS.json [decision_interval]\n", argv[0]);
    return 2;
  }
  const std::vector<Problem> problems = load_problem_set(argv[1]);
  EnvSettings st;
  if (argc > 2) st.decision_interval = std::atoi(argv[2]);
  if (const char* f = std::getenv("ATRS_SOLVER")) st.solver = load_settings(f);
  if (const char* f = std::getenv("ATRS_NMAX")) st.n_max_factor = std::atof(f);
  st.validate();
  std::vector<int> k_base;
  for (const Problem& pb : problems) k_base.push_back(solve_problem(pb, st.solver).info.iterations);
  std::printf("| policy | decision interval | successes | mean iterations | mean splits | mean energy | solve time (ms) |\n|---|---|---|---|---|---|---|\n");
  // The built-in policies through the factory. The rule is the trainer's teacher (defaults: energy
  // density, eta 0.3, until N_max); ATRS_RULE="key,slope,eta[,max_fill]" overrides its settings.
  RuleSettings rule_st;
  if (const char* r = std::getenv("ATRS_RULE")) std::sscanf(r, "%d,%lf,%lf,%lf", &rule_st.key, &rule_st.slope, &rule_st.eta, &rule_st.max_fill);
  const std::unique_ptr<Policy> none = make_builtin_policy("none", rule_st), heuristic = make_builtin_policy("heuristic", rule_st),
                                rule = make_builtin_policy("rule", rule_st);
  std::vector<std::pair<std::string, Policy*>> policies = {
      {"none (TOP)", none.get()}, {"heuristic", heuristic.get()}, {"rule (RulePolicy)", rule.get()}};
  std::vector<std::unique_ptr<StagnationRule>> rules;
  // Rules: ATRS_RULES="slope,min_log_eps,eta,max_splits[,key];..." (for example "-0.1,-6,0.2,3"):
  // key is the observation entry that elects the segment (0 = log10 eps_i, 1 = log10 ||y_i||,
  // 2 = energy density J_i/T_i).
  if (const char* env_rules = std::getenv("ATRS_RULES")) {
    std::string all = env_rules;
    std::size_t pos = 0;
    while (pos < all.size()) {
      const std::size_t end = std::min(all.find(';', pos), all.size());
      const std::string item = all.substr(pos, end - pos);
      double sl = 0, le = 0, eta = 0;
      int ms = 0, key = 0;
      if (std::sscanf(item.c_str(), "%lf,%lf,%lf,%d,%d", &sl, &le, &eta, &ms, &key) >= 4) {
        rules.push_back(std::make_unique<StagnationRule>(sl, le, eta, ms, key));
        policies.emplace_back("rule slope>" + std::to_string(sl).substr(0, 5) + " logeps>" + std::to_string(le).substr(0, 5) +
                                  " eta " + std::to_string(eta).substr(0, 4) + " max " + std::to_string(ms) +
                                  " key " + std::to_string(key),
                              rules.back().get());
      }
      pos = end + 1;
    }
  }
  for (auto& [name, policy] : policies) {
    int ok = 0;
    double its = 0, splits = 0, energy = 0, time = 0;
    for (size_t k = 0; k < problems.size(); ++k) {
      for (auto& r : rules)
        if (r.get() == policy) r->reset();
      ResplitEnv env(problems[k], k_base[k], st);
      const EpisodeResult r = run_episode(env, *policy);
      ok += r.success;
      its += r.iterations;
      if (std::getenv("ATRS_PER_INSTANCE")) std::fprintf(stderr, "%s\t%zu\t%d\t%d\n", name.c_str(), k, r.iterations, r.success ? 1 : 0);
      splits += r.splits;
      energy += r.energy;
      time += r.solve_time;
    }
    const double n = static_cast<double>(problems.size());
    std::printf("| %s | %d | %d/%zu | %.0f | %.1f | %.3f | %.1f |\n", name.c_str(), st.decision_interval, ok, problems.size(),
                its / n, splits / n, energy / n, 1e3 * time / n);
  }
  return 0;
}
