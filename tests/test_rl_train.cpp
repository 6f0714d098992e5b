// TD3 updates, TorchScript export and the training loop (smoke run, resume, bad checkpoints).
#include <algorithm>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>

#include <torch/script.h>

#include "atrs/rl/policy.hpp"
#include "atrs/rl/td3.hpp"
#include "atrs/rl/torchscript_policy.hpp"
#include "atrs/rl/trainer.hpp"
#include "atrs/solver/json_io.hpp"

#define CATCH_CONFIG_PREFIX_ALL
#include <catch2/catch.hpp>

using namespace atrs;
using namespace atrs::rl;
namespace fs = std::filesystem;

namespace {

ReplayBuffer toy_buffer(int n, std::uint64_t seed) {
  ReplayBuffer buf(static_cast<std::size_t>(n));
  SplitMix64 rng(seed);
  for (int k = 0; k < n; ++k) {
    Transition t;
    for (auto& v : t.obs) v = static_cast<float>(rng.uniform(-2, 2));
    for (auto& v : t.action) v = static_cast<float>(rng.uniform(-1, 1));
    for (auto& v : t.next_obs) v = static_cast<float>(rng.uniform(-2, 2));
    t.reward = t.obs[0] - 0.5f * t.action[0];  // a learnable function of (s, a)
    t.done = k % 7 == 0;
    buf.push(t);
  }
  return buf;
}

std::vector<std::size_t> all_indices(const ReplayBuffer& b) {
  std::vector<std::size_t> idx(b.size());
  for (std::size_t i = 0; i < idx.size(); ++i) idx[i] = i;
  return idx;
}

double critic_loss(Td3Agent& ag, const Batch& b, double gamma) {
  torch::NoGradGuard ng;
  const torch::Tensor a2 = ag.actor_target()->forward(b.next_obs);
  const torch::Tensor qt = torch::min(ag.critic1_target()->forward(b.next_obs, a2), ag.critic2_target()->forward(b.next_obs, a2));
  const torch::Tensor y = b.reward + gamma * (1.0 - b.done) * qt;
  return (torch::mse_loss(ag.critic1()->forward(b.obs, b.act), y) + torch::mse_loss(ag.critic2()->forward(b.obs, b.act), y))
      .item<double>();
}

fs::path temp_dir(const std::string& name) {
  const fs::path d = fs::temp_directory_path() / ("atrs_test_" + name + "_" + std::to_string(::getpid()));
  fs::remove_all(d);
  fs::create_directories(d);
  return d;
}

std::vector<Problem> small_problems(int count) {
  auto set = load_problem_set(std::string(ATRS_SOURCE_DIR) + "/data/problems/perlin_0.2_short.json");
  set.resize(static_cast<std::size_t>(count));
  return set;
}

TrainSettings smoke_settings() {
  TrainSettings st;
  st.episodes = 16;
  st.parallel_envs = 4;
  st.round_episodes = 4;  // interrupts take effect every 4 episodes
  st.td3.batch_size = 32;  // counterfactual credit stores few transitions per episode
  st.td3.warmup_transitions = 32;
  st.td3.buffer_size = 4000;
  st.td3.hidden = 64;
  st.log_every = 4;
  st.checkpoint_every = 8;
  st.seed = 7;
  return st;
}

std::vector<torch::Tensor> actor_params(const std::string& checkpoint) {
  torch::serialize::InputArchive ar, agent, actor;
  ar.load_from(checkpoint);
  ar.read("agent", agent);
  agent.read("actor", actor);
  Actor a(64);
  a->load(actor);
  std::vector<torch::Tensor> out;
  for (const auto& p : a->parameters()) out.push_back(p.detach().clone());
  return out;
}

}  // namespace

