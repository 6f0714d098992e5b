// The atrs tool's learning subcommands end to end: evaluate (results.json shape, CSV rows, table),
// export, the exit status on bad input, kill -9 during training and --resume, determinism.
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <map>
#include <set>
#include <sstream>
#include <string>
#include <thread>
#include <tuple>
#include <vector>

#include <nlohmann/json.hpp>

#include "atrs/rl/networks.hpp"
#include "atrs/rl/torchscript_policy.hpp"
#include "atrs/rl/train_settings.hpp"
#include "atrs/solver/json_io.hpp"

#include "support/files.hpp"

#define CATCH_CONFIG_PREFIX_ALL
#include <catch2/catch.hpp>

namespace fs = std::filesystem;

namespace {

int run(const std::string& args) {
  const std::string cmd = std::string(ATRS_BINARY) + " " + args + " >/dev/null 2>&1";
  const int rc = std::system(cmd.c_str());
  return WIFEXITED(rc) ? WEXITSTATUS(rc) : -1;
}

using atrs::testing::slurp;

}  // namespace

CATCH_TEST_CASE("atrs evaluate writes results.json, instances.csv and table.md", "[cli][evaluate]") {
  const fs::path dir = fs::temp_directory_path() / ("atrs_cli_eval_" + std::to_string(::getpid()));
  fs::remove_all(dir);
  fs::create_directories(dir);
  torch::manual_seed(5);
  atrs::rl::Actor actor(256);
  const std::string policy = (dir / "policy.pt").string();
  atrs::rl::save_actor_torchscript(actor, policy, "test");
  const std::string set = std::string(ATRS_SOURCE_DIR) + "/data/problems/perlin_0.2_short.json";
  CATCH_REQUIRE(run("evaluate --problems " + set + " --limit 3 --methods top,heuristic,atrs,atrs-noinflation --policy " +
                    policy + " --out " + (dir / "ev").string()) == 0);
  const auto res = nlohmann::json::parse(slurp(dir / "ev" / "results.json"));
  for (const char* m : {"top", "heuristic", "atrs", "atrs-noinflation"}) {
    CATCH_CAPTURE(m);
    const auto& o = res.at("methods").at(m).at("overall");
    CATCH_CHECK(o.at("count") == 3);
    CATCH_CHECK(o.at("success_rate").get<double>() >= 0.0);
    CATCH_CHECK(o.at("success_rate").get<double>() <= 1.0);
    CATCH_CHECK(o.at("iterations_median").get<double>() > 0.0);
    CATCH_CHECK(o.at("time_ms_mean").get<double>() > 0.0);
    CATCH_CHECK(res.at("methods").at(m).at("groups").contains("perlin/0.2/short"));
  }
  // The fixed structure never splits; every method solved the same three instances.
  std::ifstream csv(dir / "ev" / "instances.csv");
  std::string line;
  int rows = 0;
  std::getline(csv, line);
  CATCH_CHECK(line.rfind("method,file,index,group,success,iterations", 0) == 0);
  while (std::getline(csv, line)) {
    ++rows;
    if (line.rfind("top,", 0) == 0) CATCH_CHECK(line.substr(line.rfind(',') + 1) == "0");
  }
  CATCH_CHECK(rows == 12);
  CATCH_CHECK(slurp(dir / "ev" / "table.md").find("| perlin/0.2/short |") != std::string::npos);
  CATCH_CHECK(res.at("solver").at("max_iterations") == 2000);  // the settings every method ran with
  CATCH_CHECK(res.at("policy_evaluation") == "direct");        // atrs export's file: the direct path
  CATCH_REQUIRE(run("evaluate --problems " + set + " --limit 1 --methods atrs --policy " + policy +
                    " --policy-evaluation torchscript --out " + (dir / "ev_ts").string()) == 0);
  CATCH_CHECK(nlohmann::json::parse(slurp(dir / "ev_ts" / "results.json")).at("policy_evaluation") == "torchscript");
  CATCH_CHECK(run("evaluate --problems " + set + " --methods atrs --policy " + policy +
                  " --policy-evaluation fast --out " + (dir / "x").string()) != 0);

  // --solver replaces the solver settings of every method (and is recorded in results.json).
  {
    std::ofstream f(dir / "solver.json");
    f << R"({"max_iterations": 7, "adaptive_rho_mu": 2.0})";
  }
  CATCH_REQUIRE(run("evaluate --problems " + set + " --limit 2 --methods top,heuristic --solver " +
                    (dir / "solver.json").string() + " --out " + (dir / "ev_solver").string()) == 0);
  const auto res_s = nlohmann::json::parse(slurp(dir / "ev_solver" / "results.json"));
  CATCH_CHECK(res_s.at("solver").at("max_iterations") == 7);
  CATCH_CHECK(res_s.at("solver").at("adaptive_rho_mu").get<double>() == 2.0);
  for (const char* m : {"top", "heuristic"}) {
    CATCH_CHECK(res_s.at("methods").at(m).at("overall").at("iterations_median").get<double>() == 7.0);
    CATCH_CHECK(res_s.at("methods").at(m).at("overall").at("success_rate").get<double>() == 0.0);
  }
  // --config: its demo.rule is the rule method. The longest segment, once (max_fill 0.672 against
  // N / N_max = 0.667 at the start): at most one split per run, where the default rule makes
  // several.
  {
    std::ofstream f(dir / "rule.json");
    f << R"({"demo": {"rule": {"key": 4, "max_fill": 0.672}}})";
  }
  const auto rule_splits = [&](const std::string& extra, const fs::path& out) {
    CATCH_REQUIRE(run("evaluate --problems " + set + " --limit 3 --methods rule " + extra + " --out " + out.string()) == 0);
    std::ifstream in(out / "instances.csv");
    std::string row;
    std::getline(in, row);
    std::vector<int> splits;
    while (std::getline(in, row)) splits.push_back(std::stoi(row.substr(row.rfind(',') + 1)));
    return splits;
  };
  const std::vector<int> once = rule_splits("--config " + (dir / "rule.json").string(), dir / "ev_rule");
  const std::vector<int> often = rule_splits("", dir / "ev_rule_default");
  CATCH_REQUIRE(once.size() == 3);
  CATCH_REQUIRE(often.size() == 3);
  CATCH_CHECK(*std::max_element(once.begin(), once.end()) == 1);
  CATCH_CHECK(*std::max_element(often.begin(), often.end()) > 1);
  {
    std::ofstream f(dir / "solver_bad.json");
    f << R"({"adaptive_rho_muu": 2.0})";
  }
  CATCH_CHECK(run("evaluate --problems " + set + " --methods top --solver " + (dir / "solver_bad.json").string() +
                  " --out " + (dir / "x").string()) == 2);

  // Bad input: unknown method, missing policy, a broken policy file -> exit status 2.
  CATCH_CHECK(run("evaluate --problems " + set + " --methods top,magic --out " + (dir / "x").string()) == 2);
  CATCH_CHECK(run("evaluate --problems " + set + " --methods atrs --out " + (dir / "x").string()) == 2);
  {
    std::ofstream f(dir / "broken.pt");
    f << "garbage";
  }
  CATCH_CHECK(run("evaluate --problems " + set + " --methods atrs --policy " + (dir / "broken.pt").string() + " --out " +
                  (dir / "x").string()) == 2);
  CATCH_CHECK(run("export --checkpoint " + (dir / "none.pt").string() + " --out " + (dir / "p.pt").string()) == 2);
  CATCH_CHECK(run("train --problems " + set + " --out " + (dir / "t").string() + " --episodes 0") == 2);

  // --policy-solver: every method on the solver settings recorded in the policy file (the shipped
  // policy's: the tight preset without polishing); refused without a record or with --solver.
  const std::string limit = std::string(ATRS_SOURCE_DIR) + "/data/models/atrs_policy.pt";
  CATCH_REQUIRE(run("evaluate --problems " + set + " --limit 1 --methods top,atrs --policy " + limit +
                    " --policy-solver --out " + (dir / "ev_ps").string()) == 0);
  atrs::CadmmSettings tight = atrs::CadmmSettings::tight_durations();
  tight.stop.polish = false;
  tight.stop.refine_near_corridor = 0.05;  // the defaults when it was trained (now 1 m and 0.1)
  tight.stop.refine_near_limit = 0.02;
  tight.num_threads = 1;
  CATCH_CHECK(nlohmann::json::parse(slurp(dir / "ev_ps" / "results.json")).at("solver") ==
              nlohmann::json::parse(atrs::settings_to_json(tight)));
  CATCH_CHECK(run("evaluate --problems " + set + " --limit 1 --methods atrs --policy " + policy +
                  " --policy-solver --out " + (dir / "x").string()) == 2);  // a file without the record
  CATCH_CHECK(run("evaluate --problems " + set + " --limit 1 --methods atrs --policy " + limit + " --policy-solver --solver " +
                  (dir / "solver.json").string() + " --out " + (dir / "x").string()) == 2);
  fs::remove_all(dir);
}

