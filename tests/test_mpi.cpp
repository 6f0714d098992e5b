// Distributed runs under `mpirun -np K` on localhost against the single-process run of the same
// command: generate (byte-identical sets), evaluate (identical results but for wall times; a
// failed or killed rank leaves no results file), train (one rank = the single process exactly;
// two ranks: same instances and K_base, deterministic, and an interrupted-and-resumed run equals
// the uninterrupted one).
#include <sys/wait.h>
#include <unistd.h>

#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "atrs/rl/torchscript_policy.hpp"
#include "atrs/rl/train_settings.hpp"
#include "atrs/solver/random.hpp"

#include "support/files.hpp"

#define CATCH_CONFIG_PREFIX_ALL
#include <catch2/catch.hpp>

namespace fs = std::filesystem;

namespace {

/// Where run() leaves the command's stderr.
std::string stderr_path() {
  return (fs::temp_directory_path() / ("atrs_mpi_stderr_" + std::to_string(::getpid()) + ".txt")).string();
}

/// Exit status of `[mpirun -np ranks] atrs args` (ranks 0: no launcher at all).
int run(int ranks, const std::string& args, const std::string& env = "") {
  // Root in CI containers; no CMA between ranks (ptrace is often not allowed in containers).
  static const bool once = [] {
    setenv("OMPI_ALLOW_RUN_AS_ROOT", "1", 1);
    setenv("OMPI_ALLOW_RUN_AS_ROOT_CONFIRM", "1", 1);
    setenv("OMPI_MCA_btl_vader_single_copy_mechanism", "none", 1);
    setenv("OMPI_MCA_rmaps_base_oversubscribe", "1", 1);
    return true;
  }();
  (void)once;
  std::string cmd = env.empty() ? std::string() : env + " ";
  if (ranks > 0) cmd += std::string(ATRS_MPIEXEC) + " -np " + std::to_string(ranks) + " ";
  cmd += std::string(ATRS_BINARY) + " " + args + " >/dev/null 2>" + stderr_path();
  const int rc = std::system(cmd.c_str());
  return WIFEXITED(rc) ? WEXITSTATUS(rc) : -1;
}

using atrs::testing::slurp;

std::vector<std::vector<std::string>> csv(const fs::path& p) {
  std::vector<std::vector<std::string>> rows;
  std::ifstream f(p);
  for (std::string line; std::getline(f, line);) {
    std::vector<std::string> row;
    std::stringstream ss(line);
    for (std::string cell; std::getline(ss, cell, ',');) row.push_back(cell);
    rows.push_back(row);
  }
  return rows;
}

/// The rows without the named columns (wall times).
std::vector<std::vector<std::string>> without(std::vector<std::vector<std::string>> rows,
                                              const std::vector<std::string>& drop) {
  if (rows.empty()) return rows;
  std::vector<std::size_t> keep;
  for (std::size_t c = 0; c < rows[0].size(); ++c)
    if (std::find(drop.begin(), drop.end(), rows[0][c]) == drop.end()) keep.push_back(c);
  for (auto& r : rows) {
    std::vector<std::string> k;
    for (std::size_t c : keep) k.push_back(c < r.size() ? r[c] : "");
    r = k;
  }
  return rows;
}

/// results.json without wall times and the rank count.
nlohmann::json strip_times(nlohmann::json j) {
  if (j.is_object()) {
    for (const char* k : {"time_ms_mean", "time_ms_median", "time_ms_mean_all_solved", "inference_ms_mean", "ranks"})
      j.erase(k);
    for (auto& [k, v] : j.items()) v = strip_times(v);
  }
  return j;
}

struct TempDir {
  fs::path path;
  explicit TempDir(const std::string& name)
      : path(fs::temp_directory_path() / ("atrs_mpi_" + name + "_" + std::to_string(::getpid()))) {
    fs::remove_all(path);
    fs::create_directories(path);
  }
  ~TempDir() { fs::remove_all(path); }
};

const std::string kData = std::string(ATRS_SOURCE_DIR) + "/data";

}  // namespace

CATCH_TEST_CASE("mpirun atrs generate writes the single-process set, whatever the rank count", "[mpi][generate]") {
  TempDir d("generate");
  const std::string args = "generate --map forest --length medium --count 7 --seed 11 --out ";
  CATCH_REQUIRE(run(0, args + (d.path / "solo.json").string()) == 0);
  CATCH_REQUIRE(run(2, args + (d.path / "np2.json").string()) == 0);
  CATCH_REQUIRE(run(3, args + (d.path / "np3.json").string()) == 0);
  const std::string solo = slurp(d.path / "solo.json");
  CATCH_CHECK(solo.size() > 1000);
  CATCH_CHECK(slurp(d.path / "np2.json") == solo);
  CATCH_CHECK(slurp(d.path / "np3.json") == solo);
  // Commands that do not share their work refuse a launcher with more than one process.
  CATCH_CHECK(run(2, "config") == 2);
  CATCH_CHECK(slurp(stderr_path()).find("runs in one process") != std::string::npos);
  CATCH_CHECK(run(1, "config") == 0);
}

