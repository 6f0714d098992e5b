#pragma once
// The paper's three environments as voxel maps. A map is fully determined by its MapSettings
// (kind, parameters, seed): the same settings give the same cells on any machine.
//   perlin (Map A): 3D Perlin noise (libnoise), thresholded at the quantile that makes the
//                   occupied fraction equal `density` (spatially correlated obstacle clusters).
//   forest (Map B): `forest_cubes` axis-aligned cubes with random centres and edge lengths.
//   maze   (Map C): `maze_cells` irregular polygonal cells (Voronoi cells of random seeds,
//                   extruded over the full height) separated by walls; every pair of cells that
//                   is adjacent in a random spanning tree (plus a few extra pairs) gets a narrow
//                   opening in its shared wall, so every cell is reachable.

#include <cstdint>
#include <string>

#include "atrs/envgen/voxel_map.hpp"

namespace atrs::envgen {

/// Caps on the counts of MapSettings (the grid itself is held to kMaxVoxels, voxel_map.hpp).
/// The maze seeds cost O(maze_cells^2).
constexpr int kMaxForestCubes = 1'000'000;
constexpr int kMaxMazeCells = 10'000;

enum class MapKind { perlin, forest, maze };
const char* to_string(MapKind k);
/// Throws std::invalid_argument naming the accepted values.
MapKind map_kind_from_string(const std::string& s);

struct MapSettings {
  MapKind kind = MapKind::perlin;
  std::uint64_t seed = 1;           ///< fixes the map completely
  Eigen::Vector3d size{200, 200, 5};  ///< workspace extent (m); origin at (0, 0, 0); at most kMaxVoxels voxels
  double resolution = 0.25;         ///< voxel edge (m), in [0.05, 1]
  // perlin
  double density = 0.2;             ///< occupied fraction of the raw (uninflated) map, in [0, 0.9]
  double perlin_frequency = 0.12;   ///< base frequency of the noise (1/m)
  int perlin_octaves = 3;           ///< octaves of the noise, >= 1
  // forest
  int forest_cubes = 2500;          ///< number of cubes, in [0, kMaxForestCubes]
  double forest_cube_min = 0.8;     ///< min cube edge (m)
  double forest_cube_max = 2.4;     ///< max cube edge (m)
  // maze
  int maze_cells = 120;             ///< number of Voronoi cells, in [2, kMaxMazeCells]
  double maze_wall_thickness = 0.5; ///< wall thickness (m)
  double maze_opening_width = 1.6;  ///< width of an opening in a shared wall (m)
  double maze_extra_openings = 0.3; ///< extra openings as a fraction of the spanning-tree edges

  /// Throws std::invalid_argument naming the bad field.
  void validate() const;
};

/// Builds the raw (uninflated) map. Parallel (OpenMP) where it matters.
VoxelMap make_map(const MapSettings& settings);

}  // namespace atrs::envgen
