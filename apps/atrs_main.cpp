// atrs: command-line tool of the ATRS framework.
#include <omp.h>

#include <cstdio>
#include <cstdlib>
#include <exception>
#include <map>
#include <string>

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

int main(int argc, char** argv) {
  CLI::App app{"ATRS: long-horizon quadrotor trajectory optimization with adaptive re-splitting"};
  app.require_subcommand(1);
  std::map<CLI::App*, atrs::apps::Command> commands;
  auto add = [&](CLI::App* sub, atrs::apps::Command run) { commands[sub] = std::move(run); };
  {
    CLI::App* sub = app.add_subcommand("plan", "Solve problems of a problem set with the CADMM solver, or plan start -> goal on a point cloud (--map)");
    add(sub, atrs::apps::register_plan(*sub));
  }
  {
    CLI::App* sub = app.add_subcommand("generate", "Generate a map and a problem set on it");
    add(sub, atrs::apps::register_generate(*sub));
  }
#ifdef ATRS_WITH_TORCH
  {
    CLI::App* sub = app.add_subcommand("train", "Train the re-splitting policy with TD3 on a problem set");
    add(sub, atrs::apps::register_train(*sub));
  }
  {
    CLI::App* sub = app.add_subcommand("export", "Export a training checkpoint's actor as a TorchScript policy");
    add(sub, atrs::apps::register_export(*sub));
  }
  {
    CLI::App* sub = app.add_subcommand("evaluate", "Compare top, heuristic and the learned policy on problem sets");
    add(sub, atrs::apps::register_evaluate(*sub));
  }
  {
    CLI::App* sub = app.add_subcommand("replan", "Receding-horizon replanning along a global route through a generated map");
    add(sub, atrs::apps::register_replan(*sub));
  }
#endif
  {
    CLI::App* sub = app.add_subcommand("config", "Print the default solver (or --train: training) settings");
    add(sub, atrs::apps::register_config(*sub));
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
  // Under mpirun/srun every rank runs the same command. generate, evaluate and train share their
  // work across the ranks; the other commands would only repeat it (and race on their outputs),
  // so they refuse to run under a launcher with more than one process.
  atrs::dist::Comm& comm = atrs::dist::Comm::world();
  if (comm.distributed())
    for (const auto& [sub, run] : commands)
      if (sub->parsed() && sub->get_name() != "generate" && sub->get_name() != "evaluate" && sub->get_name() != "train") {
        if (comm.rank() == 0)
          std::fprintf(stderr,
                       "atrs: error: atrs %s runs in one process: start it without mpirun/srun (generate, evaluate "
                       "and train share their work across %d processes)\n",
                       sub->get_name().c_str(), comm.size());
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
