// The atrs tool's learning subcommands end to end: evaluate (results.json shape, CSV rows, table),
// export, and the exit status on bad input.
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>

#include <nlohmann/json.hpp>

#include "atrs/rl/networks.hpp"

#define CATCH_CONFIG_PREFIX_ALL
#include <catch2/catch.hpp>

namespace fs = std::filesystem;

namespace {

int run(const std::string& args) {
  const std::string cmd = std::string(ATRS_BINARY) + " " + args + " >/dev/null 2>&1";
  const int rc = std::system(cmd.c_str());
  return WIFEXITED(rc) ? WEXITSTATUS(rc) : -1;
}

std::string slurp(const fs::path& p) {
  std::ifstream f(p);
  std::stringstream ss;
  ss << f.rdbuf();
  return ss.str();
}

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
  fs::remove_all(dir);
}
