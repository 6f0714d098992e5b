// The re-splitting MDP: features by hand, action mappings, election, reward terms, index mapping
// across a split, and the none policy reproducing the plain solver run.
#include <catch2/catch.hpp>

#include <cmath>
#include <optional>

#include "atrs/rl/env.hpp"
#include "atrs/rl/policy.hpp"
#include "atrs/solver/json_io.hpp"
#include "support/synthetic.hpp"

using namespace atrs;
using namespace atrs::rl;

TEST_CASE("history slope is the least-squares slope", "[rl]") {
  CHECK(history_slope({2.0, 1.5, 1.0, 0.5}) == Approx(-0.5));
  CHECK(history_slope({1.0, 3.0, 2.0}) == Approx(0.5));  // x = 0,1,2: sxy = 1, sxx = 2
  CHECK(history_slope({4.0}) == 0.0);
}

TEST_CASE("observation features computed by hand", "[rl]") {
  std::vector<SegmentMetrics> m(2);
  m[0].epsilon = 1e-2;
  m[0].dual_norm = 100.0;
  m[0].energy = 20.0;
  m[0].duration = 2.0;
  m[0].left_residual = 1e-2;   // eps_left = 1e-4
  m[0].right_residual = 1e-1;  // eps_right = 1e-2
  m[0].log_epsilon_history = {-1.0, -1.1, -1.2, -1.3};
  m[1].epsilon = 1e-4;
  m[1].dual_norm = 1.0;
  m[1].energy = 0.5;
  m[1].duration = 0.5;
  m[1].left_residual = 1e-3;
  m[1].right_residual = 1e-3;
  m[1].log_epsilon_history = {-4, -4, -4, -4};
  const auto obs = build_observations(m, 4, 10);
  REQUIRE(obs.size() == 2);
  CHECK(obs[0][0] == Approx(-2.0f));
  CHECK(obs[0][1] == Approx(2.0f));
  CHECK(obs[0][2] == Approx(1.0f));                  // log10(20 / 2)
  CHECK(obs[0][3] == Approx(std::tanh(-0.1 * 10)));  // slope -0.1 per iteration, 10 per decision
  CHECK(obs[0][4] == Approx(2.0f));
  CHECK(obs[0][5] == Approx(std::tanh(2.0)));        // log10 1e-2 - log10 1e-4
  CHECK(obs[1][2] == Approx(0.0f));                  // log10(0.5 / 0.5)
  CHECK(obs[1][3] == Approx(0.0f));
  CHECK(obs[1][5] == Approx(0.0f));
  for (const auto& o : obs) {
    CHECK(o[6] == Approx(-2.0f));                    // log10 max eps
    CHECK(o[7] == Approx(2.0f));                     // log10 max ||y||
    CHECK(o[8] == Approx(1.0f));                     // max Jbar
    CHECK(o[9] == Approx(std::log10(0.5 * (1e-2 + 1e-4))));
    CHECK(o[10] == Approx(0.5f));                    // N / N_max
  }
  // The extended entries: peak ratios clipped to [0, 4] (a NaN reads as 4), and their chain maxima.
  m[0].mean_speed_ratio = 0.93;  // durations 2 and 0.5 s: tightness (0.93 * 2 + 0.3 * 0.5 + 0.6) / 2.5
  m[0].speed_up_time = m[1].speed_up_time = 0.6;
  m[0].peak_speed_ratio = 1.02;
  m[1].mean_speed_ratio = 0.3;
  m[1].peak_speed_ratio = std::nan("");
  const auto ext = build_observations(m, 4, 10, ObservationSet::extended);
  CHECK(ext[0][kObsMeanSpeedRatio] == Approx(0.93f));
  CHECK(ext[0][kObsPeakSpeedRatio] == Approx(1.02f));
  CHECK(ext[1][kObsMeanSpeedRatio] == Approx(0.3f));
  CHECK(ext[1][kObsPeakSpeedRatio] == 4.0f);
  for (const auto& o : ext) {
    CHECK(o[kObsMaxMeanSpeedRatio] == Approx(0.93f));
    CHECK(o[kObsMaxPeakSpeedRatio] == 4.0f);
    CHECK(o[kObsTimeTightness] == Approx((0.93 * 2.0 + 0.3 * 0.5 + 0.6) / 2.5));
  }
  // The paper's observation: the same first 11 entries, the extended ones 0.
  const auto paper = build_observations(m, 4, 10, ObservationSet::paper);
  for (std::size_t i = 0; i < 2; ++i)
    for (int d = 0; d < kObsDim; ++d) CHECK(paper[i][d] == (d < kPaperObsDim ? ext[i][d] : 0.0f));
}

