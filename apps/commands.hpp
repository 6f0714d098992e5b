#pragma once
// Subcommands of the `atrs` tool. Each registers its options on the parent app and returns the
// function that runs it (exit code).

#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <functional>
#include <sstream>
#include <stdexcept>
#include <string>
#include <vector>

#include <CLI/CLI.hpp>

#include "atrs/envgen/point_cloud.hpp"

namespace atrs::apps {

/// "x,y,z" (COUNT comma-separated finite numbers) -> values; throws std::invalid_argument naming
/// the option.
inline std::vector<double> parse_numbers(const std::string& text, std::size_t count, const std::string& option) {
  std::vector<double> v;
  std::stringstream ss(text);
  for (std::string tok; std::getline(ss, tok, ',');) {
    char* end = nullptr;
    const double x = std::strtod(tok.c_str(), &end);
    if (tok.empty() || end == tok.c_str() || *end != '\0' || !std::isfinite(x))
      throw std::invalid_argument(option + ": '" + tok + "' is not a finite number");
    v.push_back(x);
  }
  if (v.size() != count)
    throw std::invalid_argument(option + ": expected " + std::to_string(count) + " comma-separated numbers, got " +
                                std::to_string(v.size()));
  return v;
}

/// The shipped policy next to this executable: <exe>/../../data/models/atrs_policy.pt (the build
/// tree, build/apps/atrs) or <exe>/../share/atrs/models/atrs_policy.pt (an installed tree); ""
/// when neither exists.
inline std::string shipped_policy_path() {
  std::error_code ec;
  const std::filesystem::path exe = std::filesystem::read_symlink("/proc/self/exe", ec);
  if (ec) return "";
  for (const char* rel : {"../../data/models/atrs_policy.pt", "../share/atrs/models/atrs_policy.pt"}) {
    const std::filesystem::path p = (exe.parent_path() / rel).lexically_normal();
    if (std::filesystem::is_regular_file(p, ec)) return p.string();
  }
  return "";
}

/// The command-line options that name load_cloud_map's fields in its errors.
inline const envgen::CloudMapFields kCloudOptionNames{"--resolution", "--bounds", "--robot-radius", "--clearance"};

using Command = std::function<int()>;

/// A subcommand of the `atrs` tool. Each cmd_*.cpp defines one static CommandRegistration per
/// command (a new command is its file and its line in apps/CMakeLists.txt): `add` registers its
/// options on its CLI11 subcommand and returns the function that runs it (exit code); `order`
/// places it in --help; `distributed` says it shares its work across MPI ranks (the others refuse
/// to run under a launcher with more than one process).
struct CommandSpec {
  std::string name;
  std::function<Command(CLI::App&)> add;
  std::string description;
  int order = 0;
  bool distributed = false;
};

/// Every registered command (atrs_main.cpp; filled before main runs).
std::vector<CommandSpec>& command_registry();

struct CommandRegistration {
  explicit CommandRegistration(CommandSpec spec) { command_registry().push_back(std::move(spec)); }
};

}  // namespace atrs::apps
