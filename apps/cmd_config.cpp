// atrs config: print the built-in solver settings as JSON (the content of configs/solver.json).
#include <cstdio>

#include "atrs/solver/json_io.hpp"
#include "commands.hpp"

namespace atrs::apps {

Command register_config(CLI::App&) {
  return [] {
    std::printf("%s\n", settings_to_json(CadmmSettings{}, 2).c_str());
    return 0;
  };
}

}  // namespace atrs::apps
