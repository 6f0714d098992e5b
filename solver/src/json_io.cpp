#include "atrs/solver/json_io.hpp"

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <functional>
#include <map>
#include <sstream>

#include <nlohmann/json.hpp>

namespace atrs {

using nlohmann::json;

namespace {

[[noreturn]] void fail(const std::string& path, const std::string& why) { throw JsonError(path + ": " + why); }

const json& field(const json& obj, const char* key, const std::string& path) {
  if (!obj.is_object()) fail(path.empty() ? "top level" : path, "expected an object");
  auto it = obj.find(key);
  if (it == obj.end()) fail(path.empty() ? std::string(key) : path + "." + key, "missing");
  return *it;
}

double number(const json& j, const std::string& path) {
  if (!j.is_number()) fail(path, "expected a number");
  const double v = j.get<double>();
  if (!std::isfinite(v)) fail(path, "not finite");
  return v;
}

Eigen::Vector3d vec3(const json& j, const std::string& path) {
  if (!j.is_array() || j.size() != 3) fail(path, "expected an array of 3 numbers");
  Eigen::Vector3d v;
  for (int d = 0; d < 3; ++d) v(d) = number(j[d], path + "[" + std::to_string(d) + "]");
  return v;
}

json to_json(const Eigen::Vector3d& v) { return json::array({v.x(), v.y(), v.z()}); }

json state_to_json(const State& s) { return {{"p", to_json(s.p)}, {"v", to_json(s.v)}, {"a", to_json(s.a)}}; }

State state_from_json(const json& j, const std::string& path) {
  State s;
  s.p = vec3(field(j, "p", path), path + ".p");
  s.v = j.contains("v") ? vec3(j["v"], path + ".v") : Eigen::Vector3d::Zero();
  s.a = j.contains("a") ? vec3(j["a"], path + ".a") : Eigen::Vector3d::Zero();
  return s;
}

json problem_json(const Problem& pb) {
  json knots = json::array();
  for (const auto& k : pb.knots) knots.push_back(to_json(k));
  json segs = json::array();
  for (const auto& s : pb.segments) {
    json rows = json::array();
    for (int r = 0; r < s.corridor.rows(); ++r)
      rows.push_back({s.corridor.A(r, 0), s.corridor.A(r, 1), s.corridor.A(r, 2), s.corridor.b(r)});
    segs.push_back({{"duration", s.duration}, {"corridor", rows}});
  }
  json meta = json::parse(pb.meta.empty() ? "{}" : pb.meta);
  json limits = json::object();
  for (const BallFamily& f : kBallFamilies) limits[f.limit_key] = pb.limits.*f.limit;
  return {{"start", state_to_json(pb.start)}, {"goal", state_to_json(pb.goal)},
          {"knots", knots},                   {"segments", segs},
          {"limits", limits},
          {"meta", meta}};
}

Problem problem_from(const json& j, const std::string& path) {
  Problem pb;
  pb.start = state_from_json(field(j, "start", path), path + ".start");
  pb.goal = state_from_json(field(j, "goal", path), path + ".goal");
  const json& knots = field(j, "knots", path);
  if (!knots.is_array()) fail(path + ".knots", "expected an array");
  if (knots.size() > static_cast<std::size_t>(kMaxSegments) + 1)
    fail(path + ".knots", std::to_string(knots.size()) + " knots, more than the cap of " +
                              std::to_string(kMaxSegments + 1));
  for (size_t k = 0; k < knots.size(); ++k)
    pb.knots.push_back(vec3(knots[k], path + ".knots[" + std::to_string(k) + "]"));
  const json& segs = field(j, "segments", path);
  if (!segs.is_array()) fail(path + ".segments", "expected an array");
  if (segs.size() > static_cast<std::size_t>(kMaxSegments))
    fail(path + ".segments", std::to_string(segs.size()) + " segments, more than the cap of " +
                                 std::to_string(kMaxSegments));
  for (size_t i = 0; i < segs.size(); ++i) {
    const std::string sp = path + ".segments[" + std::to_string(i) + "]";
    Segment s;
    s.duration = number(field(segs[i], "duration", sp), sp + ".duration");
    const json& rows = field(segs[i], "corridor", sp);
    if (!rows.is_array()) fail(sp + ".corridor", "expected an array of [a_x, a_y, a_z, b] rows");
    if (rows.size() > static_cast<std::size_t>(kMaxCorridorRows))
      fail(sp + ".corridor", std::to_string(rows.size()) + " rows, more than the cap of " +
                                 std::to_string(kMaxCorridorRows));
    s.corridor.A.resize(static_cast<Eigen::Index>(rows.size()), 3);
    s.corridor.b.resize(static_cast<Eigen::Index>(rows.size()));
    for (size_t r = 0; r < rows.size(); ++r) {
      const std::string rp = sp + ".corridor[" + std::to_string(r) + "]";
      if (!rows[r].is_array() || rows[r].size() != 4) fail(rp, "expected [a_x, a_y, a_z, b]");
      for (int c = 0; c < 3; ++c) s.corridor.A(r, c) = number(rows[r][c], rp);
      s.corridor.b(r) = number(rows[r][3], rp);
    }
    pb.segments.push_back(std::move(s));
  }
  const json& lim = field(j, "limits", path);
  for (const BallFamily& f : kBallFamilies)
    pb.limits.*f.limit = number(field(lim, f.limit_key, path + ".limits"), path + ".limits." + f.limit_key);
  if (j.contains("meta")) {
    if (!j["meta"].is_object()) fail(path + ".meta", "expected an object");
    pb.meta = j["meta"].dump();
  }
  try {
    validate(pb);
  } catch (const ProblemError& e) {
    throw JsonError(path + "." + e.what());
  }
  return pb;
}

json parse(const std::string& text, const std::string& what) {
  // The parser is iterative, but dump() (meta) recurses: bound the nesting while parsing.
  const json::parser_callback_t depth_guard = [&what](int depth, json::parse_event_t, json&) {
    if (depth > kMaxJsonDepth) throw JsonError(what + ": JSON nested deeper than " + std::to_string(kMaxJsonDepth) + " levels");
    return true;
  };
  try {
    return json::parse(text, depth_guard);
  } catch (const json::exception& e) {  // parse_error, and out_of_range for numbers like 1e999 (found by fuzzing)
    throw JsonError(what + ": invalid JSON (" + std::string(e.what()) + ")");
  }
}

/// True when some settings field lies under `prefix.` (so recursing into that object can match).
template <typename Map>
bool has_prefix(const Map& fields, const std::string& prefix) {
  auto it = fields.lower_bound(prefix + ".");
  return it != fields.end() && it->first.compare(0, prefix.size() + 1, prefix + ".") == 0;
}

// Settings fields, by dotted name: one table drives both reading and writing.
using Setter = std::function<void(CadmmSettings&, const json&, const std::string&)>;
using Getter = std::function<json(const CadmmSettings&)>;
struct SettingField {
  Getter get;
  Setter set;
};

template <typename T>
void read_value(T& out, const json& j, const std::string& path) {
  if constexpr (std::is_same_v<T, bool>) {
    if (!j.is_boolean()) fail(path, "expected true or false");
    out = j.get<bool>();
  } else if constexpr (std::is_integral_v<T>) {
    out = integer<T>(j, path);
  } else {
    out = number(j, path);
  }
}

template <typename T>
SettingField make_field(T CadmmSettings::*member) {
  return {[member](const CadmmSettings& s) { return json(s.*member); },
          [member](CadmmSettings& s, const json& j, const std::string& path) { read_value(s.*member, j, path); }};
}

template <typename Outer, typename T>
SettingField make_nested(Outer CadmmSettings::*outer, T Outer::*member) {
  return {[=](const CadmmSettings& s) { return json(s.*outer.*member); },
          [=](CadmmSettings& s, const json& j, const std::string& path) { read_value(s.*outer.*member, j, path); }};
}

const std::map<std::string, SettingField>& settings_fields() {
  static const std::map<std::string, SettingField> f = [] {
    std::map<std::string, SettingField> fields = {
        {"samples_per_segment", make_field(&CadmmSettings::samples_per_segment)},
        {"rho.consensus", make_nested(&CadmmSettings::rho, &Penalties::consensus)},
        {"rho.corridor", make_nested(&CadmmSettings::rho, &Penalties::corridor)},
        {"relaxation", make_field(&CadmmSettings::relaxation)},
        {"consensus_duration_exponent", make_field(&CadmmSettings::consensus_duration_exponent)},
        {"adaptive_rho", make_field(&CadmmSettings::adaptive_rho)},
        {"adaptive_rho_interval", make_field(&CadmmSettings::adaptive_rho_interval)},
        {"adaptive_rho_mu", make_field(&CadmmSettings::adaptive_rho_mu)},
        {"adaptive_rho_tau", make_field(&CadmmSettings::adaptive_rho_tau)},
        {"adaptive_rho_primal_scale", make_field(&CadmmSettings::adaptive_rho_primal_scale)},
        {"adaptive_rho_dual_abs", make_field(&CadmmSettings::adaptive_rho_dual_abs)},
        {"adaptive_rho_dual_rel", make_field(&CadmmSettings::adaptive_rho_dual_rel)},
        {"margin.corridor", make_nested(&CadmmSettings::margin, &ConstraintMargins::corridor)},
        {"max_iterations", make_field(&CadmmSettings::max_iterations)},
        {"time_limit", make_field(&CadmmSettings::time_limit)},
        {"check_interval", make_field(&CadmmSettings::check_interval)},
        {"time_scale", make_field(&CadmmSettings::time_scale)},
        {"num_threads", make_field(&CadmmSettings::num_threads)},
        {"parallel_grain", make_field(&CadmmSettings::parallel_grain)},
        {"history_length", make_field(&CadmmSettings::history_length)},
        {"divergence_threshold", make_field(&CadmmSettings::divergence_threshold)},
        {"dense_samples", make_field(&CadmmSettings::dense_samples)},
        {"feasibility.continuity", make_nested(&CadmmSettings::feasibility, &FeasibilityTolerances::continuity)},
        {"feasibility.corridor", make_nested(&CadmmSettings::feasibility, &FeasibilityTolerances::corridor)},
    };
    // stop.<name>: StoppingCriteria::for_each_field.
    const StoppingCriteria defaults;
    StoppingCriteria::for_each_field(defaults, [&](const char* name, const auto& field) {
      using T = std::decay_t<decltype(field)>;
      const std::string key = name;
      fields["stop." + key] = {
          [key](const CadmmSettings& s) {
            json out;
            StoppingCriteria::for_each_field(s.stop, [&](const char* n, const auto& v) {
              if (key == n) out = v;
            });
            return out;
          },
          [key](CadmmSettings& s, const json& j, const std::string& path) {
            StoppingCriteria::for_each_field(s.stop, [&](const char* n, auto& v) {
              if constexpr (std::is_same_v<std::decay_t<decltype(v)>, T>)
                if (key == n) read_value(v, j, path);
            });
          }};
    });
    for (const BallFamily& b : kBallFamilies) {  // rho.<name>, margin.<name>, feasibility.<name>_rel
      fields[std::string("rho.") + b.name] = make_nested(&CadmmSettings::rho, b.rho);
      fields[std::string("margin.") + b.name] = make_nested(&CadmmSettings::margin, b.margin);
      fields[std::string("feasibility.") + b.name + "_rel"] = make_nested(&CadmmSettings::feasibility, b.tolerance);
    }
    return fields;
  }();
  return f;
}

void read_settings(CadmmSettings& s, const json& j, const std::string& prefix) {
  if (!j.is_object()) fail(prefix.empty() ? "settings" : prefix, "expected an object");
  for (auto it = j.begin(); it != j.end(); ++it) {
    const std::string name = prefix.empty() ? it.key() : prefix + "." + it.key();
    if (it.value().is_object() && has_prefix(settings_fields(), name)) {
      read_settings(s, it.value(), name);
      continue;
    }
    // Anderson acceleration of the ADMM was removed (it never paid: docs/BENCHMARKS.md, "Long
    // chains"); files that record it off (earlier configs, policies' recorded settings) still load.
    if (name == "anderson_safeguard" || name == "anderson_regularization") continue;
    if (name == "anderson_memory") {
      if (integer<int>(it.value(), "settings." + name) != 0)
        fail("settings." + name, "removed: Anderson acceleration did not pay (more iterations at 2-3x the time); "
                                 "0 (off) is accepted");
      continue;
    }
    auto f = settings_fields().find(name);
    if (f == settings_fields().end()) {
      // Fields of the residual stopping test, which the certified one replaced: say what replaced them.
      static const std::map<std::string, std::string> moved = {
          {"eps_abs", "the stopping test is certified now (stop.gap_rel, feasibility.*); the old primal "
                      "tolerance only scales the adaptive rho: adaptive_rho_primal_scale"},
          {"eps_dual_abs", "renamed adaptive_rho_dual_abs (it only scales the adaptive rho now)"},
          {"eps_rel", "renamed adaptive_rho_dual_rel (it only scales the adaptive rho now)"},
          {"feasibility.velocity", "replaced by feasibility.velocity_rel (a fraction of v_max)"},
          {"feasibility.acceleration", "replaced by feasibility.acceleration_rel (a fraction of a_max)"},
          {"stop.refine_sweeps", "replaced by stop.refine_iterations (the refinement is an interior-point solve now)"}};
      const auto m = moved.find(name);
      fail("settings." + name, m != moved.end() ? "removed: " + m->second : "unknown field");
    }
    f->second.set(s, it.value(), "settings." + name);
  }
}

}  // namespace

std::string problem_to_json(const Problem& problem, int indent) { return problem_json(problem).dump(indent); }

Problem problem_from_json(const std::string& text) { return problem_from(parse(text, "problem"), "problem"); }

std::string problem_set_to_json(const std::vector<Problem>& problems, int indent) {
  json arr = json::array();
  for (const auto& p : problems) arr.push_back(problem_json(p));
  return json{{"format", kProblemSetFormat}, {"problems", arr}}.dump(indent);
}

std::vector<Problem> problem_set_from_json(const std::string& text) {
  const json j = parse(text, "problem set");
  const json& fmt = field(j, "format", "");
  if (!fmt.is_string() || fmt.get<std::string>() != kProblemSetFormat)
    fail("format", std::string("expected \"") + kProblemSetFormat + "\"");
  const json& arr = field(j, "problems", "");
  if (!arr.is_array()) fail("problems", "expected an array");
  if (arr.empty()) fail("problems", "the set is empty (at least one problem is required)");
  if (arr.size() > static_cast<std::size_t>(kMaxProblems))
    fail("problems", std::to_string(arr.size()) + " problems, more than the cap of " + std::to_string(kMaxProblems));
  std::vector<Problem> out;
  for (size_t i = 0; i < arr.size(); ++i) out.push_back(problem_from(arr[i], "problems[" + std::to_string(i) + "]"));
  return out;
}

std::vector<Problem> load_problem_set(const std::string& path) {
  return load_json_file(path, [](const std::string& text) { return problem_set_from_json(text); });
}

void save_problem_set(const std::string& path, const std::vector<Problem>& problems) {
  write_text_file(path, problem_set_to_json(problems));  // compact: sets run to megabytes
}

std::string trajectory_to_json(const Trajectory& traj, int indent) {
  json segs = json::array();
  for (const auto& p : traj.pieces()) {
    json coeffs = json::array();
    for (int d = 0; d < 3; ++d) {
      json axis = json::array();
      for (int k = 0; k < kNumCoeffs; ++k) axis.push_back(p.coeffs(k, d));
      coeffs.push_back(axis);
    }
    segs.push_back({{"duration", p.duration}, {"coeffs", coeffs}});
  }
  return json{{"format", kTrajectoryFormat},
              {"duration", traj.total_duration()},
              {"energy", traj.energy()},
              {"segments", segs}}
      .dump(indent);
}

Trajectory trajectory_from_json(const std::string& text) {
  const json j = parse(text, "trajectory");
  const json& fmt = field(j, "format", "");
  if (!fmt.is_string() || fmt.get<std::string>() != kTrajectoryFormat)
    fail("format", std::string("expected \"") + kTrajectoryFormat + "\"");
  const json& segs = field(j, "segments", "");
  if (!segs.is_array()) fail("segments", "expected an array");
  std::vector<TrajectoryPiece> pieces;
  for (size_t i = 0; i < segs.size(); ++i) {
    const std::string sp = "segments[" + std::to_string(i) + "]";
    TrajectoryPiece p;
    p.duration = number(field(segs[i], "duration", sp), sp + ".duration");
    if (!(p.duration > 0)) fail(sp + ".duration", "must be positive");
    const json& c = field(segs[i], "coeffs", sp);
    if (!c.is_array() || c.size() != 3) fail(sp + ".coeffs", "expected 3 axes of 6 coefficients");
    for (int d = 0; d < 3; ++d) {
      if (!c[d].is_array() || c[d].size() != kNumCoeffs) fail(sp + ".coeffs", "expected 3 axes of 6 coefficients");
      for (int k = 0; k < kNumCoeffs; ++k) p.coeffs(k, d) = number(c[d][k], sp + ".coeffs");
    }
    pieces.push_back(p);
  }
  return Trajectory(std::move(pieces));
}

std::string settings_to_json(const CadmmSettings& s, int indent) {
  json j = json::object();
  for (const auto& [name, f] : settings_fields()) {
    const auto dot = name.find('.');
    if (dot == std::string::npos) j[name] = f.get(s);
    else j[name.substr(0, dot)][name.substr(dot + 1)] = f.get(s);
  }
  return j.dump(indent);
}

CadmmSettings settings_from_json(const std::string& text) {
  CadmmSettings s;
  read_settings(s, parse(text, "settings"), "");
  try {
    s.validate();
  } catch (const std::invalid_argument& e) {
    throw JsonError(e.what());
  }
  return s;
}

CadmmSettings load_settings(const std::string& path) {
  return load_json_file(path, [](const std::string& text) { return settings_from_json(text); });
}

std::string read_text_file(const std::string& path, long long max_bytes) {
  std::error_code ec;
  if (std::filesystem::is_directory(path, ec)) throw std::invalid_argument(path + ": is a directory, expected a file");
  std::ifstream in(path, std::ios::binary);
  if (!in) throw std::invalid_argument(path + ": cannot open for reading");
  in.seekg(0, std::ios::end);
  const long long size = static_cast<long long>(in.tellg());
  if (size > max_bytes)
    throw std::invalid_argument(path + ": file is " + std::to_string(size) + " bytes, more than the cap of " +
                                std::to_string(max_bytes));
  in.seekg(0, std::ios::beg);
  std::string text(static_cast<std::size_t>(std::max(0LL, size)), '\0');
  in.read(text.data(), static_cast<std::streamsize>(text.size()));
  if (!in) throw std::invalid_argument(path + ": read failed");
  return text;
}

namespace {

[[noreturn]] void io_fail(const std::string& path, const std::string& what) {
  throw std::runtime_error(path + ": " + what + " (" + std::strerror(errno) + ")");
}

void fsync_path(const std::string& path, int flags, const std::string& what) {
  const int fd = ::open(path.c_str(), flags);
  if (fd < 0) io_fail(path, what);
  const int rc = ::fsync(fd);
  ::close(fd);
  if (rc != 0 && flags != O_RDONLY) io_fail(path, what);  // some file systems refuse fsync on directories
}

std::string parent_dir(const std::string& path) {
  const std::filesystem::path parent = std::filesystem::path(path).parent_path();
  return parent.empty() ? std::string(".") : parent.string();
}

/// Temporary name next to `path`, unique per process and call.
std::string temp_name(const std::string& path) {
  static std::atomic<unsigned> counter{0};
  return path + ".tmp." + std::to_string(::getpid()) + "." + std::to_string(counter++);
}

}  // namespace

void write_file_atomically(const std::string& path, const std::function<void(const std::string&)>& write) {
  const std::string tmp = temp_name(path);
  try {
    write(tmp);
    fsync_path(tmp, O_RDONLY, "cannot sync the temporary file");
    if (std::rename(tmp.c_str(), path.c_str()) != 0) io_fail(path, "cannot rename the temporary file onto it");
  } catch (...) {
    std::remove(tmp.c_str());
    throw;
  }
  fsync_path(parent_dir(path), O_RDONLY | O_DIRECTORY, "cannot sync the directory");
}

void write_text_file(const std::string& path, const std::string& text) {
  write_file_atomically(path, [&](const std::string& tmp) {
    const int fd = ::open(tmp.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0644);
    if (fd < 0) io_fail(path, "cannot open for writing");
    std::size_t done = 0;
    while (done < text.size()) {
      const ssize_t n = ::write(fd, text.data() + done, text.size() - done);
      if (n < 0 && errno == EINTR) continue;
      if (n <= 0) {
        const int err = errno;
        ::close(fd);
        errno = err;
        io_fail(path, "write failed");
      }
      done += static_cast<std::size_t>(n);
    }
    if (::fsync(fd) != 0 || ::close(fd) != 0) io_fail(path, "write failed");
  });
}

void check_writable_directory(const std::string& dir, const std::string& what) {
  std::error_code ec;
  std::filesystem::create_directories(dir, ec);
  if (ec) throw std::invalid_argument(what + " " + dir + ": cannot create directory (" + ec.message() + ")");
  if (!std::filesystem::is_directory(dir, ec)) throw std::invalid_argument(what + " " + dir + ": not a directory");
  const std::string probe = (std::filesystem::path(dir) / (".atrs_write_probe." + std::to_string(::getpid()))).string();
  const int fd = ::open(probe.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0644);
  if (fd < 0)
    throw std::invalid_argument(what + " " + dir + ": directory is not writable (" + std::strerror(errno) + ")");
  // 1 MiB really written (not a sparse hole): a full disk fails here, before any work.
  const std::string block(1 << 20, '\0');
  bool ok = true;
  std::size_t done = 0;
  while (ok && done < block.size()) {
    const ssize_t n = ::write(fd, block.data() + done, block.size() - done);
    if (n < 0 && errno == EINTR) continue;
    ok = n > 0;
    if (ok) done += static_cast<std::size_t>(n);
  }
  const int err = errno;
  ok = ok && ::fsync(fd) == 0;
  ::close(fd);
  std::remove(probe.c_str());
  if (!ok)
    throw std::invalid_argument(what + " " + dir + ": cannot write 1 MiB to the directory (" + std::strerror(err ? err : ENOSPC) +
                                "; disk full?)");
}

void check_writable_file(const std::string& file, const std::string& what) {
  std::error_code ec;
  if (std::filesystem::is_directory(file, ec)) throw std::invalid_argument(what + " " + file + ": is a directory");
  check_writable_directory(parent_dir(file), what);
}

}  // namespace atrs