CATCH_TEST_CASE("one TD3 update lowers the critic loss on a fixed batch", "[rl][torch][td3]") {
  Td3Settings st;
  st.target_noise = 0.0;  // deterministic targets: the loss before and after is the same function
  const ReplayBuffer buf = toy_buffer(512, 5);
  const Batch b = make_batch(buf, all_indices(buf));
  {
    // Adam's first step moves every weight by about lr along -sign(gradient): a descent step for a
    // small lr (with the paper's 4e-3 one step can overshoot, so the paper's rate is checked below
    // over many updates).
    Td3Settings small = st;
    small.critic_lr = 1e-4;
    Td3Agent ag(small, 3);
    const double before = critic_loss(ag, b, st.gamma);
    const UpdateInfo ui = ag.update(b);
    CATCH_CHECK(ui.critic_loss == Approx(before).epsilon(1e-5));
    CATCH_CHECK_FALSE(ui.actor_updated);  // policy delay 4: the first update moves only the critics
    CATCH_CHECK(critic_loss(ag, b, st.gamma) < before);
  }
  Td3Agent ag(st, 3);
  const double before = critic_loss(ag, b, st.gamma);
  for (int k = 0; k < 60; ++k) ag.update(b);
  CATCH_CHECK(critic_loss(ag, b, st.gamma) < 0.5 * before);
}

CATCH_TEST_CASE("targets move by tau after an actor update, and the policy delay is respected", "[rl][torch][td3]") {
  Td3Settings st;
  st.policy_delay = 2;
  st.tau = 0.25;
  const ReplayBuffer buf = toy_buffer(128, 9);
  const Batch b = make_batch(buf, all_indices(buf));
  Td3Agent ag(st, 4);
  auto snapshot = [](torch::nn::Module& m) {
    std::vector<torch::Tensor> v;
    for (const auto& p : m.parameters()) v.push_back(p.detach().clone());
    return v;
  };
  const auto t0 = snapshot(*ag.actor_target());
  CATCH_CHECK_FALSE(ag.update(b).actor_updated);
  const auto t1 = snapshot(*ag.actor_target());
  for (std::size_t k = 0; k < t0.size(); ++k) CATCH_CHECK(torch::equal(t0[k], t1[k]));
  CATCH_CHECK(ag.update(b).actor_updated);
  const auto src = snapshot(*ag.actor());
  const auto t2 = snapshot(*ag.actor_target());
  double worst = 0;
  for (std::size_t k = 0; k < t0.size(); ++k)
    worst = std::max(worst, (t2[k] - (0.75 * t1[k] + 0.25 * src[k])).abs().max().item<double>());
  CATCH_CHECK(worst < 1e-6);
  CATCH_CHECK(ag.updates() == 2);
}

CATCH_TEST_CASE("no actor step before actor_start_updates, and TD3+BC pulls the actor to the buffer actions",
                "[rl][torch][td3]") {
  const ReplayBuffer buf = toy_buffer(256, 11);
  const Batch b = make_batch(buf, all_indices(buf));
  Td3Settings st;
  st.policy_delay = 2;
  st.actor_start_updates = 4;
  Td3Agent ag(st, 5);
  for (int k = 1; k <= 4; ++k) CATCH_CHECK_FALSE(ag.update(b).actor_updated);  // 2 and 4 are delayed
  CATCH_CHECK_FALSE(ag.update(b).actor_updated);                             // 5: odd
  CATCH_CHECK(ag.update(b).actor_updated);                                   // 6
  // With a large bc_alpha the Q term dominates; with a tiny one the loss is the imitation MSE,
  // so many actor steps bring the actor close to the buffer actions' mean behaviour.
  auto mse = [&](Td3Agent& a) {
    torch::NoGradGuard ng;
    return torch::mse_loss(a.actor()->forward(b.obs), b.act).item<double>();
  };
  Td3Settings bc = st;
  bc.actor_start_updates = 0;
  bc.policy_delay = 1;
  bc.bc_alpha = 1e-6;
  bc.actor_lr = 1e-3;
  Td3Agent imitator(bc, 5);
  const double before = mse(imitator);
  for (int k = 0; k < 150; ++k) imitator.update(b);
  CATCH_CHECK(mse(imitator) < 0.8 * before);
}

