#include "atrs/rl/train_settings.hpp"

#include <cmath>
#include <functional>
#include <map>
#include <stdexcept>
#include <type_traits>
#include <utility>

#include <nlohmann/json.hpp>

#include "atrs/solver/json_io.hpp"

namespace atrs::rl {

using nlohmann::json;

namespace {

[[noreturn]] void fail(const std::string& path, const std::string& why) { throw JsonError(path + ": " + why); }

struct Field {
  std::function<json(const TrainSettings&)> get;
  std::function<void(TrainSettings&, const json&, const std::string&)> set;
};

template <typename T, typename Getter>
Field field(Getter ref) {
  return {[ref](const TrainSettings& s) { return json(ref(const_cast<TrainSettings&>(s))); },
          [ref](TrainSettings& s, const json& j, const std::string& path) {
            if constexpr (std::is_same_v<T, bool>) {
              if (!j.is_boolean()) fail(path, "expected true or false");
              ref(s) = j.get<bool>();
            } else if constexpr (std::is_integral_v<T>) {
              ref(s) = integer<T>(j, path);
            } else {
              if (!j.is_number() || !std::isfinite(j.get<double>())) fail(path, "expected a finite number");
              ref(s) = j.get<double>();
            }
          }};
}

#define ATRS_FIELD(type, name, expr) {name, field<type>([](TrainSettings& s) -> type& { return expr; })}

// env.observation: "paper" or "extended".
Field observation_field() {
  return {[](const TrainSettings& s) { return json(to_string(s.env.observation)); },
          [](TrainSettings& s, const json& j, const std::string& path) {
            if (!j.is_string()) fail(path, "expected \"paper\" or \"extended\"");
            try {
              s.env.observation = observation_set_from_string(j.get<std::string>(), path);
            } catch (const std::invalid_argument& e) {
              throw JsonError(e.what());
            }
          }};
}

const std::map<std::string, Field>& fields() {
  static const std::map<std::string, Field> f = {
      ATRS_FIELD(double, "td3.actor_lr", s.td3.actor_lr),
      ATRS_FIELD(double, "td3.critic_lr", s.td3.critic_lr),
      ATRS_FIELD(double, "td3.gamma", s.td3.gamma),
      ATRS_FIELD(double, "td3.tau", s.td3.tau),
      ATRS_FIELD(double, "td3.exploration_noise_start", s.td3.exploration_noise_start),
      ATRS_FIELD(double, "td3.exploration_noise_end", s.td3.exploration_noise_end),
      ATRS_FIELD(double, "td3.target_noise", s.td3.target_noise),
      ATRS_FIELD(double, "td3.target_noise_clip", s.td3.target_noise_clip),
      ATRS_FIELD(int, "td3.policy_delay", s.td3.policy_delay),
      ATRS_FIELD(int, "td3.batch_size", s.td3.batch_size),
      ATRS_FIELD(int, "td3.buffer_size", s.td3.buffer_size),
      ATRS_FIELD(int, "td3.hidden", s.td3.hidden),
      ATRS_FIELD(int, "td3.warmup_transitions", s.td3.warmup_transitions),
      ATRS_FIELD(int, "td3.updates_per_step", s.td3.updates_per_step),
      ATRS_FIELD(int, "td3.actor_start_updates", s.td3.actor_start_updates),
      ATRS_FIELD(double, "td3.bc_alpha", s.td3.bc_alpha),
      ATRS_FIELD(bool, "demo.enabled", s.demo.enabled),
      ATRS_FIELD(bool, "credit.counterfactual", s.credit.counterfactual),
      ATRS_FIELD(double, "credit.saving", s.credit.saving),
      ATRS_FIELD(double, "credit.failure_factor", s.credit.failure_factor),
      ATRS_FIELD(double, "credit.keep_no_split", s.credit.keep_no_split),
      ATRS_FIELD(double, "credit.explore_start", s.credit.explore_start),
      ATRS_FIELD(double, "credit.explore_end", s.credit.explore_end),
      ATRS_FIELD(double, "credit.explore_warmup", s.credit.explore_warmup),
      ATRS_FIELD(double, "credit.explore_neutral", s.credit.explore_neutral),
      ATRS_FIELD(int, "credit.explore_forks", s.credit.explore_forks),
      ATRS_FIELD(int, "demo.rule.key", s.demo.rule.key),
      ATRS_FIELD(double, "demo.rule.slope", s.demo.rule.slope),
      ATRS_FIELD(double, "demo.rule.eta", s.demo.rule.eta),
      ATRS_FIELD(double, "demo.rule.max_fill", s.demo.rule.max_fill),
      ATRS_FIELD(double, "demo.rule.min_time_tightness", s.demo.rule.min_time_tightness),
      ATRS_FIELD(int, "demo.bc_steps", s.demo.bc_steps),
      ATRS_FIELD(double, "demo.bc_lr", s.demo.bc_lr),
      ATRS_FIELD(int, "env.decision_interval", s.env.decision_interval),
      ATRS_FIELD(double, "env.gate_threshold", s.env.gate_threshold),
      ATRS_FIELD(double, "env.n_max_factor", s.env.n_max_factor),
      ATRS_FIELD(double, "env.hard_cap_factor", s.env.hard_cap_factor),
      ATRS_FIELD(double, "env.min_split_duration", s.env.min_split_duration),
      ATRS_FIELD(double, "env.min_time_tightness", s.env.min_time_tightness),
      ATRS_FIELD(bool, "env.split_after_refinement", s.env.split_after_refinement),
      ATRS_FIELD(bool, "env.split_if_infeasible", s.env.split_if_infeasible),
      ATRS_FIELD(bool, "env.time_ratio_from_arc", s.env.time_ratio_from_arc),
      {"env.observation", observation_field()},
      ATRS_FIELD(double, "env.reward.progress", s.env.reward.progress),
      ATRS_FIELD(double, "env.reward.step", s.env.reward.step),
      ATRS_FIELD(double, "env.reward.iteration_bonus", s.env.reward.iteration_bonus),
      ATRS_FIELD(double, "env.reward.split", s.env.reward.split),
      ATRS_FIELD(double, "env.reward.balance", s.env.reward.balance),
      ATRS_FIELD(double, "env.reward.inflation", s.env.reward.inflation),
      ATRS_FIELD(double, "env.reward.guidance", s.env.reward.guidance),
      ATRS_FIELD(double, "env.reward.success", s.env.reward.success),
      ATRS_FIELD(double, "env.reward.failure", s.env.reward.failure),
      ATRS_FIELD(int, "episodes", s.episodes),
      ATRS_FIELD(int, "schedule_episodes", s.schedule_episodes),
      ATRS_FIELD(int, "parallel_envs", s.parallel_envs),
      ATRS_FIELD(int, "round_episodes", s.round_episodes),
      ATRS_FIELD(double, "guidance_decay_episodes", s.guidance_decay_episodes),
      ATRS_FIELD(std::uint64_t, "seed", s.seed),
      ATRS_FIELD(int, "log_every", s.log_every),
      ATRS_FIELD(int, "checkpoint_every", s.checkpoint_every),
  };
  return f;
}
#undef ATRS_FIELD

void read(TrainSettings& s, const json& j, const std::string& prefix) {
  if (!j.is_object()) fail(prefix.empty() ? "train" : "train." + prefix, "expected an object");
  for (auto it = j.begin(); it != j.end(); ++it) {
    const std::string name = prefix.empty() ? it.key() : prefix + "." + it.key();
    if (name == "env.solver") {  // the solver's own schema and checks
      s.env.solver = settings_from_json(it.value().dump());
      continue;
    }
    // Recurse only into objects that can hold a known field: bounds the recursion depth.
    const auto below = fields().lower_bound(name + ".");
    if (it.value().is_object() && below != fields().end() && below->first.rfind(name + ".", 0) == 0) {
      read(s, it.value(), name);
      continue;
    }
    auto f = fields().find(name);
    if (f == fields().end()) fail("train." + name, "unknown field");
    f->second.set(s, it.value(), "train." + name);
  }
}

}  // namespace

void TrainSettings::validate() const {
  auto bad = [](const std::string& f, const char* why) { throw std::invalid_argument("train." + f + ": " + why); };
  if (!(td3.actor_lr > 0)) bad("td3.actor_lr", "must be positive");
  if (!(td3.critic_lr > 0)) bad("td3.critic_lr", "must be positive");
  if (!(td3.gamma >= 0 && td3.gamma < 1)) bad("td3.gamma", "must be in [0, 1)");
  if (!(td3.tau > 0 && td3.tau <= 1)) bad("td3.tau", "must be in (0, 1]");
  if (!(td3.exploration_noise_start >= 0 && td3.exploration_noise_end >= 0)) bad("td3.exploration_noise_start", "noise must be >= 0");
  if (!(td3.target_noise >= 0 && td3.target_noise_clip >= 0)) bad("td3.target_noise", "must be >= 0");
  if (td3.policy_delay < 1) bad("td3.policy_delay", "must be >= 1");
  // Upper caps refuse absurd sizes before anything is allocated (docs/ROBUSTNESS.md).
  if (td3.batch_size < 1 || td3.batch_size > 65536) bad("td3.batch_size", "must be in [1, 65536]");
  if (td3.buffer_size < td3.batch_size || td3.buffer_size > 10000000)
    bad("td3.buffer_size", "must be in [td3.batch_size, 10000000]");
  if (td3.hidden < 1 || td3.hidden > 4096) bad("td3.hidden", "must be in [1, 4096]");
  if (td3.warmup_transitions < 0) bad("td3.warmup_transitions", "must be >= 0");
  if (td3.updates_per_step < 1 || td3.updates_per_step > 1000) bad("td3.updates_per_step", "must be in [1, 1000]");
  if (td3.actor_start_updates < 0) bad("td3.actor_start_updates", "must be >= 0");
  if (!(td3.bc_alpha >= 0)) bad("td3.bc_alpha", "must be >= 0");
  try {
    demo.rule.validate();
  } catch (const std::invalid_argument& e) {
    throw std::invalid_argument("train.demo." + std::string(e.what()));  // "rule.<field>: why"
  }
  if (demo.bc_steps < 0) bad("demo.bc_steps", "must be >= 0");
  if (!(demo.bc_lr > 0)) bad("demo.bc_lr", "must be positive");
  if (!(credit.saving > 0)) bad("credit.saving", "must be positive");
  if (!(credit.failure_factor >= 1)) bad("credit.failure_factor", "must be >= 1");
  if (!(credit.keep_no_split > 0 && credit.keep_no_split <= 1000)) bad("credit.keep_no_split", "must be in (0, 1000]");
  for (auto [name, v] : {std::pair<const char*, double>{"credit.explore_start", credit.explore_start},
                         {"credit.explore_end", credit.explore_end}, {"credit.explore_warmup", credit.explore_warmup},
                         {"credit.explore_neutral", credit.explore_neutral}})
    if (!(v >= 0 && v <= 1)) bad(name, "must be in [0, 1]");
  if (credit.explore_forks < 0 || credit.explore_forks > 1000) bad("credit.explore_forks", "must be in [0, 1000]");
  env.validate();
  if (episodes < 1) bad("episodes", "must be >= 1");
  if (schedule_episodes < 0) bad("schedule_episodes", "must be >= 0 (0: episodes)");
  if (parallel_envs < 1 || parallel_envs > 4096) bad("parallel_envs", "must be in [1, 4096]");
  if (round_episodes < 1 || round_episodes > 1000000) bad("round_episodes", "must be in [1, 1000000]");
  if (!(guidance_decay_episodes > 0)) bad("guidance_decay_episodes", "must be positive");
  if (log_every < 1) bad("log_every", "must be >= 1");
  if (checkpoint_every < 1) bad("checkpoint_every", "must be >= 1");
}

std::string train_settings_to_json(const TrainSettings& s, int indent) {
  json j = json::object();
  for (const auto& [name, f] : fields()) {
    json* node = &j;
    std::string rest = name;
    for (auto dot = rest.find('.'); dot != std::string::npos; dot = rest.find('.')) {
      node = &(*node)[rest.substr(0, dot)];
      rest = rest.substr(dot + 1);
    }
    (*node)[rest] = f.get(s);
  }
  j["env"]["solver"] = json::parse(settings_to_json(s.env.solver));
  return j.dump(indent);
}

TrainSettings train_settings_from_json(const std::string& text) {
  json j;
  try {
    // env.solver is re-serialized (dump() recurses): bound the nesting while parsing.
    j = json::parse(text, [](int depth, json::parse_event_t, json&) {
      if (depth > kMaxJsonDepth)
        throw JsonError("train settings: JSON nested deeper than " + std::to_string(kMaxJsonDepth) + " levels");
      return true;
    });
  } catch (const json::exception& e) {  // parse_error, out_of_range (1e999)
    throw JsonError(std::string("train settings: invalid JSON (") + e.what() + ")");
  }
  TrainSettings s;
  read(s, j, "");
  try {
    s.validate();
  } catch (const JsonError&) {
    throw;
  } catch (const std::invalid_argument& e) {
    throw JsonError(e.what());
  }
  return s;
}

TrainSettings load_train_settings(const std::string& path) {
  return load_json_file(path, [](const std::string& text) { return train_settings_from_json(text); });
}

}  // namespace atrs::rl
