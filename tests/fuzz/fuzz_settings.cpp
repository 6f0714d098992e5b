// libFuzzer harness: the settings JSON the Python module and the CLI take, on arbitrary bytes:
// solver settings (settings_from_json, solver/src/json_io.cpp; atrs.solve(settings=...),
// atrs.Solver, atrs.ResplitEnv, atrs.Planner) and training settings (train_settings_from_json,
// rl/src/train_settings.cpp; no LibTorch needed). Every input must either load or throw an input
// error (std::invalid_argument); what loads must validate and survive a round trip through its
// writer unchanged. Anything else (a crash, a sanitizer report, another exception, a hang) is a
// bug. Built by scripts/fuzz.sh.
#include <cstddef>
#include <cstdint>
#include <stdexcept>
#include <string>

#include "atrs/rl/train_settings.hpp"
#include "atrs/solver/json_io.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string text(reinterpret_cast<const char*>(data), size);
  try {
    const atrs::CadmmSettings st = atrs::settings_from_json(text);
    st.validate();  // what loads is valid
    const std::string once = atrs::settings_to_json(st);
    if (atrs::settings_to_json(atrs::settings_from_json(once)) != once) __builtin_trap();
  } catch (const std::invalid_argument&) {
  }
  try {
    const atrs::rl::TrainSettings ts = atrs::rl::train_settings_from_json(text);
    const std::string once = atrs::rl::train_settings_to_json(ts);
    if (atrs::rl::train_settings_to_json(atrs::rl::train_settings_from_json(once)) != once) __builtin_trap();
  } catch (const std::invalid_argument&) {
  }
  return 0;
}