CATCH_TEST_CASE("behaviour cloning of the rule teacher reproduces its elections", "[rl][torch][td3]") {
  // Teacher transitions from real episodes, as in the trainer's warm-up (the certified stopping
  // test ends short episodes in ~100 iterations, so it takes twenty of them).
  const auto problems = small_problems(20);
  EnvSettings env;
  env.solver.num_threads = 1;
  RulePolicy teacher;
  ReplayBuffer buf(20000);
  std::vector<std::vector<Observation>> steps;
  for (const Problem& pb : problems) {
    ResplitEnv e(pb, 0, env);
    while (!e.done()) {
      const auto obs = e.observations();
      const auto act = teacher.act(obs);
      steps.push_back(obs);
      e.step(act);
      for (std::size_t j = 0; j < obs.size(); ++j) {
        Transition t;
        t.obs = obs[j];
        t.action = act[j];
        buf.push(t);
      }
    }
  }
  CATCH_REQUIRE(buf.size() > 500);
  Td3Settings st;
  st.batch_size = 256;
  Td3Agent ag(st, 2);
  SplitMix64 rng(3);
  const double loss = ag.behaviour_clone(buf, 1000, 1e-3, rng);
  CATCH_CHECK(loss < 0.05);
  // The cloned actor elects the teacher's segment (or, like it, none) at almost every step.
  int agree = 0;
  for (const auto& obs : steps) {
    const auto want = elect(teacher.act(obs), env.gate_threshold);
    torch::Tensor x = torch::empty({static_cast<std::int64_t>(obs.size()), kObsDim});
    for (std::size_t j = 0; j < obs.size(); ++j)
      for (int d = 0; d < kObsDim; ++d) x[static_cast<std::int64_t>(j)][d] = obs[j][static_cast<std::size_t>(d)];
    const torch::Tensor y = ag.act(x);
    std::vector<Action> got(obs.size());
    for (std::size_t j = 0; j < obs.size(); ++j)
      for (int d = 0; d < kActDim; ++d) got[j][static_cast<std::size_t>(d)] = y[static_cast<std::int64_t>(j)][d].item<float>();
    agree += elect(got, env.gate_threshold) == want;
  }
  CATCH_CHECK(agree >= static_cast<int>(0.9 * static_cast<double>(steps.size())));
  // The target actor equals the cloned actor.
  const auto a = ag.actor()->parameters(), t = ag.actor_target()->parameters();
  for (std::size_t k = 0; k < a.size(); ++k) CATCH_CHECK(torch::equal(a[k], t[k]));
}

