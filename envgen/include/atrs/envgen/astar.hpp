#pragma once
// Front end: 26-connected weighted A* on an (inflated) voxel map, line-of-sight path shortening,
// and splitting into pieces no longer than a given length.

#include <vector>

#include "atrs/envgen/voxel_map.hpp"

namespace atrs::envgen {

struct AStarSettings {
  double heuristic_weight = 1.5;  ///< f = g + w h, w >= 1 (w = 1: optimal; larger: faster, w-suboptimal)
  double search_margin = 15.0;    ///< first search inside the start/goal bounding box grown by this (m);
                                  ///< the whole map is searched if that fails
  long max_expansions = 30000000; ///< give up after this many node expansions
  double max_length = 0.0;        ///< prune nodes whose g + h exceeds this (m); 0 = no bound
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

double path_length(const std::vector<Eigen::Vector3d>& path);

}  // namespace atrs::envgen