// ---------------------------------------------------------------------------------------------
// Faults and determinism through the real tool.

namespace {

std::vector<torch::Tensor> checkpoint_actor(const fs::path& checkpoint, int hidden) {
  torch::serialize::InputArchive ar, agent, actor;
  ar.load_from(checkpoint.string());
  ar.read("agent", agent);
  agent.read("actor", actor);
  atrs::rl::Actor a(hidden);
  a->load(actor);
  std::vector<torch::Tensor> out;
  for (const auto& p : a->parameters()) out.push_back(p.detach().clone());
  return out;
}

bool same_weights(const std::vector<torch::Tensor>& a, const std::vector<torch::Tensor>& b) {
  if (a.size() != b.size()) return false;
  for (std::size_t k = 0; k < a.size(); ++k)
    if (!torch::equal(a[k], b[k])) return false;
  return true;
}

std::int64_t checkpoint_episodes(const fs::path& checkpoint) {
  torch::serialize::InputArchive ar;
  ar.load_from(checkpoint.string());
  torch::Tensor t;
  ar.read("episodes", t);
  return t.item<std::int64_t>();
}

/// A short training configuration whose exploration noise does not depend on the episode total,
/// so that runs to the same episode count are comparable whatever total they were started with.
std::string write_train_config(const fs::path& dir) {
  atrs::rl::TrainSettings st;
  st.parallel_envs = 2;
  st.td3.batch_size = 32;
  st.td3.warmup_transitions = 64;
  st.td3.buffer_size = 4000;
  st.td3.hidden = 32;
  st.td3.exploration_noise_start = st.td3.exploration_noise_end = 0.2;
  st.log_every = 2;
  st.checkpoint_every = 2;
  st.schedule_episodes = 1000;  // the killed run's target differs from the resumed one's
  st.seed = 11;
  const std::string path = (dir / "train.json").string();
  atrs::write_text_file(path, atrs::rl::train_settings_to_json(st));
  return path;
}

std::string write_train_set(const fs::path& dir) {
  auto set = atrs::load_problem_set(std::string(ATRS_SOURCE_DIR) + "/data/problems/perlin_0.2_short.json");
  set.resize(3);
  const std::string path = (dir / "set.json").string();
  atrs::save_problem_set(path, set);
  return path;
}

/// Drops the named CSV columns (timings) from every row.
std::string drop_columns(const std::string& csv, const std::vector<std::string>& names) {
  std::stringstream in(csv);
  std::string line, out;
  std::vector<bool> keep;
  while (std::getline(in, line)) {
    std::vector<std::string> cells;
    std::stringstream ls(line);
    for (std::string c; std::getline(ls, c, ',');) cells.push_back(c);
    if (keep.empty())
      for (const auto& c : cells) keep.push_back(std::find(names.begin(), names.end(), c) == names.end());
    for (std::size_t k = 0; k < cells.size(); ++k)
      if (k >= keep.size() || keep[k]) out += cells[k] + ",";
    out += "\n";
  }
  return out;
}

/// results.json without its wall-time fields (time_ms_*, inference_ms_mean).
nlohmann::json without_timings(nlohmann::json j) {
  if (j.is_object()) {
    for (const char* k : {"time_ms_mean", "time_ms_median", "time_ms_mean_all_solved", "inference_ms_mean"}) j.erase(k);
    for (auto& [k, v] : j.items()) v = without_timings(v);
  }
  return j;
}

}  // namespace