TEST_CASE("action mappings and clipping", "[rl]") {
  SplitParams p = decode_action({0.9f, 1.0f, 1.0f, 1.0f});
  CHECK(p.spatial_ratio == Approx(0.9));
  CHECK(p.time_ratio == Approx(0.9));  // 0.9 + 0.2 clipped
  CHECK(p.inflation == Approx(0.3));
  p = decode_action({0.0f, -1.0f, -1.0f, -1.0f});
  CHECK(p.spatial_ratio == Approx(0.1));
  CHECK(p.time_ratio == Approx(0.1));
  CHECK(p.inflation == 0.0);
  p = decode_action({0.0f, 0.25f, -0.5f, 0.5f});
  CHECK(p.spatial_ratio == Approx(0.6));
  CHECK(p.time_ratio == Approx(0.5));
  CHECK(p.inflation == Approx(0.15));
  p = decode_action({0.0f, 7.0f, 0.0f, -3.0f});  // outside [-1, 1]: clipped first
  CHECK(p.spatial_ratio == Approx(0.9));
  CHECK(p.inflation == 0.0);
}

TEST_CASE("election: highest gate above the threshold, lowest index on ties", "[rl]") {
  const Action lo{0.2f, 0, 0, 0}, hi{0.8f, 0, 0, 0}, mid{0.5f, 0, 0, 0};
  CHECK_FALSE(elect({lo, lo, lo}, 0.3).has_value());
  CHECK(elect({lo, mid, hi, mid}, 0.3) == 2);
  CHECK(elect({lo, hi, hi}, 0.3) == 1);
  CHECK_FALSE(elect({}, 0.3).has_value());
  CHECK_FALSE(elect({Action{0.5f, 0, 0, 0}}, 0.5).has_value());  // strictly above
}

namespace {

Problem chain(int n) {
  testing::ChainOptions opt;
  opt.segments = n;
  opt.seed = 4;
  opt.half_width = 0.9;
  return testing::make_chain(opt);
}

EnvSettings env_settings() {
  EnvSettings st;
  st.solver.max_iterations = 4000;
  return st;
}

}  // namespace

TEST_CASE("the none policy reproduces the plain solver run", "[rl]") {
  const Problem pb = chain(6);
  const CadmmResult plain = solve_problem(pb, env_settings().solver);
  ResplitEnv env(pb, plain.info.iterations, env_settings());
  NonePolicy none;
  const EpisodeResult r = run_episode(env, none);
  CHECK(r.iterations == plain.info.iterations);
  CHECK(r.success == plain.success);
  CHECK(r.splits == 0);
  CHECK(r.energy == Approx(plain.trajectory.energy()).epsilon(1e-12));
}

