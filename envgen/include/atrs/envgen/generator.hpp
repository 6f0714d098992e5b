#pragma once
// ProblemGenerator: map -> inflated map -> random start/goal in free space -> A* -> line-of-sight
// shortening and short pieces merged (shortened_pieces, shared with the Planner) -> pieces of at
// most max_piece_length -> one corridor per piece -> initial durations, floored (DurationFloor)
// -> atrs::Problem. A* and the shortening run on a map inflated by an extra path_clearance where
// they can (paths that hug obstacles give thin corridors and many short pieces); corridors are
// always built on the map inflated by robot_radius only. Instance i of a generator is a pure
// function of (settings, i), so a set is reproducible and independent of the thread count.

#include <atomic>
#include <cstdint>
#include <functional>
#include <optional>
#include <string>
#include <vector>

#include "atrs/envgen/astar.hpp"
#include "atrs/envgen/corridor.hpp"
#include "atrs/envgen/front_end.hpp"
#include "atrs/envgen/maps.hpp"
#include "atrs/solver/problem.hpp"

namespace atrs::envgen {

/// Path length classes of the paper: short L <= 50 m, medium 50 < L <= 150 m, long L > 150 m.
enum class LengthClass { short_, medium, long_ };
const char* to_string(LengthClass c);
/// Accepts "short", "medium", "long"; throws std::invalid_argument otherwise.
LengthClass length_class_from_string(const std::string& s);
LengthClass classify_length(double length_m);


struct GeneratorSettings {
  MapSettings map;
  double robot_radius = 0.3;        ///< obstacle inflation (m), >= 0
  double path_clearance = 0.5;      ///< start and goal are drawn, and A* and the shortening first run, on the
                                    ///< map inflated by this much more (m); fallback: the plain inflated map
  LengthClass length = LengthClass::short_;
  /// Pieces, initial durations (rest to rest), limits written into every problem, A* and
  /// corridors: the planner's front end (front_end.hpp). Meta "short_pieces" counts the pieces
  /// shorter than front_end.min_piece_length that merge_short_pieces could not lengthen.
  FrontEndSettings front_end;
  double min_start_goal_distance = 10.0;  ///< short class: straight-line start-goal distance lower bound (m);
                                          ///< medium and long draw from 45-135 m and >= 140 m
  double z_min = 0.6;               ///< start/goal height range (m)
  double z_max = 4.4;
  int max_attempts = 400;           ///< start/goal draws per instance before giving up, >= 1

  /// Throws std::invalid_argument naming the bad field.
  void validate() const;
};

struct StageTimes {
  double map = 0, astar = 0, corridor = 0;  ///< s (summed over instances and threads for astar/corridor)
};

struct GeneratedInstance {
  Problem problem;
  std::vector<Eigen::Vector3d> astar_path;  ///< raw A* path (start, voxel centres, goal)
  double length = 0;                        ///< shortened path length (m)
  int attempts = 0;
  double astar_time = 0, corridor_time = 0;  ///< s
};

class ProblemGenerator {
 public:
  /// Builds and inflates the map (the expensive part; timed in map_time()).
  explicit ProblemGenerator(GeneratorSettings settings, std::uint64_t instance_seed = 1);

  const GeneratorSettings& settings() const { return settings_; }
  const VoxelMap& map() const { return map_; }
  const VoxelMap& inflated_map() const { return inflated_; }
  const VoxelMap& clearance_map() const { return clearance_; }
  double map_time() const { return map_time_; }

  /// Instance `index` (thread-safe). Empty if no start/goal pair of the requested class was
  /// found within max_attempts.
  std::optional<GeneratedInstance> generate(std::uint64_t index) const;

  /// A route of about `length` metres: the first of instances 0..draws-1 whose path is within 5 %
  /// of it, else the closest within 15 % (`*index`: its index); empty if none is.
  std::optional<GeneratedInstance> instance_near_length(double length, int draws = 40,
                                                        std::uint64_t* index = nullptr) const;

  /// Instances 0..count-1 in parallel (OpenMP). `progress(done, count)` is called from one
  /// thread at a time; if `cancel` becomes true, remaining instances are skipped. Instances that
  /// could not be generated are left out (their count is in *failures).
  std::vector<GeneratedInstance> generate_set(int count, const std::function<void(int, int)>& progress = {},
                                              const std::atomic<bool>* cancel = nullptr, int* failures = nullptr,
                                              StageTimes* times = nullptr) const;

  /// A distributed run's share of generate_set(count): instances i < count with
  /// i % shard_count == shard_rank, in index order (slot k is instance shard_rank + k * shard_count;
  /// empty when it could not be generated or was skipped by `cancel`). Parallel as generate_set;
  /// `progress(done, share)` counts this share only.
  std::vector<std::optional<GeneratedInstance>> generate_shard(int count, int shard_rank, int shard_count,
                                                               const std::function<void(int, int)>& progress = {},
                                                               const std::atomic<bool>* cancel = nullptr) const;

 private:
  GeneratorSettings settings_;
  std::uint64_t instance_seed_;
  VoxelMap map_, inflated_, clearance_;
  double map_time_ = 0;
};

}  // namespace atrs::envgen