CATCH_TEST_CASE("TorchScript export round trip in C++ and Python", "[rl][torch][export]") {
  torch::manual_seed(11);
  Actor actor(256);
  const fs::path dir = temp_dir("export");
  const std::string path = (dir / "policy.pt").string();
  save_actor_torchscript(actor, path, "test");
  TorchScriptPolicy policy(path);
  CATCH_CHECK(policy.metadata().find("\"format\": \"atrs-policy/1\"") != std::string::npos);

  std::vector<Observation> obs(37);
  SplitMix64 rng(2);
  for (auto& o : obs)
    for (auto& v : o) v = static_cast<float>(rng.uniform(-6, 2));
  const auto a = policy.act(obs);
  torch::Tensor x = torch::empty({37, kObsDim});
  for (int i = 0; i < 37; ++i)
    for (int d = 0; d < kObsDim; ++d) x[i][d] = obs[i][d];
  torch::NoGradGuard ng;
  const torch::Tensor ref = actor->forward(x);
  // Both evaluations of the file, the direct one (BLAS, no dispatcher) and forward(), against
  // the actor module itself.
  CATCH_CHECK(policy.direct());
  TorchScriptPolicy scripted(path, PolicyEvaluation::torchscript);
  CATCH_CHECK_FALSE(scripted.direct());
  const auto as = scripted.act(obs);
  double worst = 0, worst_s = 0;
  for (int i = 0; i < 37; ++i)
    for (int d = 0; d < kActDim; ++d) {
      worst = std::max(worst, std::abs(a[i][d] - ref[i][d].item<double>()));
      worst_s = std::max(worst_s, std::abs(as[i][d] - ref[i][d].item<double>()));
    }
  CATCH_CHECK(worst <= 1e-6);
  CATCH_CHECK(worst_s <= 1e-6);

  // Another hidden width takes the direct path too, with the same outputs.
  {
    Actor narrow(32);
    const std::string narrow_path = (dir / "narrow.pt").string();
    save_actor_torchscript(narrow, narrow_path, "test");
    TorchScriptPolicy pn(narrow_path);
    CATCH_CHECK(pn.direct());
    const auto an = pn.act(obs);
    const torch::Tensor rn = narrow->forward(x);
    double worst_n = 0;
    for (int i = 0; i < 37; ++i)
      for (int d = 0; d < kActDim; ++d) worst_n = std::max(worst_n, std::abs(an[i][d] - rn[i][d].item<double>()));
    CATCH_CHECK(worst_n <= 1e-6);
  }

  // An actor over the paper's observation: its file reads the first 11 entries (obs_dim 11), both
  // evaluations agree with the actor on those columns, and the extended entries change nothing.
  {
    Actor paper(64, kPaperObsDim);
    const std::string paper_path = (dir / "paper.pt").string();
    save_actor_torchscript(paper, paper_path, "test");
    TorchScriptPolicy pp(paper_path), ps(paper_path, PolicyEvaluation::torchscript);
    CATCH_CHECK(pp.metadata().find("\"obs_dim\": 11") != std::string::npos);
    CATCH_CHECK(pp.direct());
    std::vector<Observation> changed = obs;
    for (auto& o : changed)
      for (int d = kPaperObsDim; d < kObsDim; ++d) o[static_cast<std::size_t>(d)] = 3.5f;
    const auto ap = pp.act(obs), apc = pp.act(changed), aps = ps.act(changed);
    const torch::Tensor rp = paper->forward(x.narrow(1, 0, kPaperObsDim));
    double worst_p = 0;
    for (int i = 0; i < 37; ++i)
      for (int d = 0; d < kActDim; ++d) {
        worst_p = std::max(worst_p, std::abs(ap[i][d] - rp[i][d].item<double>()));
        worst_p = std::max(worst_p, std::abs(aps[i][d] - rp[i][d].item<double>()));
        CATCH_CHECK(apc[i][d] == ap[i][d]);
      }
    CATCH_CHECK(worst_p <= 1e-6);
  }
  // The previous shipped at-limit policy, exported over the paper's 11 features, still loads.
  {
    TorchScriptPolicy old(ATRS_SOURCE_DIR "/data/models/atrs_policy_limit.pt");
    CATCH_CHECK(old.metadata().find("\"obs_dim\": 11") != std::string::npos);
    CATCH_CHECK(old.act(obs).size() == obs.size());
  }

  // A file with the actor's parameters but another forward() is evaluated by its forward().
  {
    torch::jit::Module m("Negated");
    for (const auto& p : actor->named_parameters()) {
      std::string n = p.key();
      std::replace(n.begin(), n.end(), '.', '_');
      m.register_parameter(n, p.value().detach().clone(), false);
    }
    m.define(R"(
def forward(self, obs: Tensor) -> Tensor:
    x = torch.linear(obs, self.encoder_0_weight, self.encoder_0_bias)
    x = torch.relu(torch.layer_norm(x, [256], self.encoder_1_weight, self.encoder_1_bias, 1e-05, False))
    x = torch.linear(x, self.encoder_3_weight, self.encoder_3_bias)
    x = torch.relu(torch.layer_norm(x, [256], self.encoder_4_weight, self.encoder_4_bias, 1e-05, False))
    g = torch.linear(x, self.gate_weight, self.gate_bias)
    r = torch.linear(x, self.ratio_weight, self.ratio_bias)
    b = torch.linear(x, self.bias_weight, self.bias_bias)
    i = torch.linear(x, self.inflation_weight, self.inflation_bias)
    return -torch.tanh(torch.cat([g, r, b, i], 1))
)");
    torch::jit::ExtraFilesMap extra{{"atrs_policy.json", policy.metadata()}};
    const std::string other = (dir / "negated.pt").string();
    m.save(other, extra);
    TorchScriptPolicy negated(other);
    CATCH_CHECK_FALSE(negated.direct());
    const auto an = negated.act(obs);
    double worst_n = 0;
    for (int i = 0; i < 37; ++i)
      for (int d = 0; d < kActDim; ++d) worst_n = std::max(worst_n, std::abs(an[i][d] + ref[i][d].item<double>()));
    CATCH_CHECK(worst_n <= 1e-6);
  }

  // Python (python3-torch from Debian): same file, same outputs.
  if (std::system("/usr/bin/python3 -c 'import torch' >/dev/null 2>&1") == 0) {
    const fs::path in = dir / "obs.txt", out = dir / "act.txt";
    {
      std::ofstream f(in);
      f.precision(9);
      for (const auto& o : obs) {
        for (float v : o) f << v << ' ';
        f << '\n';
      }
    }
    const std::string cmd = "/usr/bin/python3 " + std::string(ATRS_SOURCE_DIR) + "/scripts/check_policy.py " + path +
                            " --obs " + in.string() + " --out " + out.string() + " >/dev/null";
    CATCH_REQUIRE(std::system(cmd.c_str()) == 0);
    std::ifstream f(out);
    double worst_py = 0;
    for (int i = 0; i < 37; ++i)
      for (int d = 0; d < kActDim; ++d) {
        double v = 0;
        f >> v;
        worst_py = std::max(worst_py, std::abs(v - ref[i][d].item<double>()));
      }
    CATCH_REQUIRE(f.good());
    CATCH_CHECK(worst_py <= 1e-6);
  } else {
    CATCH_WARN("python3-torch not installed: Python half of the round trip skipped");
  }
  fs::remove_all(dir);
}