CATCH_TEST_CASE("mpirun atrs evaluate gives the single-process results, and a failed rank leaves none",
                "[mpi][evaluate]") {
  TempDir d("evaluate");
  const std::string args = "evaluate -p " + kData + "/problems/perlin_0.2_short.json -p " + kData +
                           "/problems/maze_medium.json --limit 4 -m top,heuristic,rule,atrs --policy " + kData +
                           "/models/atrs_policy.pt --trace-instance 5 -o ";
  CATCH_REQUIRE(run(0, args + (d.path / "solo").string()) == 0);
  CATCH_REQUIRE(run(2, args + (d.path / "np2").string()) == 0);
  CATCH_REQUIRE(run(3, args + (d.path / "np3").string()) == 0);
  const auto solo = nlohmann::json::parse(slurp(d.path / "solo" / "results.json"));
  CATCH_CHECK(solo["ranks"] == 1);
  CATCH_CHECK(solo["complete"] == true);
  CATCH_CHECK(solo["runs"] == 32);
  const auto solo_csv = csv(d.path / "solo" / "instances.csv");
  CATCH_REQUIRE(solo_csv.size() == 33);
  for (const char* k : {"np2", "np3"}) {
    CATCH_INFO(k);
    const auto r = nlohmann::json::parse(slurp(d.path / k / "results.json"));
    CATCH_CHECK(r["ranks"] == (std::string(k) == "np2" ? 2 : 3));
    CATCH_CHECK(strip_times(r) == strip_times(solo));
    CATCH_CHECK(without(csv(d.path / k / "instances.csv"), {"time_ms", "inference_ms", "refine_ms"}) ==
                without(solo_csv, {"time_ms", "inference_ms", "refine_ms"}));
    CATCH_CHECK(slurp(d.path / k / "convergence.csv") == slurp(d.path / "solo" / "convergence.csv"));
    // table.md: every cell but the Time columns (the 4th to 6th of each method's 8).
    auto cells = [](const std::string& text) {
      std::vector<std::string> out;
      std::stringstream ss(text);
      for (std::string line; std::getline(ss, line);) {
        std::stringstream ls(line);
        int col = 0;
        for (std::string cell; std::getline(ls, cell, '|'); ++col)
          if (col < 2 || (col - 2) % 8 < 3 || (col - 2) % 8 > 5) out.push_back(cell);
      }
      return out;
    };
    CATCH_CHECK(cells(slurp(d.path / k / "table.md")) == cells(slurp(d.path / "solo" / "table.md")));
  }
  CATCH_CHECK(slurp(d.path / "np2" / "convergence.csv").find("rule,") != std::string::npos);

  // A rank that throws: rank 0 names it, exits non-zero and writes nothing.
  CATCH_CHECK(run(2, args + (d.path / "failed").string(), "ATRS_FAULT=1:throw") != 0);
  CATCH_CHECK(!fs::exists(d.path / "failed" / "results.json"));
  const std::string err = slurp(stderr_path());
  CATCH_CHECK(err.find("rank 1 of 2 failed") != std::string::npos);
  CATCH_CHECK(err.find("no results written") != std::string::npos);
  // A rank that dies: the job fails and no results file appears.
  CATCH_CHECK(run(2, args + (d.path / "killed").string(), "ATRS_FAULT=1:kill") != 0);
  CATCH_CHECK(!fs::exists(d.path / "killed" / "results.json"));
}

