// atrs config: print the built-in settings as JSON: the solver's (configs/solver.json), with
// --preset tight the tight-duration solver settings (configs/solver_tight.json), with --admm-only
// either without polishing (the ADMM alone, as the MDP and Table II run it), or, with --train, the
// training configuration (configs/train.json).
#include <cstdio>
#include <memory>

#include "atrs/rl/train_settings.hpp"
#include "atrs/solver/json_io.hpp"
#include "commands.hpp"

namespace atrs::apps {

Command register_config(CLI::App& app) {
  auto train = std::make_shared<bool>(false);
  auto preset = std::make_shared<std::string>("default");
  auto admm_only = std::make_shared<bool>(false);
  app.add_flag("--train", *train, "Print the training configuration instead of the solver settings");
  app.add_option("--preset", *preset, "Solver settings preset: default, or tight (tight durations, online replanning)")
      ->check(CLI::IsMember({"default", "tight"}));
  app.add_flag("--admm-only", *admm_only,
               "The preset without polishing (stop.polish false): the ADMM alone, the MDP's and Table II's setting");
  return [train, preset, admm_only] {
    CadmmSettings solver = *preset == "tight" ? CadmmSettings::tight_durations() : CadmmSettings{};
    if (*admm_only) solver.stop.polish = false;
    const std::string text = *train ? rl::train_settings_to_json(rl::TrainSettings{}) : settings_to_json(solver, 2);
    std::printf("%s\n", text.c_str());
    return 0;
  };
}

const CommandRegistration kConfigCommand{{"config", register_config,
                                       "Print the default solver (or --train: training) settings", 70, false}};
}  // namespace atrs::apps