CATCH_TEST_CASE("policies with a wrong layout or no layout record are refused", "[rl][torch][export]") {
  const fs::path dir = temp_dir("badpolicy");
  auto write_module = [&](const std::string& name, const std::string& meta) {
    torch::jit::Module m("Other");
    m.register_parameter("w", torch::zeros({4, 11}), false);
    m.define("def forward(self, x: Tensor) -> Tensor:\n    return torch.tanh(torch.linear(x, self.w))\n");
    torch::jit::ExtraFilesMap extra;
    if (!meta.empty()) extra["atrs_policy.json"] = meta;
    const std::string p = (dir / name).string();
    m.save(p, extra);
    return p;
  };
  auto message = [](const std::string& path) {
    try {
      TorchScriptPolicy p(path);
    } catch (const std::invalid_argument& e) {
      return std::string(e.what());
    }
    return std::string("accepted");
  };
  CATCH_CHECK_THAT(message(write_module("plain.pt", "")), Catch::Contains("layout record"));
  CATCH_CHECK_THAT(message(write_module("dim.pt", R"({"format":"atrs-policy/1","obs_dim":12,"act_dim":4})")),
                   Catch::Contains("obs_dim"));
  CATCH_CHECK_THAT(message(write_module("fmt.pt", R"({"format":"other/1"})")), Catch::Contains("format"));
  {
    std::ofstream f(dir / "junk.pt");
    f << "not a zip";
  }
  CATCH_CHECK_THAT(message((dir / "junk.pt").string()), Catch::Contains("not a readable TorchScript"));
  CATCH_CHECK_THAT(message((dir / "missing.pt").string()), Catch::Contains("no such file"));
  fs::remove_all(dir);
}

CATCH_TEST_CASE("smoke training run: log, checkpoint, export, and the exported policy drives the solver",
                "[rl][torch][train]") {
  const fs::path dir = temp_dir("smoke");
  const auto problems = small_problems(4);
  TrainOptions opt;
  opt.out_dir = dir.string();
  opt.threads = 2;
  const TrainSummary s = train(smoke_settings(), problems, opt);
  CATCH_CHECK(s.episodes == 16);
  CATCH_CHECK_FALSE(s.interrupted);
  CATCH_CHECK(s.updates > 0);
  std::ifstream log(dir / "log.csv");
  std::string line;
  int rows = 0;
  std::getline(log, line);
  CATCH_CHECK(line.rfind("episodes,wall_s,", 0) == 0);
  while (std::getline(log, line)) ++rows;
  CATCH_CHECK(rows == 4);  // every 4 episodes
  CATCH_REQUIRE(fs::exists(dir / "checkpoint.pt"));
  CATCH_CHECK_FALSE(fs::exists(dir / "checkpoint.pt.tmp"));

  const std::string policy_path = (dir / "policy.pt").string();
  export_checkpoint((dir / "checkpoint.pt").string(), policy_path);
  TorchScriptPolicy policy(policy_path);
  ResplitEnv env(problems[0], 2000);
  const EpisodeResult r = run_episode(env, policy);
  CATCH_CHECK(r.iterations > 0);
  CATCH_CHECK(policy.calls() > 0);
  CATCH_CHECK(r.segments >= problems[0].num_segments());
  fs::remove_all(dir);
}