CATCH_TEST_CASE("mpirun atrs train: one rank is the single process, two are deterministic and resume exactly",
                "[mpi][train]") {
  TempDir d("train");
  // Small networks and constant schedules, so that a run of 64 episodes resumed to 128 is the
  // run of 128 (the schedules anneal over `episodes`).
  atrs::rl::TrainSettings st;
  st.episodes = 128;
  st.seed = 3;
  st.parallel_envs = 4;
  st.round_episodes = 32;
  st.log_every = 16;
  st.checkpoint_every = 1000;
  st.td3.hidden = 32;
  st.td3.batch_size = 64;
  st.td3.warmup_transitions = 256;
  st.td3.exploration_noise_end = st.td3.exploration_noise_start;
  st.credit.explore_end = st.credit.explore_start;
  const fs::path config = d.path / "train.json";
  std::ofstream(config) << atrs::rl::train_settings_to_json(st, 2);
  const std::string args = "train -c " + config.string() + " -p " + kData + "/problems/perlin_0.2_short.json -o ";
  const std::vector<std::string> walls{"wall_s", "rollout_s", "network_s"};

  CATCH_REQUIRE(run(0, args + (d.path / "solo").string()) == 0);
  CATCH_REQUIRE(run(1, args + (d.path / "np1").string()) == 0);
  CATCH_REQUIRE(run(2, args + (d.path / "np2").string()) == 0);
  const auto solo_log = csv(d.path / "solo" / "log.csv");
  CATCH_REQUIRE(solo_log.size() == 9);  // header + 128 / 16 rows
  // One rank: the single-process run, to the last digit of every column but the wall times.
  CATCH_CHECK(without(csv(d.path / "np1" / "log.csv"), walls) == without(solo_log, walls));
  CATCH_CHECK(slurp(d.path / "np1" / "splits.csv") == slurp(d.path / "solo" / "splits.csv"));

  // Two ranks (a learner and an actor): the same K_base, the same episodes on the same
  // instances (rounds are fixed sets of episodes: the rows of a round have the same mean K_base
  // as one process's, which logs in finishing order), and the networks learn (critic loss).
  CATCH_CHECK(slurp(d.path / "np2" / "k_base.csv") == slurp(d.path / "solo" / "k_base.csv"));
  const auto np2_log = csv(d.path / "np2" / "log.csv");
  CATCH_REQUIRE(np2_log.size() == solo_log.size());
  double critic = 0;
  for (std::size_t i = 1; i < np2_log.size(); ++i) {
    CATCH_CHECK(np2_log[i][0] == solo_log[i][0]);  // episodes
    CATCH_CHECK(np2_log[i][2] == solo_log[i][2]);  // batch_episodes
    critic += std::stod(np2_log[i][9]);
  }
  for (std::size_t i = 1; i + 1 < np2_log.size(); i += 2)  // 2 rows of 16 per round of 32
    CATCH_CHECK(std::stod(np2_log[i][5]) + std::stod(np2_log[i + 1][5]) ==
                Approx(std::stod(solo_log[i][5]) + std::stod(solo_log[i + 1][5])).margin(0.011));
  CATCH_CHECK(critic > 0);
  // The learner's checkpoint exports a policy that evaluate runs.
  CATCH_CHECK(run(0, "export --checkpoint " + (d.path / "np2" / "checkpoint.pt").string() + " -o " +
                         (d.path / "np2.pt").string()) == 0);
  CATCH_CHECK(run(0, "evaluate -p " + kData + "/problems/perlin_0.2_short.json --limit 2 -m atrs --policy " +
                         (d.path / "np2.pt").string() + " -o " + (d.path / "np2_eval").string()) == 0);

  // 64 episodes, then --resume to 128, on two ranks: the uninterrupted two-rank run exactly.
  CATCH_REQUIRE(run(2, args + (d.path / "resumed").string() + " -n 64") == 0);
  CATCH_REQUIRE(run(2, args + (d.path / "resumed").string() + " -n 128 --resume") == 0);
  CATCH_CHECK(without(csv(d.path / "resumed" / "log.csv"), walls) == without(np2_log, walls));
  CATCH_CHECK(slurp(d.path / "resumed" / "splits.csv") == slurp(d.path / "np2" / "splits.csv"));
  CATCH_CHECK(run(0, "export --checkpoint " + (d.path / "resumed" / "checkpoint.pt").string() + " -o " +
                         (d.path / "resumed.pt").string()) == 0);
  // The same weights: the same actions, to the bit, on random observations.
  atrs::rl::TorchScriptPolicy a((d.path / "np2.pt").string()), b((d.path / "resumed.pt").string());
  atrs::SplitMix64 rng(9);
  std::vector<atrs::rl::Observation> obs(64);
  for (auto& o : obs)
    for (float& x : o) x = static_cast<float>(rng.uniform(-2.0, 2.0));
  const auto act_a = a.act(obs), act_b = b.act(obs);
  CATCH_CHECK(act_a == act_b);
  // ... and not those of the single-process run (the check can tell weights apart).
  CATCH_CHECK(run(0, "export --checkpoint " + (d.path / "solo" / "checkpoint.pt").string() + " -o " +
                         (d.path / "solo.pt").string()) == 0);
  CATCH_CHECK(atrs::rl::TorchScriptPolicy((d.path / "solo.pt").string()).act(obs) != act_a);
}
