#pragma once
// JSON reading and writing of problems, problem sets, trajectories and solver settings.
// Formats are documented in docs/FORMATS.md. Every loader validates and throws JsonError whose
// message names the offending field by its path, e.g. "problems[2].segments[0].duration".

#include <stdexcept>
#include <string>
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
constexpr const char* kTrajectoryFormat = "atrs-trajectory/1";

/// One problem as a JSON object (the elements of a problem set's "problems" array).
std::string problem_to_json(const Problem& problem, int indent = -1);
/// Parses and validates (atrs::validate) one problem object.
Problem problem_from_json(const std::string& text);

/// {"format": "atrs-problems/1", "problems": [...]}.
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

/// Whole-file helpers; throw std::runtime_error naming the path on I/O failure.
std::string read_text_file(const std::string& path);
void write_text_file(const std::string& path, const std::string& text);

}  // namespace atrs
