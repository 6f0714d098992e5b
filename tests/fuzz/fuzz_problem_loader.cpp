// libFuzzer harness: the problem-set and solver-settings loaders on arbitrary bytes. Every input
// must either load or throw an input error (std::invalid_argument); anything else (a crash, a
// sanitizer report, another exception, a hang) is a bug. Built by scripts/fuzz.sh.
#include <cstddef>
#include <cstdint>
#include <stdexcept>
#include <string>

#include "atrs/solver/json_io.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string text(reinterpret_cast<const char*>(data), size);
  try {
    const auto problems = atrs::problem_set_from_json(text);
    // A loaded set must survive a round trip unchanged in size.
    if (atrs::problem_set_from_json(atrs::problem_set_to_json(problems)).size() != problems.size()) __builtin_trap();
  } catch (const std::invalid_argument&) {
  }
  try {
    (void)atrs::settings_from_json(text);
  } catch (const std::invalid_argument&) {
  }
  return 0;
}