TEST_CASE("rewards: progress, step, split terms and the terminal outcome", "[rl]") {
  EnvSettings st = env_settings();
  st.reward.balance = 0;   // checked separately below through the split agent's difference
  st.reward.guidance = 0;
  const Problem pb = chain(6);
  const int k_base = 3000;
  ResplitEnv env(pb, k_base, st);
  const RewardWeights& w = st.reward;
  // A step without split: every agent gets lambda1 (log max eps before - after) - lambda2.
  const double before = env.observations()[0][6];
  std::vector<Action> none(static_cast<size_t>(env.num_segments()), kNoSplitAction);
  StepResult s = env.step(none);
  REQUIRE_FALSE(s.done);
  const double after = env.observations()[0][6];
  for (float r : s.rewards) CHECK(r == Approx(w.progress * (before - after) - w.step).margin(1e-5));
  // A split of agent 2 with inflation 0.15: it alone pays lambda4 + lambda6 eta.
  std::vector<Action> act(static_cast<size_t>(env.num_segments()), kNoSplitAction);
  act[2] = Action{0.9f, 0.0f, 0.0f, 0.5f};
  const int n_before = env.num_segments();
  s = env.step(act);
  REQUIRE(s.split == 2);
  CHECK(env.num_segments() == n_before + 1);
  CHECK(s.rewards[2] - s.rewards[0] == Approx(-w.split - w.inflation * 0.15).margin(1e-5));
  CHECK(s.rewards[1] == Approx(s.rewards[0]));
  CHECK(s.next_index[1] == 1);
  CHECK((s.next_index[2] == 2 || s.next_index[2] == 3));
  CHECK(s.next_index[3] == 4);
  // Run to the end: the terminal step carries R_conv + lambda3 (K_base - K) on success.
  StepResult last;
  while (!env.done()) {
    const double b = env.observations()[0][6];
    last = env.step(std::vector<Action>(static_cast<size_t>(env.num_segments()), kNoSplitAction));
    if (last.done) {
      REQUIRE(last.success);
      REQUIRE(env.num_segments() < env.n_max());
      const double expect = w.progress * (b - env.observations()[0][6]) - w.step + w.success +
                            w.iteration_bonus * (k_base - env.iterations());
      CHECK(last.rewards[0] == Approx(expect).margin(1e-4));
    }
  }
  CHECK_THROWS_AS(env.step({}), std::logic_error);
}

TEST_CASE("a copied environment continues exactly as the original, independently", "[rl]") {
  // Counterfactual credit compares an episode with its own copy continued without splits: the
  // copy must be a deep copy (solver iterates, duals, penalties, refinement cache) that outlives
  // the original and does not disturb it.
  EnvSettings st = env_settings();  // ADMM alone: the certificate's refinement (and its cache) runs
  st.solver.stop.refine_interval = 10;  // ... early, so that the copy is taken with a cache
  const Problem pb = chain(8);
  ResplitEnv env(pb, 2000, st);
  std::vector<Action> act(8, kNoSplitAction);
  act[3] = Action{0.9f, 0.2f, 0.0f, 0.4f};
  REQUIRE(env.step(act).split == 3);
  env.step(std::vector<Action>(9, kNoSplitAction));
  REQUIRE_FALSE(env.done());
  std::optional<ResplitEnv> original(env);
  const Outcome predicted = original->continue_without_splits();
  CHECK(original->iterations() == env.iterations());  // the original is untouched
  ResplitEnv copy(*original);
  original.reset();  // the copy must not refer to the original's problem or caches
  while (!copy.done()) copy.step(std::vector<Action>(static_cast<size_t>(copy.num_segments()), kNoSplitAction));
  while (!env.done()) env.step(std::vector<Action>(static_cast<size_t>(env.num_segments()), kNoSplitAction));
  REQUIRE(env.outcome().success);
  CHECK(copy.outcome().iterations == env.outcome().iterations);
  CHECK(predicted.iterations == env.outcome().iterations);
  CHECK(predicted.success == env.outcome().success);
  const Trajectory a = copy.solver().trajectory(), b = env.solver().trajectory();
  REQUIRE(a.num_segments() == b.num_segments());
  CHECK(a.energy() == b.energy());  // bit-identical continuation
  // An independent oracle: the plain solver on the unsplit problem differs from the split run,
  // so the equality above is not vacuous.
  const CadmmResult plain = solve_problem(pb, st.solver);
  CHECK(plain.trajectory.num_segments() != a.num_segments());
}

TEST_CASE("energy balance term and the hard cap on splits", "[rl]") {
  EnvSettings st = env_settings();
  st.reward.guidance = 0;
  st.n_max_factor = 1.0;
  st.hard_cap_factor = 1.2;  // N_0 = 5 -> N_max = 5 -> at most ceil(6) = 6 segments
  ResplitEnv env(chain(5), 2000, st);
  std::vector<Action> act(5, kNoSplitAction);
  act[0] = Action{1.0f, 0.0f, 0.0f, -1.0f};
  StepResult s = env.step(act);
  REQUIRE(s.split == 0);
  const double penalty = s.rewards[1] - s.rewards[0];  // = lambda4 + lambda5 |Jbar_l - Jbar_r|
  CHECK(penalty >= st.reward.split - 1e-5);
  HeuristicPolicy heuristic;
  s = env.step(heuristic.act(env.observations()));
  CHECK_FALSE(s.split.has_value());  // 6 segments: the cap is reached
  CHECK(env.num_segments() == 6);
  CHECK_THROWS_WITH(env.step(std::vector<Action>(2)), Catch::Contains("2 actions for 6 segments"));
}

