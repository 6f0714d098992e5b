#include "atrs/envgen/generator.hpp"

#include <chrono>
#include <algorithm>
#include <cmath>
#include <mutex>
#include <stdexcept>
#include <string>

#include <nlohmann/json.hpp>

#include "atrs/solver/random.hpp"

namespace atrs::envgen {

namespace {

using Clock = std::chrono::steady_clock;
double since(Clock::time_point t0) { return std::chrono::duration<double>(Clock::now() - t0).count(); }

// Seed of (instance seed, index, attempt): reproducible on any machine and thread count.
std::uint64_t mix(std::uint64_t a, std::uint64_t b) { return splitmix64_mix(splitmix64_mix(a) ^ (b + 0x9e3779b97f4a7c15ULL)); }

// Stored numbers are rounded to 1e-6 (m, s): problem files shrink to about half, and the safety
// of a corridor is kept because its offsets are rounded *down* and the normals move by at most
// 1e-6 per component, i.e. a plane moves by < 1e-6 |p|_1 < 1e-3 m = plane_clearance inside a
// 200 m x 200 m workspace.
double round6(double x) { return std::round(x * 1e6) / 1e6; }

void round_for_storage(Problem& pb) {
  for (auto& k : pb.knots) k = k.unaryExpr(&round6);
  pb.start.p = pb.knots.front();
  pb.goal.p = pb.knots.back();
  for (auto& seg : pb.segments) {
    seg.duration = round6(seg.duration);
    seg.corridor.A = seg.corridor.A.unaryExpr(&round6);
    seg.corridor.b = seg.corridor.b.unaryExpr([](double x) { return std::floor(x * 1e6) / 1e6; });
  }
}

}  // namespace

const char* to_string(LengthClass c) {
  switch (c) {
    case LengthClass::short_: return "short";
    case LengthClass::medium: return "medium";
    case LengthClass::long_: return "long";
  }
  return "?";
}

LengthClass length_class_from_string(const std::string& s) {
  if (s == "short") return LengthClass::short_;
  if (s == "medium") return LengthClass::medium;
  if (s == "long") return LengthClass::long_;
  throw std::invalid_argument("length class '" + s + "': expected short, medium or long");
}

LengthClass classify_length(double L) {
  return L <= 50.0 ? LengthClass::short_ : (L <= 150.0 ? LengthClass::medium : LengthClass::long_);
}

void GeneratorSettings::validate() const {
  map.validate();
  auto bad = [](const char* f, const char* why) { throw std::invalid_argument(std::string("generator.") + f + ": " + why); };
  if (!(robot_radius >= 0 && std::isfinite(robot_radius))) bad("robot_radius", "must be finite and >= 0");
  if (!(path_clearance >= 0 && std::isfinite(path_clearance))) bad("path_clearance", "must be finite and >= 0");
  front_end.validate("generator");
  if (!(z_min < z_max) || z_min < 0 || z_max > map.size.z()) bad("z_min", "need 0 <= z_min < z_max <= map height");
  if (max_attempts < 1) bad("max_attempts", "must be >= 1");
}

ProblemGenerator::ProblemGenerator(GeneratorSettings settings, std::uint64_t instance_seed)
    : settings_(std::move(settings)), instance_seed_(instance_seed) {
  settings_.validate();
  const auto t0 = Clock::now();
  map_ = make_map(settings_.map);
  inflated_ = map_.inflated(settings_.robot_radius);
  clearance_ = inflated_.inflated(settings_.path_clearance);
  map_time_ = since(t0);
}

std::optional<GeneratedInstance> ProblemGenerator::instance_near_length(double length, int draws,
                                                                       std::uint64_t* index) const {
  std::optional<GeneratedInstance> best;
  std::uint64_t best_index = 0;
  for (std::uint64_t i = 0; i < static_cast<std::uint64_t>(std::max(draws, 0)); ++i) {
    auto cand = generate(i);
    if (!cand) continue;
    const double err = std::abs(cand->length - length);
    if (err <= 0.15 * length && (!best || err < std::abs(best->length - length))) {
      best = std::move(cand);
      best_index = i;
    }
    if (best && std::abs(best->length - length) <= 0.05 * length) break;
  }
  if (index) *index = best_index;
  return best;
}

std::optional<GeneratedInstance> ProblemGenerator::generate(std::uint64_t index) const {
  const GeneratorSettings& st = settings_;
  const Eigen::Vector3d size = st.map.size;
  // Straight-line distance range that makes the requested path length class likely.
  double dmin = st.min_start_goal_distance, dmax = 45.0;
  if (st.length == LengthClass::medium) dmin = 45.0, dmax = 135.0;
  if (st.length == LengthClass::long_) dmin = 140.0, dmax = std::hypot(size.x(), size.y());
  GeneratedInstance out;
  for (int attempt = 0; attempt < st.max_attempts; ++attempt) {
    out.attempts = attempt + 1;
    SplitMix64 rng(mix(mix(instance_seed_, index), static_cast<std::uint64_t>(attempt)));
    const double margin = 1.0;
    const Eigen::Vector3d start(rng.uniform(margin, size.x() - margin), rng.uniform(margin, size.y() - margin),
                                rng.uniform(st.z_min, st.z_max));
    const double dist = rng.uniform(dmin, dmax), heading = rng.uniform(-M_PI, M_PI);
    const Eigen::Vector3d goal = start + Eigen::Vector3d(dist * std::cos(heading), dist * std::sin(heading), 0.0) +
                                 Eigen::Vector3d(0, 0, rng.uniform(st.z_min, st.z_max) - start.z());
    if ((goal.head<2>().array() < margin).any() || goal.x() > size.x() - margin || goal.y() > size.y() - margin)
      continue;
    // Start and goal keep the path clearance too, so every knot has room around it.
    if (clearance_.occupied_at(start) || clearance_.occupied_at(goal)) continue;
    const auto t0 = Clock::now();
    // A path much longer than the class allows cannot shorten into it: bound the search.
    AStarSettings as = st.front_end.astar;
    if (st.length != LengthClass::long_ && as.max_length <= 0)
      as.max_length = 1.15 * (st.length == LengthClass::short_ ? 50.0 : 150.0);
    AStarResult path = astar(clearance_, start, goal, as);
    const VoxelMap& planning = path.found ? clearance_ : inflated_;
    if (!path.found) path = astar(inflated_, start, goal, as);
    out.astar_time += since(t0);
    if (!path.found) continue;
    const std::vector<Eigen::Vector3d> shortened = shortened_pieces(planning, inflated_, path.path, st.front_end.min_piece_length);
    const double L = path_length(shortened);
    if (classify_length(L) != st.length) continue;
    const std::vector<Eigen::Vector3d> knots = split_long_pieces(shortened, st.front_end.max_piece_length);
    const auto t1 = Clock::now();
    State rest_start, rest_goal;
    rest_start.p = knots.front();
    rest_goal.p = knots.back();
    Problem pb;
    bool ok = true;
    try {
      pb = problem_through(knots, rest_start, rest_goal, inflated_, st.front_end);
    } catch (const std::runtime_error&) {
      ok = false;
    }
    out.corridor_time += since(t1);
    if (!ok) continue;
    // Round as stored, then require both knots of every piece inside its (rounded) corridor.
    round_for_storage(pb);
    for (size_t i = 0; i + 1 < knots.size() && ok; ++i)
      ok = pb.segments[i].corridor.contains(pb.knots[i], 0.0) && pb.segments[i].corridor.contains(pb.knots[i + 1], 0.0);
    if (!ok) continue;
    const nlohmann::json meta = {
        {"map",
         {{"kind", to_string(st.map.kind)},
          {"seed", st.map.seed},
          {"density", st.map.kind == MapKind::perlin ? nlohmann::json(st.map.density) : nlohmann::json(map_.density())},
          {"resolution", st.map.resolution},
          {"size", {size.x(), size.y(), size.z()}},
          {"robot_radius", st.robot_radius}}},
        {"instance", {{"seed", instance_seed_}, {"index", index}, {"attempts", out.attempts}}},
        {"length_m", L},
        {"short_pieces", count_short_pieces(knots, st.front_end.min_piece_length)},
        {"length_class", to_string(classify_length(L))}};
    pb.meta = meta.dump();
    validate(pb);
    out.problem = std::move(pb);
    out.astar_path = path.path;
    out.length = L;
    return out;
  }
  return std::nullopt;
}

std::vector<std::optional<GeneratedInstance>> ProblemGenerator::generate_shard(
    int count, int shard_rank, int shard_count, const std::function<void(int, int)>& progress,
    const std::atomic<bool>* cancel) const {
  if (shard_count < 1 || shard_rank < 0 || shard_rank >= shard_count)
    throw std::invalid_argument("generate_shard: shard " + std::to_string(shard_rank) + " of " +
                                std::to_string(shard_count) + " does not exist");
  const int share = count > shard_rank ? (count - shard_rank + shard_count - 1) / shard_count : 0;
  std::vector<std::optional<GeneratedInstance>> slots(static_cast<size_t>(share));
  std::mutex mu;
  int done = 0;
#pragma omp parallel for schedule(dynamic, 1)
  for (int k = 0; k < share; ++k) {
    if (cancel && cancel->load()) continue;
    slots[k] = generate(static_cast<std::uint64_t>(shard_rank) + static_cast<std::uint64_t>(k) * shard_count);
    std::lock_guard<std::mutex> lock(mu);
    ++done;
    if (progress) progress(done, share);
  }
  return slots;
}

std::vector<GeneratedInstance> ProblemGenerator::generate_set(int count, const std::function<void(int, int)>& progress,
                                                              const std::atomic<bool>* cancel, int* failures,
                                                              StageTimes* times) const {
  auto slots = generate_shard(std::max(0, count), 0, 1, progress, cancel);
  std::vector<GeneratedInstance> out;
  int failed = 0;
  if (times) times->map = map_time_;
  for (auto& s : slots) {
    if (!s) {
      ++failed;
      continue;
    }
    if (times) {
      times->astar += s->astar_time;
      times->corridor += s->corridor_time;
    }
    out.push_back(std::move(*s));
  }
  if (failures) *failures = failed;
  return out;
}

}  // namespace atrs::envgen