CATCH_TEST_CASE("kill -9 during atrs train, then --resume: no corrupt file, the weights of an uninterrupted run",
                "[cli][train][faults][determinism]") {
  const fs::path dir = fs::temp_directory_path() / ("atrs_cli_kill_" + std::to_string(::getpid()));
  fs::remove_all(dir);
  fs::create_directories(dir);
  const std::string cfg = write_train_config(dir), set = write_train_set(dir);
  const fs::path killed = dir / "killed";
  const std::string train = "train --config " + cfg + " --problems " + set + " --threads 2";

  // Start a long run and SIGKILL it right after its first checkpoint, while it keeps writing.
  const pid_t pid = ::fork();
  CATCH_REQUIRE(pid >= 0);
  if (pid == 0) {
    std::freopen("/dev/null", "w", stdout);
    std::freopen("/dev/null", "w", stderr);
    ::execl(ATRS_BINARY, "atrs", "train", "--config", cfg.c_str(), "--problems", set.c_str(), "--threads", "2",
            "--episodes", "100000", "--out", killed.string().c_str(), static_cast<char*>(nullptr));
    ::_exit(127);
  }
  const auto t0 = std::chrono::steady_clock::now();
  while (!fs::exists(killed / "checkpoint.pt") && std::chrono::steady_clock::now() - t0 < std::chrono::seconds(600))
    std::this_thread::sleep_for(std::chrono::milliseconds(2));
  std::this_thread::sleep_for(std::chrono::milliseconds(150));
  ::kill(pid, SIGKILL);
  int status = 0;
  ::waitpid(pid, &status, 0);
  CATCH_REQUIRE(WIFSIGNALED(status));
  CATCH_REQUIRE(WTERMSIG(status) == SIGKILL);
  CATCH_REQUIRE(fs::exists(killed / "checkpoint.pt"));

  // The checkpoint left behind is complete, and so is the log (atomic writes).
  const std::int64_t e0 = checkpoint_episodes(killed / "checkpoint.pt");
  CATCH_CAPTURE(e0);
  CATCH_REQUIRE(e0 >= 2);
  CATCH_CHECK(slurp(killed / "log.csv").rfind("episodes,wall_s,", 0) == 0);

  // Resume to e0 + 6 episodes; a straight run to the same count must give the same weights.
  const std::string total = std::to_string(e0 + 6);
  CATCH_REQUIRE(run(train + " --episodes " + total + " --out " + killed.string() + " --resume") == 0);
  CATCH_CHECK(checkpoint_episodes(killed / "checkpoint.pt") == e0 + 6);
  for (const auto& entry : fs::directory_iterator(killed))  // stale temporaries of the killed run are gone
    CATCH_CHECK(entry.path().filename().string().find(".tmp") == std::string::npos);
  const fs::path straight = dir / "straight", again = dir / "again";
  CATCH_REQUIRE(run(train + " --episodes " + total + " --out " + straight.string()) == 0);
  CATCH_REQUIRE(run(train + " --episodes " + total + " --out " + again.string()) == 0);
  const auto w_resumed = checkpoint_actor(killed / "checkpoint.pt", 32);
  const auto w_straight = checkpoint_actor(straight / "checkpoint.pt", 32);
  const auto w_again = checkpoint_actor(again / "checkpoint.pt", 32);
  CATCH_CHECK(same_weights(w_straight, w_again));    // same seed and threads: identical weights
  CATCH_CHECK(same_weights(w_resumed, w_straight));  // killed + resumed = uninterrupted

  // The export records the run's environment settings (the solver above all) with the actor.
  CATCH_REQUIRE(run("export --checkpoint " + (straight / "checkpoint.pt").string() + " --out " +
                    (dir / "rec.pt").string()) == 0);
  auto recorded = nlohmann::json::parse(atrs::rl::TorchScriptPolicy((dir / "rec.pt").string()).metadata()).at("training_env");
  auto expected = nlohmann::json::parse(atrs::rl::train_settings_to_json(atrs::rl::load_train_settings(cfg))).at("env");
  recorded["solver"].erase("num_threads");  // the trainer runs each environment's solver on one thread
  expected["solver"].erase("num_threads");
  CATCH_CHECK(recorded == expected);

  // A checkpoint cut short (what a non-atomic write would leave) is refused with exit 2.
  fs::copy_file(straight / "checkpoint.pt", dir / "cut.pt");
  fs::resize_file(dir / "cut.pt", fs::file_size(dir / "cut.pt") / 2);
  CATCH_CHECK(run("export --checkpoint " + (dir / "cut.pt").string() + " --out " + (dir / "p.pt").string()) == 2);
  fs::copy_file(dir / "cut.pt", straight / "checkpoint.pt", fs::copy_options::overwrite_existing);
  CATCH_CHECK(run(train + " --episodes " + total + " --out " + straight.string() + " --resume") == 2);
  fs::remove_all(dir);
}