namespace {
/// Counts its calls; splits the largest residual as HeuristicPolicy does.
struct CountingPolicy final : Policy {
  int calls = 0;
  HeuristicPolicy inner;
  std::vector<Action> act(const std::vector<Observation>& obs) override {
    ++calls;
    return inner.act(obs);
  }
};
}  // namespace

TEST_CASE("the time-tightness gate: no split and no policy call below it, unchanged at or above", "[rl]") {
  const Problem pb = chain(6);
  ResplitEnv probe(pb, 0, env_settings());
  const double tau = time_tightness(probe.solver().segment_metrics());
  REQUIRE(tau > 0.05);
  CHECK(tau == Approx(probe.observations().front()[kObsTimeTightness]).epsilon(1e-6));  // the observed entry

  // tau moves with the iterate's knots: the gates sit well outside its range over the episode,
  // checked below on every step.
  EnvSettings below = env_settings(), above = env_settings(), off = env_settings();
  below.min_time_tightness = std::min(4.0, 1.5 * tau);  // the chain is looser than the gate: no split
  above.min_time_tightness = 0.5 * tau;
  CountingPolicy p_below, p_above, p_off;
  ResplitEnv e_below(pb, 0, below), e_above(pb, 0, above), e_off(pb, 0, off);
  CHECK_FALSE(e_below.splits_allowed());
  CHECK(e_above.splits_allowed());
  double tau_min = tau, tau_max = tau;
  auto track = [&](const ResplitEnv& e) {
    const double t = time_tightness(e.solver().segment_metrics());
    tau_min = std::min(tau_min, t);
    tau_max = std::max(tau_max, t);
  };
  const EpisodeResult r_below = run_episode(e_below, p_below, track);
  const EpisodeResult r_above = run_episode(e_above, p_above, track);
  REQUIRE(tau_max < below.min_time_tightness);
  REQUIRE(tau_min >= above.min_time_tightness);
  const EpisodeResult r_off = run_episode(e_off, p_off);
  NonePolicy none;
  ResplitEnv e_none(pb, 0, env_settings());
  const EpisodeResult r_none = run_episode(e_none, none);
  CHECK(p_below.calls == 0);
  CHECK(r_below.splits == 0);
  CHECK(r_below.iterations == r_none.iterations);  // below the gate: the fixed structure exactly
  CHECK(r_below.energy == r_none.energy);
  REQUIRE(r_off.splits > 0);  // the heuristic splits on this chain
  CHECK(r_above.splits == r_off.splits);  // at or above the gate: as without it
  CHECK(r_above.iterations == r_off.iterations);
  CHECK(p_above.calls == p_off.calls);

  EnvSettings bad = env_settings();
  bad.min_time_tightness = 4.5;
  CHECK_THROWS_WITH(bad.validate(), Catch::Contains("env.min_time_tightness"));
}

