// atrs: command-line tool of the ATRS framework.
#include <omp.h>

#include <algorithm>
#include <cstdio>
#include <cstdlib>
#include <exception>
#include <map>
#include <string>
#include <vector>

#include "atrs/dist/comm.hpp"
#include "commands.hpp"

namespace {

/// Errors are one line: LibTorch messages carry newlines (and backtraces).
std::string one_line(std::string s) {
  while (!s.empty() && (s.back() == '\n' || s.back() == ' ')) s.pop_back();
  for (char& c : s)
    if (c == '\n' || c == '\r') c = ' ';
  return s;
}

}  // namespace

std::vector<atrs::apps::CommandSpec>& atrs::apps::command_registry() {
  static std::vector<CommandSpec> registry;
  return registry;
}

int main(int argc, char** argv) {
  CLI::App app{"ATRS: long-horizon quadrotor trajectory optimization with adaptive re-splitting"};
  app.require_subcommand(1);
  std::map<CLI::App*, atrs::apps::Command> commands;
  std::vector<atrs::apps::CommandSpec> specs = atrs::apps::command_registry();
  std::sort(specs.begin(), specs.end(), [](const auto& x, const auto& y) { return x.order < y.order; });
  std::map<const CLI::App*, bool> distributed;
  for (const atrs::apps::CommandSpec& spec : specs) {
    CLI::App* sub = app.add_subcommand(spec.name, spec.description);
    commands[sub] = spec.add(*sub);
    distributed[sub] = spec.distributed;
  }
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    if (e.get_exit_code() == 0) return app.exit(e);  // --help
    // Bad command-line input: the message, the usage of the (sub)command, exit status 2.
    const CLI::App* where = &app;
    for (const auto& entry : commands)
      if (entry.first->parsed()) where = entry.first;
    std::fprintf(stderr, "atrs: error: %s\n%s", one_line(e.what()).c_str(), where->help().c_str());
    return 2;
  }
  // Under mpirun/srun every rank runs the same command. The distributed ones (generate, evaluate,
  // train) share their work across the ranks; the others would only repeat it (and race on their
  // outputs), so they refuse to run under a launcher with more than one process.
  atrs::dist::Comm& comm = atrs::dist::Comm::world();
  if (comm.distributed())
    for (const auto& [sub, run] : commands)
      if (sub->parsed() && !distributed[sub]) {
        std::string shared;
        for (const auto& spec : specs)
          if (spec.distributed) shared += (shared.empty() ? "" : ", ") + spec.name;
        if (comm.rank() == 0)
          std::fprintf(stderr,
                       "atrs: error: atrs %s runs in one process: start it without mpirun/srun (%s share their "
                       "work across %d processes)\n",
                       sub->get_name().c_str(), shared.c_str(), comm.size());
        return 2;
      }
  // Ranks sharing a node share its cores (unless OMP_NUM_THREADS says otherwise).
  if (comm.distributed() && !std::getenv("OMP_NUM_THREADS")) omp_set_num_threads(comm.default_threads());
  int code = 0;
  std::string error;
  try {
    for (auto& [sub, run] : commands)
      if (sub->parsed()) code = run();
  } catch (const std::invalid_argument& e) {  // bad input (files, fields, values)
    error = e.what();
    code = 2;
  } catch (const std::exception& e) {  // runtime failures (I/O, resources)
    error = e.what();
    code = 1;
  } catch (...) {
    error = "unknown exception";
    code = 1;
  }
  if (!error.empty()) {
    std::fprintf(stderr, "atrs: error: %s%s\n", comm.tag().c_str(), one_line(error).c_str());
    // The other ranks may be waiting in a collective: end them all (mpirun's exit status is code).
    if (comm.distributed()) {
      std::fflush(stderr);
      comm.abort(code);
    }
  }
  return code;
}