CATCH_TEST_CASE("atrs train --validation: the same training, best.pt the checkpoint of the lowest ratio, which "
                "atrs evaluate reproduces", "[cli][train][determinism]") {
  const fs::path dir = fs::temp_directory_path() / ("atrs_cli_val_" + std::to_string(::getpid()));
  fs::remove_all(dir);
  fs::create_directories(dir);
  const std::string cfg = write_train_config(dir), set = write_train_set(dir);
  auto val = atrs::load_problem_set(std::string(ATRS_SOURCE_DIR) + "/data/problems/perlin_0.2_short_limit.json");
  val.resize(4);  // at the speed limit: the untrained actor's splits change the iterations
  const std::string val_path = (dir / "val.json").string();
  atrs::save_problem_set(val_path, val);
  const std::string train = "train --config " + cfg + " --problems " + set + " --threads 2 --episodes 10 --out ";
  CATCH_REQUIRE(run(train + (dir / "plain").string()) == 0);
  CATCH_REQUIRE(run(train + (dir / "val").string() + " --validation " + val_path) == 0);
  // Validation changes nothing of the training.
  const std::vector<std::string> timings = {"wall_s", "rollout_s", "network_s"};
  CATCH_CHECK(drop_columns(slurp(dir / "val" / "log.csv"), timings) == drop_columns(slurp(dir / "plain" / "log.csv"), timings));
  CATCH_CHECK(same_weights(checkpoint_actor(dir / "val" / "checkpoint.pt", 32), checkpoint_actor(dir / "plain" / "checkpoint.pt", 32)));
  CATCH_CHECK(!fs::exists(dir / "plain" / "best.pt"));
  // One row per checkpoint (every 2 episodes); best marks a new minimum; best.pt is the first minimum.
  std::stringstream rows(slurp(dir / "val" / "validation.csv"));
  std::string line;
  std::getline(rows, line);
  CATCH_CHECK(line == "episodes,ratio,success_rate,splits_mean,best");
  std::vector<int> episodes;
  std::vector<double> ratios;
  double lowest = 1e300;
  int best_episodes = -1;
  while (std::getline(rows, line)) {
    std::vector<std::string> c;
    std::stringstream ls(line);
    for (std::string cell; std::getline(ls, cell, ',');) c.push_back(cell);
    CATCH_REQUIRE(c.size() == 5);
    episodes.push_back(std::stoi(c[0]));
    ratios.push_back(std::stod(c[1]));
    CATCH_CHECK((c[4] == "1") == (ratios.back() < lowest));
    if (ratios.back() < lowest) lowest = ratios.back(), best_episodes = episodes.back();
  }
  CATCH_CHECK(episodes == std::vector<int>{2, 4, 6, 8, 10});
  CATCH_CHECK(std::set<double>(ratios.begin(), ratios.end()).size() > 1);  // a selection that can be wrong
  CATCH_CHECK(checkpoint_episodes(dir / "val" / "best.pt") == best_episodes);
  // The best checkpoint's actor, exported and evaluated on the same chains with the training's env:
  // the same ratio (failures at 1.5 x the cap, the credit's failure factor).
  const std::string policy = (dir / "best_policy.pt").string();
  CATCH_REQUIRE(run("export --checkpoint " + (dir / "val" / "best.pt").string() + " --out " + policy) == 0);
  CATCH_REQUIRE(run("evaluate --problems " + val_path + " --methods top,atrs --policy " + policy + " --config " + cfg +
                    " --policy-evaluation torchscript --infeasible-split off --out " + (dir / "ev").string()) == 0);
  std::stringstream csv(slurp(dir / "ev" / "instances.csv"));
  std::getline(csv, line);
  double cost[2] = {0, 0};
  while (std::getline(csv, line)) {
    std::vector<std::string> c;
    std::stringstream ls(line);
    for (std::string cell; std::getline(ls, cell, ',');) c.push_back(cell);
    cost[c[0] == "atrs" ? 1 : 0] += c[4] == "1" ? std::stod(c[5]) : 1.5 * 2000;
  }
  CATCH_CHECK(cost[1] / cost[0] == Approx(lowest).epsilon(1e-5));
  fs::remove_all(dir);
}