TEST_CASE("polished splits wait for each structure's first refinement and the ADMM alone splits at once", "[rl]") {
  // Iterations at which an always-bidding policy's splits happen, every decision step asking.
  auto split_iterations = [](EnvSettings st) {
    st.solver.max_iterations = 200;
    st.solver.stop.gap_rel = 1e-15;  // never certified: the episode runs to the cap
    st.solver.stop.gap_abs = 1e-15;
    st.hard_cap_factor = 10;
    ResplitEnv env(chain(6), 0, st);
    HeuristicPolicy bid;  // gate 1 on the segment with the largest residual
    std::vector<int> at;
    while (!env.done()) {
      const int k = env.iterations();
      const bool allowed = env.splits_allowed();
      const StepResult s = env.step(bid.act(env.observations()));
      if (s.split) CHECK(allowed);  // (allowed, the bid may still be ineligible: a child too short)
      if (s.split) at.push_back(k);
    }
    return at;
  };
  EnvSettings polished = env_settings();
  polished.solver.stop.polish = true;
  REQUIRE(polished.split_after_refinement);  // the default
  const int wait = polished.solver.stop.refine_interval;
  REQUIRE(wait == 25);
  REQUIRE(polished.decision_interval == 20);
  const std::vector<int> deferred = split_iterations(polished);
  REQUIRE(deferred.size() >= 2);
  CHECK(deferred.front() == 40);  // 20 < 25: the first decision may not split
  for (size_t k = 1; k < deferred.size(); ++k) CHECK(deferred[k] - deferred[k - 1] >= wait);

  EnvSettings eager = polished;
  eager.split_after_refinement = false;
  const std::vector<int> at_once = split_iterations(eager);
  REQUIRE_FALSE(at_once.empty());
  CHECK(at_once.front() == 20);
  EnvSettings admm = env_settings();  // ADMM alone: the setting changes nothing
  REQUIRE_FALSE(admm.solver.stop.polish);
  const std::vector<int> admm_on = split_iterations(admm);
  admm.split_after_refinement = false;
  CHECK(split_iterations(admm) == admm_on);
  REQUIRE_FALSE(admm_on.empty());
  CHECK(admm_on.front() == 20);
}

TEST_CASE("a structure certified infeasible is split as the blind rule would when the policy bids nothing", "[rl]") {
  // The bundled at-limit chains with the tight preset, polished: find one the certificate proves
  // infeasible as posed (the fixed structure then cannot succeed) and one it solves.
  const std::vector<Problem> set = load_problem_set(ATRS_SOURCE_DIR "/data/problems/perlin_0.2_short_limit.json");
  EnvSettings st;
  st.solver = CadmmSettings::tight_durations();
  std::optional<std::size_t> infeasible, solved;
  for (std::size_t k = 0; k < set.size() && !(infeasible && solved); ++k) {
    const CadmmResult r = solve_problem(set[k], st.solver);
    if (r.info.infeasible) {
      CHECK_FALSE(r.success);  // proved: no trajectory within the tolerances exists
      if (!infeasible) infeasible = k;
    } else if (r.success && !solved) {
      solved = k;
    }
  }
  REQUIRE(infeasible);
  REQUIRE(solved);
  NonePolicy none;
  EnvSettings fallback = st;
  fallback.split_if_infeasible = true;
  ResplitEnv off(set[*infeasible], 0, st), on(set[*infeasible], 0, fallback);
  const EpisodeResult r_off = run_episode(off, none), r_on = run_episode(on, none);
  CHECK(r_off.splits == 0);
  CHECK_FALSE(r_off.success);
  CHECK(r_on.splits >= 1);
  CHECK(r_on.success);
  CHECK(r_on.iterations < r_off.iterations);
  // A structure the certificate does not prove infeasible: the setting changes nothing.
  ResplitEnv s_off(set[*solved], 0, st), s_on(set[*solved], 0, fallback);
  const EpisodeResult a = run_episode(s_off, none), b = run_episode(s_on, none);
  CHECK(b.splits == 0);
  CHECK(b.iterations == a.iterations);
  CHECK(b.energy == a.energy);
}

#include "atrs/rl/replay_buffer.hpp"

TEST_CASE("replay buffer wraps around, keeps the newest and samples reproducibly", "[rl]") {
  ReplayBuffer buf(5);
  for (int k = 0; k < 12; ++k) {
    Transition t;
    t.reward = static_cast<float>(k);
    t.done = k % 3 == 0;
    buf.push(t);
  }
  CHECK(buf.size() == 5);
  CHECK(buf.pushed() == 12);
  for (std::size_t i = 0; i < 5; ++i) CHECK(buf.at(i).reward == static_cast<float>(7 + i));  // oldest kept: 7
  CHECK_THROWS_AS(buf.at(5), std::out_of_range);
  SplitMix64 a(9), b(9);
  const auto ia = buf.sample_indices(64, a), ib = buf.sample_indices(64, b);
  CHECK(ia == ib);
  for (std::size_t i : ia) CHECK(i < 5);
  CHECK_THROWS_AS(ReplayBuffer(0), std::invalid_argument);
  CHECK_THROWS_AS(ReplayBuffer(3).sample_indices(1, a), std::logic_error);
}