namespace {

std::vector<std::vector<std::string>> read_csv(const fs::path& path) {
  std::ifstream f(path);
  std::vector<std::vector<std::string>> rows;
  std::string line;
  while (std::getline(f, line)) {
    std::vector<std::string> cells;
    std::stringstream ss(line);
    for (std::string c; std::getline(ss, c, ',');) cells.push_back(c);
    rows.push_back(cells);
  }
  return rows;
}

}  // namespace

CATCH_TEST_CASE("counterfactual credit: each credited split is re-simulated independently", "[rl][torch][train]") {
  // The credit of a split is the iterations of the episode without it minus with it (both
  // continued without further splits). Re-simulate every split of splits.csv that was made
  // before any other split of its episode (exploration forks and first in-episode splits) on a
  // fresh environment: the fixed structure's run (C_0 = K_base) and the run with exactly that
  // split at that iteration must give the cost and the saving the trainer logged.
  const fs::path dir = temp_dir("credit");
  const auto problems = small_problems(4);
  TrainSettings st = smoke_settings();
  st.credit.explore_forks = 2;
  st.credit.explore_warmup = st.credit.explore_start = st.credit.explore_end = 0.6;
  st.credit.explore_neutral = 0.5;
  TrainOptions opt;
  opt.out_dir = dir.string();
  opt.threads = 2;
  train(st, problems, opt);
  const auto rows = read_csv(dir / "splits.csv");
  CATCH_REQUIRE(rows.size() > 3);
  CATCH_CHECK(rows[0][0] == "episode");
  int checked = 0;
  for (std::size_t k = 1; k < rows.size(); ++k) {
    const auto& r = rows[k];
    CATCH_REQUIRE(r.size() == 13);
    if (r[8] != "2") continue;  // forks: always made before the episode's first split
    const int instance = std::stoi(r[1]), segment = std::stoi(r[2]), at = std::stoi(r[4]);
    const double rs = std::stod(r[5]), offset = std::stod(r[6]), eta = std::stod(r[7]);
    const double saving = std::stod(r[9]), logged_cost = std::stod(r[11]);
    ResplitEnv base(problems[static_cast<std::size_t>(instance)], 0, st.env);
    const Outcome top = base.continue_without_splits();
    CATCH_REQUIRE(top.success);
    ResplitEnv env(problems[static_cast<std::size_t>(instance)], 0, st.env);
    std::vector<Action> none(static_cast<std::size_t>(env.num_segments()), kNoSplitAction);
    while (env.iterations() < at) env.step(none);
    CATCH_REQUIRE(env.iterations() == at);
    std::vector<Action> act = none;
    // The logged parameters are rounded to 1e-3: rebuild the action from them.
    act[static_cast<std::size_t>(segment)] =
        Action{1.0f, static_cast<float>((rs - 0.5) / 0.4), static_cast<float>(offset / 0.2),
               eta > 0 ? static_cast<float>(eta / 0.3) : -1.0f};
    CATCH_REQUIRE(env.step(act).split == segment);
    const Outcome with = env.continue_without_splits();
    const double cost = with.success ? with.iterations : st.credit.failure_factor * st.env.solver.max_iterations;
    // Rounding of the parameters may move the stop by a check interval or two.
    CATCH_CHECK(std::abs(cost - logged_cost) <= 2 * st.env.solver.check_interval + 1e-9);
    CATCH_CHECK(saving == Approx((top.iterations - logged_cost) / top.iterations).margin(2e-4));
    ++checked;
  }
  CATCH_CHECK(checked >= 2);
  fs::remove_all(dir);
}