CATCH_TEST_CASE("atrs evaluate is deterministic: identical results files apart from wall-time fields",
                "[cli][evaluate][determinism]") {
  // Twice one run at a time, and once three at a time (--jobs 3, each with its own policy copy).
  // --min-time-tightness 0: the policy is asked at these default durations (its file's gate, 0.85,
  // would skip it).
  const fs::path dir = fs::temp_directory_path() / ("atrs_cli_det_" + std::to_string(::getpid()));
  fs::remove_all(dir);
  const std::string set = std::string(ATRS_SOURCE_DIR) + "/data/problems/forest_short.json";
  const std::string policy = std::string(ATRS_SOURCE_DIR) + "/data/models/atrs_policy.pt";
  for (const char* name : {"a", "b", "c"})
    CATCH_REQUIRE(run("evaluate --problems " + set + " --limit 3 --threads 1 --methods top,heuristic,atrs --policy " +
                      policy + " --min-time-tightness 0 --out " + (dir / name).string() +
                      (std::string(name) == "c" ? " --jobs 3" : "")) == 0);
  const auto ra = nlohmann::json::parse(slurp(dir / "a" / "results.json"));
  const auto rb = nlohmann::json::parse(slurp(dir / "b" / "results.json"));
  auto rc = nlohmann::json::parse(slurp(dir / "c" / "results.json"));
  CATCH_CHECK(without_timings(ra) == without_timings(rb));
  CATCH_CHECK(ra.at("jobs") == 1);
  CATCH_CHECK(rc.at("jobs") == 3);
  rc["jobs"] = 1;
  CATCH_CHECK(without_timings(ra) == without_timings(rc));
  CATCH_CHECK(rc.at("methods").at("atrs").at("overall").at("inference_ms_mean").get<double>() > 0);
  CATCH_CHECK(ra.at("methods").at("atrs").at("overall").at("count") == 3);
  const std::vector<std::string> timings = {"time_ms", "inference_ms", "refine_ms"};
  CATCH_CHECK(drop_columns(slurp(dir / "a" / "instances.csv"), timings) ==
              drop_columns(slurp(dir / "b" / "instances.csv"), timings));
  CATCH_CHECK(slurp(dir / "a" / "convergence.csv") == slurp(dir / "b" / "convergence.csv"));
  CATCH_CHECK(drop_columns(slurp(dir / "a" / "instances.csv"), timings) ==
              drop_columns(slurp(dir / "c" / "instances.csv"), timings));
  CATCH_CHECK(slurp(dir / "a" / "convergence.csv") == slurp(dir / "c" / "convergence.csv"));
  fs::remove_all(dir);
}