#include "atrs/rl/train_settings.hpp"
#include "atrs/solver/json_io.hpp"

TEST_CASE("the rule policy elects the largest key entry, inflates fully, and stops at N_max", "[rl]") {
  std::vector<Observation> obs(3);
  for (auto& o : obs) o.fill(0.0f);
  obs[0][2] = 1.0f;
  obs[1][2] = 3.0f;  // highest energy density
  obs[2][0] = 5.0f;  // highest residual
  for (auto& o : obs) o[10] = 0.5f;
  RulePolicy rule;
  auto a = rule.act(obs);
  REQUIRE(a.size() == 3);
  CHECK(elect(a, 0.3) == std::optional<int>(1));
  CHECK(a[1][0] == 1.0f);
  CHECK(a[0][0] == Approx(-1.0f));  // two decades below: clipped
  obs[0][2] = 2.75f;
  CHECK(rule.act(obs)[0][0] == Approx(0.5f));  // a quarter decade below: 1 - 2 * 0.25
  CHECK(elect(rule.act(obs), 0.3) == std::optional<int>(1));
  obs[0][2] = 1.0f;
  const SplitParams p = decode_action(a[1]);
  CHECK(p.spatial_ratio == Approx(0.5));
  CHECK(p.time_offset == Approx(0.0));
  CHECK(p.inflation == Approx(0.3));
  RuleSettings by_residual;
  by_residual.key = 0;
  by_residual.eta = 0.15;
  a = RulePolicy(by_residual).act(obs);
  CHECK(elect(a, 0.3) == std::optional<int>(2));
  CHECK(decode_action(a[2]).inflation == Approx(0.15));
  RuleSettings partial;
  partial.max_fill = 0.4;  // N / N_max = 0.5: already past this fill
  CHECK_FALSE(elect(RulePolicy(partial).act(obs), 0.3).has_value());
  for (auto& o : obs) o[10] = 1.0f;  // N = N_max
  CHECK_FALSE(elect(rule.act(obs), 0.3).has_value());
  RuleSettings longest;  // key 4: the longest segment
  longest.key = 4;
  for (auto& o : obs) o[10] = 0.5f;
  obs[0][4] = 1.2f;
  obs[1][4] = 0.4f;
  obs[2][4] = 0.9f;
  a = RulePolicy(longest).act(obs);
  CHECK(elect(a, 0.3) == std::optional<int>(0));
  CHECK(a[2][0] == Approx(0.4f));  // 0.3 s shorter: 1 - 2 * 0.3
  // Gated by the chain's mean speed: no split below min_time_tightness, the same split at or above it.
  longest.min_time_tightness = 0.8;
  for (auto& o : obs) o[kObsTimeTightness] = 0.79f;
  CHECK_FALSE(elect(RulePolicy(longest).act(obs), 0.3).has_value());
  for (auto& o : obs) o[kObsTimeTightness] = 0.8f;
  CHECK(elect(RulePolicy(longest).act(obs), 0.3) == std::optional<int>(0));
  RuleSettings bad;
  for (int key : {-1, 3, 5, 13, 16}) {  // 3 is the residual history's slope, 13 a chain maximum
    bad.key = key;
    CHECK_THROWS_WITH(RulePolicy(bad), Catch::Contains("rule.key"));
  }
  bad = RuleSettings{};
  bad.eta = 0.5;
  CHECK_THROWS_WITH(RulePolicy(bad), Catch::Contains("rule.eta"));
}

