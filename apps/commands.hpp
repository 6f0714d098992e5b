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

}  // namespace atrs::apps