CATCH_TEST_CASE("atrs evaluate --modes: the ADMM alone and polished, each summary recomputed from its instances",
                "[cli][evaluate]") {
  // The bundled at-limit chains on the tight preset: the ADMM alone, TOP fails one of the eight
  // that the policy solves, so the mean over the instances both solve differs from the plain mean.
  const fs::path dir = fs::temp_directory_path() / ("atrs_cli_modes_" + std::to_string(::getpid()));
  fs::remove_all(dir);
  const std::string src = ATRS_SOURCE_DIR;
  const std::string args = "evaluate --problems " + src + "/data/problems/perlin_0.2_short_limit.json --methods top,atrs "
                           "--policy " + src + "/data/models/atrs_policy.pt --solver " + src +
                           "/configs/solver_tight.json --jobs 2 --out " + dir.string();
  CATCH_REQUIRE(run(args + " --modes admm,polished") == 0);
  CATCH_CHECK(run(args + " --modes admm,fast") == 2);
  CATCH_CHECK(run(args + " --modes admm,admm") == 2);
  bool some_unsolved = false;
  for (const char* mode : {"admm", "polished"}) {
    CATCH_CAPTURE(mode);
    const auto res = nlohmann::json::parse(slurp(dir / mode / "results.json"));
    CATCH_CHECK(res.at("solver").at("stop").at("polish") == (std::string(mode) == "polished"));
    // instances.csv, independently: per method the runs in order, and the instances both solve.
    std::map<std::string, std::vector<std::vector<std::string>>> rows;
    std::map<std::string, int> solved_by;  // file:index -> methods that solved it
    std::ifstream csv(dir / mode / "instances.csv");
    std::string line;
    std::getline(csv, line);
    CATCH_REQUIRE(line.rfind("method,file,index,group,success,iterations,time_ms", 0) == 0);
    while (std::getline(csv, line)) {
      std::vector<std::string> c;
      std::stringstream ls(line);
      for (std::string cell; std::getline(ls, cell, ',');) c.push_back(cell);
      rows[c[0]].push_back(c);
      solved_by[c[1] + ":" + c[2]] += c[4] == "1";
    }
    for (const char* m : {"top", "atrs"}) {
      CATCH_CAPTURE(m);
      const auto& o = res.at("methods").at(m).at("overall");
      const auto& runs = rows[m];
      CATCH_REQUIRE(runs.size() == 8);
      for (const auto& [col, mean_key, all_key, median_key] :
           {std::tuple{5, "iterations_mean", "iterations_mean_all_solved", "iterations_median"},
            std::tuple{6, "time_ms_mean", "time_ms_mean_all_solved", "time_ms_median"}}) {
        std::vector<double> v;
        double sum = 0, sum_all = 0;
        int n_all = 0;
        for (const auto& r : runs) {
          v.push_back(std::stod(r[static_cast<std::size_t>(col)]));
          sum += v.back();
          if (solved_by[r[1] + ":" + r[2]] == 2) sum_all += v.back(), ++n_all;
        }
        std::sort(v.begin(), v.end());
        // (the CSV's times have 4 decimals)
        CATCH_CHECK(o.at(mean_key).get<double>() == Approx(sum / 8).margin(6e-5));
        CATCH_CHECK(o.at(median_key).get<double>() == Approx(0.5 * (v[3] + v[4])).margin(6e-5));
        CATCH_REQUIRE(n_all > 0);
        CATCH_CHECK(o.at("all_solved_count") == n_all);
        CATCH_CHECK(o.at(all_key).get<double>() == Approx(sum_all / n_all).margin(6e-5));
        some_unsolved |= n_all < 8;
      }
    }
    // table.md's overall row: the iteration cells as results.json gives them, for both methods.
    const std::string table = slurp(dir / mode / "table.md");
    const std::size_t at = table.find("| overall |");
    CATCH_REQUIRE(at != std::string::npos);
    std::vector<std::string> cells;
    std::stringstream ls(table.substr(at, table.find('\n', at) - at));
    for (std::string cell; std::getline(ls, cell, '|');) cells.push_back(cell);
    CATCH_REQUIRE(cells.size() == 18);
    for (std::size_t k = 0; k < 2; ++k) {
      const auto& o = res.at("methods").at(k == 0 ? "top" : "atrs").at("overall");
      char want[64];
      std::snprintf(want, sizeof want, " %.0f ", o.at("iterations_mean_all_solved").get<double>());
      CATCH_CHECK(cells[2 + 8 * k + 1] == want);
      std::snprintf(want, sizeof want, " %.2f ", o.at("success_rate").get<double>());
      CATCH_CHECK(cells[2 + 8 * k + 7] == want);
    }
  }
  CATCH_CHECK(some_unsolved);  // the ADMM alone: the all-solved means are over fewer instances
  // Polished, TOP stops at the certificate's first refinement on the chains it solves.
  const auto pol = nlohmann::json::parse(slurp(dir / "polished" / "results.json"));
  CATCH_CHECK(pol.at("methods").at("top").at("overall").at("iterations_median").get<double>() == 25.0);
  fs::remove_all(dir);
}

