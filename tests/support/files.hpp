#pragma once
// Small file helpers of the tests that run the tool (header-only: included by relative path, so
// the planner tests, which link only the installed-style library, can use it too).

#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>

namespace atrs::testing {

/// The whole file as bytes ("" if it cannot be opened).
inline std::string slurp(const std::filesystem::path& p) {
  std::ifstream f(p, std::ios::binary);
  std::stringstream ss;
  ss << f.rdbuf();
  return ss.str();
}

}  // namespace atrs::testing