TEST_CASE("training configuration: defaults file, round trip, bad fields named", "[rl][io]") {
  const TrainSettings file = load_train_settings(ATRS_SOURCE_DIR "/configs/train.json");
  CHECK(train_settings_to_json(file) == train_settings_to_json(TrainSettings{}));
  // Paper Table I.
  CHECK(file.td3.actor_lr == 4e-4);
  CHECK(file.td3.critic_lr == 4e-3);
  CHECK(file.td3.policy_delay == 4);
  CHECK(file.td3.batch_size == 512);
  CHECK(file.td3.buffer_size == 40000);
  TrainSettings s;
  s.td3.tau = 0.01;
  s.env.reward.split = 0.7;
  s.env.solver.max_iterations = 1234;
  const TrainSettings back = train_settings_from_json(train_settings_to_json(s));
  CHECK(back.td3.tau == 0.01);
  CHECK(back.env.reward.split == 0.7);
  CHECK(back.env.solver.max_iterations == 1234);
  CHECK_THROWS_WITH(train_settings_from_json(R"({"td3": {"gama": 0.9}})"), Catch::Contains("train.td3.gama"));
  CHECK_THROWS_WITH(train_settings_from_json(R"({"td3": {"gamma": 1.5}})"), Catch::Contains("train.td3.gamma"));
  CHECK_THROWS_WITH(train_settings_from_json(R"({"td3": {"batch_size": 2.5}})"), Catch::Contains("train.td3.batch_size"));
  CHECK_THROWS_WITH(train_settings_from_json(R"({"env": {"solver": {"eps_abs": -1}}})"), Catch::Contains("settings.eps_abs"));
  CHECK_THROWS_WITH(train_settings_from_json(R"({"env": {"decision_interval": 0}})"), Catch::Contains("env.decision_interval"));
  CHECK_THROWS_WITH(train_settings_from_json(R"({"demo": {"rule": {"key": 7}}})"), Catch::Contains("train.demo.rule.key"));
  CHECK_THROWS_WITH(train_settings_from_json(R"({"td3": {"bc_alpha": -1}})"), Catch::Contains("train.td3.bc_alpha"));
  // The at-limit policy's config (REGIME=limit scripts/train_policy.sh): the defaults with rule
  // demonstrations as a warm start, then TD3 with counterfactual credit (actor steps from the
  // start), on the paper's observation and the tight solver preset without polishing, the fixed
  // structure's best settings at those durations.
  const TrainSettings limit = load_train_settings(ATRS_SOURCE_DIR "/configs/train_policy_limit.json");
  CHECK(limit.demo.enabled);
  CHECK(limit.demo.rule.key == 2);
  CHECK(limit.demo.bc_steps > 0);
  CHECK(limit.credit.counterfactual);
  CHECK(limit.td3.warmup_transitions <= limit.td3.buffer_size);
  CHECK(limit.td3.actor_start_updates == 0);
  CHECK(limit.episodes == 10000);
  TrainSettings expect;
  expect.demo.enabled = true;
  expect.td3.warmup_transitions = limit.td3.warmup_transitions;
  expect.env.solver = CadmmSettings::tight_durations();
  expect.env.solver.stop.polish = false;
  expect.env.observation = ObservationSet::paper;
  CHECK(train_settings_to_json(limit) == train_settings_to_json(expect));  // nothing else differs
  CHECK(limit.td3.actor_lr == file.td3.actor_lr);
  CHECK(limit.env.solver.adaptive_rho_mu != file.env.solver.adaptive_rho_mu);
  // The mixed recipe's config (scripts/train_policy.sh): the same on the extended observation,
  // with the teacher inflating the longest segment once where the chain's time tightness is >= 0.93,
  // and seed 3 (data/models/README.md).
  const TrainSettings mixed = load_train_settings(ATRS_SOURCE_DIR "/configs/train_policy.json");
  expect.env.observation = ObservationSet::extended;
  expect.demo.rule.key = kObsDuration;
  expect.demo.rule.max_fill = 0.672;
  expect.demo.rule.min_time_tightness = 0.93;
  expect.seed = 3;
  CHECK(train_settings_to_json(mixed) == train_settings_to_json(expect));
  CHECK_THROWS_WITH(train_settings_from_json(R"({"env": {"observation": "full"}})"), Catch::Contains("train.env.observation"));
  CHECK_THROWS_WITH(train_settings_from_json(R"({"env": {"observation": 3}})"), Catch::Contains("train.env.observation"));
  CHECK_THROWS_WITH(train_settings_from_json(R"({"demo": {"rule": {"min_time_tightness": -1}}})"),
                    Catch::Contains("train.demo.rule.min_time_tightness"));
}