CATCH_TEST_CASE("atrs plan --map: a generated map's point cloud round-trips into the same plan", "[cli][ply]") {
  // generate --map-out writes the map as a PLY cloud; planning on that cloud between a generated
  // instance's start and goal must rebuild the same front end (same segment count) and solve as
  // the instance does. A start inside an obstacle is bad input naming --start.
  const fs::path dir = fs::temp_directory_path() / ("atrs_cli_ply_" + std::to_string(::getpid()));
  fs::remove_all(dir);
  fs::create_directories(dir);
  const std::string set = (dir / "a.json").string(), cloud = (dir / "a.ply").string();
  CATCH_REQUIRE(run("generate --map forest --length short --count 2 --seed 31 --out " + set + " --map-out " + cloud) == 0);
  const auto problems = atrs::load_problem_set(set);
  auto xyz = [](const Eigen::Vector3d& p) {
    char b[96];
    std::snprintf(b, sizeof b, "%.6f,%.6f,%.6f", p.x(), p.y(), p.z());
    return std::string(b);
  };
  for (int i = 0; i < 2; ++i) {
    const auto& pb = problems[static_cast<std::size_t>(i)];
    const std::string traj = (dir / ("t" + std::to_string(i) + ".json")).string();
    CATCH_CHECK(run("plan --map " + cloud + " --start " + xyz(pb.start.p) + " --goal " + xyz(pb.goal.p) + " --out " +
                    traj) == 0);
    const auto j = nlohmann::json::parse(slurp(traj));
    CATCH_CHECK(j.at("segments").size() == static_cast<std::size_t>(pb.num_segments()));
    CATCH_CHECK(run("plan --problems " + set + " --index " + std::to_string(i)) == 0);
  }
  // The same cloud feeds atrs replan: the global route from the front end, then the cycles.
  const fs::path rdir = dir / "replan";
  CATCH_REQUIRE(run("replan --cloud " + cloud + " --start " + xyz(problems[0].start.p) + " --goal " +
                    xyz(problems[0].goal.p) + " --cycles 6 --method top --out " + rdir.string()) == 0);
  const auto summary = nlohmann::json::parse(slurp(rdir / "summary.json"));
  CATCH_CHECK(summary.at("map").at("kind") == "cloud");
  CATCH_CHECK(summary.at("cycles") == 6);
  CATCH_CHECK(summary.at("failed_cycles") == 0);
  CATCH_CHECK(summary.at("global").at("top").at("success") == true);
  // An obstacle point: the centre of an occupied voxel of the cloud itself.
  std::ifstream f(cloud, std::ios::binary);
  std::string line;
  while (std::getline(f, line) && line != "end_header") {
  }
  float p[3];
  f.read(reinterpret_cast<char*>(p), sizeof p);
  CATCH_REQUIRE(f);
  const Eigen::Vector3d inside(p[0], p[1], p[2]);
  const std::string cmd = std::string(ATRS_BINARY) + " plan --map " + cloud + " --start " + xyz(inside) + " --goal " +
                          xyz(problems[0].goal.p) + " 2>&1";
  FILE* pipe = popen(cmd.c_str(), "r");
  CATCH_REQUIRE(pipe);
  std::string out;
  char buf[512];
  while (fgets(buf, sizeof buf, pipe)) out += buf;
  const int rc = pclose(pipe);
  CATCH_CHECK(WEXITSTATUS(rc) == 2);
  CATCH_CHECK_THAT(out, Catch::Contains("--start: lies inside an obstacle"));
  fs::remove_all(dir);
}