CATCH_TEST_CASE("resuming from a checkpoint gives the weights of an uninterrupted run", "[rl][torch][train]") {
  const auto problems = small_problems(4);
  const fs::path a = temp_dir("straight"), b = temp_dir("resumed");
  TrainOptions opt;
  opt.threads = 2;
  opt.out_dir = a.string();
  train(smoke_settings(), problems, opt);
  // Interrupted after 8 episodes (as Ctrl-C does: checkpoint at the end of the round), then resumed.
  std::atomic<bool> stop{false};
  opt.out_dir = b.string();
  opt.interrupt = &stop;
  opt.progress = [&](const TrainProgress& p) {
    if (p.episodes >= 8) stop = true;
  };
  const TrainSummary first = train(smoke_settings(), problems, opt);
  CATCH_CHECK(first.interrupted);
  CATCH_CHECK(first.episodes == 8);
  stop = false;
  opt.progress = nullptr;
  opt.resume = true;
  const TrainSummary s = train(smoke_settings(), problems, opt);
  CATCH_CHECK(s.episodes == 16);
  const auto pa = actor_params((a / "checkpoint.pt").string());
  const auto pb = actor_params((b / "checkpoint.pt").string());
  CATCH_REQUIRE(pa.size() == pb.size());
  for (std::size_t k = 0; k < pa.size(); ++k) CATCH_CHECK(torch::equal(pa[k], pb[k]));
  // The log is continued, not restarted: rows for 4, 8, 12, 16 episodes.
  std::ifstream log(b / "log.csv");
  std::string line, first_col;
  std::vector<std::string> eps;
  std::getline(log, line);
  while (std::getline(log, line)) eps.push_back(line.substr(0, line.find(',')));
  CATCH_CHECK(eps == std::vector<std::string>{"4", "8", "12", "16"});
  // wall_s keeps counting across the resume (a plausible number of seconds, not garbage).
  {
    std::ifstream again(b / "log.csv");
    std::getline(again, line);
    double last_wall = 0;
    while (std::getline(again, line)) {
      const auto c1 = line.find(',');
      last_wall = std::stod(line.substr(c1 + 1, line.find(',', c1 + 1) - c1 - 1));
    }
    CATCH_CHECK(last_wall > 0.0);
    CATCH_CHECK(last_wall < 600.0);
  }

  // A changed setting (other than episodes) is refused on resume, naming the reason.
  TrainSettings other = smoke_settings();
  other.td3.gamma = 0.9;
  CATCH_CHECK_THROWS_WITH(train(other, problems, opt), Catch::Contains("settings differ"));
  fs::remove_all(a);
  fs::remove_all(b);
}

CATCH_TEST_CASE("the thread count does not change the weights", "[rl][torch][train]") {
  // Environments are stepped by every thread while the learner thread updates beside them; the
  // buffer is appended to only after both finish, so timing cannot reach the weights.
  const auto problems = small_problems(4);
  std::vector<std::vector<torch::Tensor>> params;
  for (int threads : {1, 3}) {
    const fs::path dir = temp_dir("threads" + std::to_string(threads));
    TrainOptions opt;
    opt.threads = threads;
    opt.out_dir = dir.string();
    const TrainSummary s = train(smoke_settings(), problems, opt);
    CATCH_REQUIRE(s.updates > 0);
    params.push_back(actor_params((dir / "checkpoint.pt").string()));
    fs::remove_all(dir);
  }
  CATCH_REQUIRE(params[0].size() == params[1].size());
  for (std::size_t k = 0; k < params[0].size(); ++k) CATCH_CHECK(torch::equal(params[0][k], params[1][k]));
}

CATCH_TEST_CASE("truncated or foreign checkpoints give a clear error", "[rl][torch][train]") {
  const fs::path dir = temp_dir("badckpt");
  const auto problems = small_problems(2);
  TrainSettings st = smoke_settings();
  st.episodes = 4;
  TrainOptions opt;
  opt.out_dir = dir.string();
  opt.threads = 2;
  train(st, problems, opt);
  const fs::path ck = dir / "checkpoint.pt";
  const auto size = fs::file_size(ck);
  fs::resize_file(ck, size / 2);
  opt.resume = true;
  CATCH_CHECK_THROWS_WITH(train(st, problems, opt), Catch::Contains("checkpoint") && Catch::Contains("checkpoint.pt"));
  CATCH_CHECK_THROWS_WITH(export_checkpoint(ck.string(), (dir / "p.pt").string()), Catch::Contains("checkpoint.pt"));
  {
    std::ofstream f(ck, std::ios::trunc);
    f << "{}";
  }
  CATCH_CHECK_THROWS_AS(train(st, problems, opt), std::invalid_argument);
  CATCH_CHECK_THROWS_WITH(export_checkpoint((dir / "none.pt").string(), (dir / "p.pt").string()),
                          Catch::Contains("no such file"));
  fs::remove_all(dir);
}
