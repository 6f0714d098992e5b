#pragma once
// Front end: 26-connected weighted A* on an (inflated) voxel map, line-of-sight path shortening,
// removal of short pieces, and splitting into pieces no longer than a given length. The
// ProblemGenerator and the Planner share this path (front_end_pieces), so generated instances and
// planned ones have the same piece-length guarantees.

#include <string>
#include <vector>

#include "atrs/envgen/voxel_map.hpp"

namespace atrs::envgen {

struct AStarSettings {
  double heuristic_weight = 1.5;  ///< f = g + w h, w >= 1 (w = 1: optimal; larger: faster, w-suboptimal)
  double search_margin = 15.0;    ///< first search inside the start/goal bounding box grown by this (m);
                                  ///< the whole map is searched if that fails (and whole_map_fallback)
  bool whole_map_fallback = true; ///< search the whole map when the box holds no path
  long max_expansions = 30000000; ///< give up after this many node expansions
  double max_length = 0.0;        ///< prune nodes whose g + h exceeds this (m); 0 = no bound
  /// The first search box also covers [cover_lo, cover_hi] (m) before the margin is added; empty
  /// (the default) when any cover_lo > cover_hi. For a region known to hold a path, e.g. the part of
  /// a global route between start and goal (atrs::Replanner): without it, a winding route leaves
  /// the start/goal box and the whole map is searched (~0.4 s on a 200 m maze).
  Eigen::Vector3d cover_lo = Eigen::Vector3d::Constant(1.0), cover_hi = Eigen::Vector3d::Constant(-1.0);
};

struct AStarResult {
  bool found = false;
  std::vector<Eigen::Vector3d> path;  ///< start, voxel centres, goal
  long expansions = 0;
};

/// Shortest 26-connected path between the voxels of start and goal (both must be free).
AStarResult astar(const VoxelMap& map, const Eigen::Vector3d& start, const Eigen::Vector3d& goal,
                  const AStarSettings& settings = {});

/// Greedy line-of-sight shortening: from each kept point jump to the farthest later point that
/// is visible (VoxelMap::segment_free). Keeps the first and last point.
std::vector<Eigen::Vector3d> shorten_path(const VoxelMap& map, const std::vector<Eigen::Vector3d>& path);

/// Splits every piece longer than max_length into equal parts no longer than max_length.
std::vector<Eigen::Vector3d> split_long_pieces(const std::vector<Eigen::Vector3d>& path, double max_length);

/// Removes pieces shorter than min_length wherever every new piece stays free on `map`: line-of-
/// sight shortening leaves 0.2-0.5 m pieces between voxel corners, and a short piece becomes a
/// short, stiff segment (its jerk Hessian grows like T^-5). For each short piece, in this order
/// of preference, the first move that `map` allows is made:
///   1. drop one of its interior end points (its neighbours see each other);
///   2. replace both its end points, if interior, by one point: the meeting point of the two
///      neighbouring pieces' lines, or a point on or near the short piece;
///   3. slide an interior end point along its other piece until the short piece is min_length
///      long, leaving that other piece at least min_length long.
/// Every move removes a vertex or a short piece, so the loop ends. The first and last points never
/// move. A short piece with no allowed move stays (count_short_pieces says how many).
std::vector<Eigen::Vector3d> merge_short_pieces(const VoxelMap& map, std::vector<Eigen::Vector3d> path,
                                                double min_length);

/// Number of pieces shorter than min_length.
int count_short_pieces(const std::vector<Eigen::Vector3d>& path, double min_length);

/// The front end after A*: shorten on `planning`, merge short pieces on `planning` and then on
/// `fallback` (a less inflated map: more moves are allowed there, with thinner corridors),
/// without splitting long pieces (split_long_pieces does that after any end-point fix-up).
std::vector<Eigen::Vector3d> shortened_pieces(const VoxelMap& planning, const VoxelMap& fallback,
                                              const std::vector<Eigen::Vector3d>& astar_path, double min_length);

/// Lower bounds on initial durations: T_i >= min_duration and T_i >= neighbour_ratio T_j for the
/// neighbouring segments j = i -/+ 1 (their durations before the floor). A segment much shorter in
/// time than its neighbours is much stiffer (jerk Hessian ~ T^-5) and slows the whole chain's
/// consensus; a piece that stays short after merge_short_pieces gets a slower pass instead.
struct DurationFloor {
  double min_duration = 0.05;    ///< s, > 0
  double neighbour_ratio = 0.3;  ///< in [0, 1]; 0 turns the neighbour bound off
  /// Throws std::invalid_argument naming `prefix`.field.
  void validate(const std::string& prefix) const;
};
void apply_duration_floor(std::vector<double>& durations, const DurationFloor& floor);

double path_length(const std::vector<Eigen::Vector3d>& path);

}  // namespace atrs::envgen
