#pragma once
// Subcommands of the `atrs` tool. Each registers its options on the parent app and returns the
// function that runs it (exit code).

#include <functional>

#include <CLI/CLI.hpp>

namespace atrs::apps {

using Command = std::function<int()>;

Command register_plan(CLI::App& app);
Command register_config(CLI::App& app);
Command register_generate(CLI::App& app);
// Only with ATRS_WITH_TORCH (atrs_rl).
Command register_train(CLI::App& app);
Command register_export(CLI::App& app);
Command register_evaluate(CLI::App& app);
Command register_replan(CLI::App& app);

}  // namespace atrs::apps
