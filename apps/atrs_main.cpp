// atrs: command-line tool of the ATRS framework.
#include <cstdio>
#include <exception>
#include <map>

#include "commands.hpp"

int main(int argc, char** argv) {
  CLI::App app{"ATRS: long-horizon quadrotor trajectory optimization with adaptive re-splitting"};
  app.require_subcommand(1);
  std::map<CLI::App*, atrs::apps::Command> commands;
  auto add = [&](CLI::App* sub, atrs::apps::Command run) { commands[sub] = std::move(run); };
  {
    CLI::App* sub = app.add_subcommand("plan", "Solve problems of a problem set with the CADMM solver");
    add(sub, atrs::apps::register_plan(*sub));
  }
  {
    CLI::App* sub = app.add_subcommand("config", "Print the default solver settings (configs/solver.json)");
    add(sub, atrs::apps::register_config(*sub));
  }
  CLI11_PARSE(app, argc, argv);
  try {
    for (auto& [sub, run] : commands)
      if (sub->parsed()) return run();
  } catch (const std::exception& e) {
    std::fprintf(stderr, "atrs: error: %s\n", e.what());
    return 1;
  }
  return 0;
}
