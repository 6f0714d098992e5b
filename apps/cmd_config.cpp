// atrs config: print the built-in settings as JSON: the solver's (configs/solver.json) or, with
// --train, the training configuration (configs/train.json).
#include <cstdio>
#include <memory>

#include "atrs/rl/train_settings.hpp"
#include "atrs/solver/json_io.hpp"
#include "commands.hpp"

namespace atrs::apps {

Command register_config(CLI::App& app) {
  auto train = std::make_shared<bool>(false);
  app.add_flag("--train", *train, "Print the training configuration instead of the solver settings");
  return [train] {
    const std::string text = *train ? rl::train_settings_to_json(rl::TrainSettings{}) : settings_to_json(CadmmSettings{}, 2);
    std::printf("%s\n", text.c_str());
    return 0;
  };
}

}  // namespace atrs::apps
