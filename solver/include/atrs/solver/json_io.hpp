#pragma once
// JSON reading and writing of problems, problem sets, trajectories and solver settings.
// Formats are documented in docs/FORMATS.md. Every loader validates and throws JsonError whose
// message names the offending field by its path, e.g. "problems[2].segments[0].duration".

#include <cstdint>
#include <functional>
#include <limits>
#include <stdexcept>
#include <string>
#include <type_traits>
#include <vector>

#include "atrs/solver/cadmm.hpp"
#include "atrs/solver/problem.hpp"
#include "atrs/solver/trajectory.hpp"

namespace atrs {

class JsonError : public std::invalid_argument {
 public:
  using std::invalid_argument::invalid_argument;
};

constexpr const char* kProblemSetFormat = "atrs-problems/1";
/// Input caps (docs/ROBUSTNESS.md): files larger than this are refused before they are read, and
/// JSON nested deeper than kMaxJsonDepth levels is refused while parsing.
constexpr long long kMaxInputBytes = 256LL << 20;
constexpr int kMaxJsonDepth = 64;

/// Integer field of a JSON document, range-checked for T; throws JsonError naming `path`.
template <typename T, typename Json>
T integer(const Json& j, const std::string& path) {
  const auto bad = [&] { throw JsonError(path + ": expected an integer in [" + std::to_string(std::numeric_limits<T>::min()) +
                                         ", " + std::to_string(std::numeric_limits<T>::max()) + "]"); };
  if (j.is_number_unsigned()) {
    const auto v = j.template get<std::uint64_t>();
    if (v > static_cast<std::uint64_t>(std::numeric_limits<T>::max())) bad();
    return static_cast<T>(v);
  }
  if (!j.is_number_integer()) bad();
  const auto v = j.template get<std::int64_t>();
  if constexpr (std::is_signed_v<T>) {
    if (v < static_cast<std::int64_t>(std::numeric_limits<T>::min()) ||
        v > static_cast<std::int64_t>(std::numeric_limits<T>::max()))
      bad();
  } else {
    if (v < 0) bad();
  }
  return static_cast<T>(v);
}
constexpr const char* kTrajectoryFormat = "atrs-trajectory/1";

/// One problem as a JSON object (the elements of a problem set's "problems" array).
std::string problem_to_json(const Problem& problem, int indent = -1);
/// Parses and validates (atrs::validate) one problem object.
Problem problem_from_json(const std::string& text);

/// {"format": "atrs-problems/1", "problems": [...]}. Reading refuses an empty "problems" array
/// (JsonError naming `problems`): every consumer (plan, evaluate, train) needs at least one.
std::string problem_set_to_json(const std::vector<Problem>& problems, int indent = -1);
std::vector<Problem> problem_set_from_json(const std::string& text);
std::vector<Problem> load_problem_set(const std::string& path);
void save_problem_set(const std::string& path, const std::vector<Problem>& problems);

/// {"format": "atrs-trajectory/1", "duration": ..., "energy": ..., "segments": [{"duration": T,
///  "coeffs": [[x0..x5], [y0..y5], [z0..z5]]}]} with physical coefficients, increasing powers.
std::string trajectory_to_json(const Trajectory& traj, int indent = -1);
Trajectory trajectory_from_json(const std::string& text);

/// Solver settings; absent fields keep their defaults, unknown fields are an error.
std::string settings_to_json(const CadmmSettings& settings, int indent = 2);
CadmmSettings settings_from_json(const std::string& text);
CadmmSettings load_settings(const std::string& path);

/// Reads a whole file; throws std::invalid_argument naming the path when it cannot be opened or
/// is larger than max_bytes (input errors).
std::string read_text_file(const std::string& path, long long max_bytes = kMaxInputBytes);
/// parse(read_text_file(path)) with a JsonError of either prefixed by "path: ": the file loaders'
/// shared form (load_problem_set, load_settings, rl::load_train_settings).
template <typename Parse>
auto load_json_file(const std::string& path, Parse&& parse) {
  try {
    return parse(read_text_file(path));
  } catch (const JsonError& e) {
    throw JsonError(path + ": " + e.what());
  }
}
/// Writes a whole file atomically: a temporary file in the same directory, fsync, rename, fsync
/// of the directory. A crash or kill leaves either the old file or the new one, never a torn one.
/// Throws std::runtime_error naming the path (and the reason, e.g. "No space left on device").
void write_text_file(const std::string& path, const std::string& text);
/// Atomic replace for writers that produce a file themselves (LibTorch archives): calls
/// write(tmp_path), fsyncs tmp_path, renames it onto path. Same guarantees and errors as above.
void write_file_atomically(const std::string& path, const std::function<void(const std::string& tmp_path)>& write);
/// Throws std::invalid_argument ("<what> <dir>: ...") unless dir exists or can be created and a
/// 1 MiB probe file can be written to it (so a full disk fails before any work starts).
void check_writable_directory(const std::string& dir, const std::string& what);
/// Same for the directory that will hold `file` (its parent; "." when it has none).
void check_writable_file(const std::string& file, const std::string& what);

}  // namespace atrs
