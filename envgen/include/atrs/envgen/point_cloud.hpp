#pragma once
// Planning on the user's own map: a point cloud (PLY) voxelized into an occupancy grid.
//
// PLY as users have it: `format ascii 1.0`, `binary_little_endian 1.0` or `binary_big_endian 1.0`
// (what `atrs generate --map-out` writes, and what PCL and Open3D export). The `vertex` element
// must have float or double properties x, y and z; its other properties (normals, colours,
// intensity, of any PLY scalar type) and any other element after it (faces, edges) are skipped.
// List properties are allowed on elements other than `vertex`, in ASCII files only.
//
// Voxelization: a voxel is occupied when a point lies in it. The grid's bounds are, in order of
// precedence: the caller's; the `comment atrs bounds x0 y0 z0 x1 y1 z1` line that `--map-out`
// writes (so a generated map comes back voxel for voxel); or the points' bounding box grown by
// half a voxel and snapped outward to the resolution, united with the optional points to keep
// inside (start and goal). Outside the grid counts as occupied (VoxelMap::occupied_at).

#include <optional>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "atrs/envgen/voxel_map.hpp"

namespace atrs::envgen {

/// Axis-aligned box [lo, hi].
struct Bounds {
  Eigen::Vector3d lo = Eigen::Vector3d::Zero(), hi = Eigen::Vector3d::Zero();
};

struct PointCloud {
  std::vector<Eigen::Vector3d> points;
  std::optional<Bounds> bounds;       ///< from a `comment atrs bounds ...` header line, if any
  std::optional<double> resolution;   ///< from `comment atrs ... resolution R`, if any
};

/// Reads the vertices of a PLY file. Throws std::invalid_argument naming the file and what is
/// wrong: not a PLY file, an unsupported format or property type, no vertex element or no x/y/z,
/// a truncated body, a non-finite coordinate (naming the vertex), or no points at all.
PointCloud read_ply(const std::string& path);

/// Voxel edges voxelize() accepts (m).
constexpr double kMinResolution = 0.01, kMaxResolution = 10.0;

/// Throws std::invalid_argument "<field>: must be in [0.01, 10] m (got ...)" outside that range.
void check_resolution(double resolution, const std::string& field);
/// The voxel counts of the grid voxelize() builds over `b` at `resolution` (a valid one). Throws
/// std::invalid_argument naming `field` before anything is allocated if the bounds are not finite
/// with lo < hi, or the grid has more than min(max_voxels, kMaxVoxels) voxels.
Eigen::Vector3i check_grid(const Bounds& b, double resolution, const std::string& field,
                           long long max_voxels = kMaxVoxels);

struct VoxelizeSettings {
  double resolution = 0.25;              ///< voxel edge (m), in [kMinResolution, kMaxResolution]
  std::optional<Bounds> bounds;          ///< grid bounds; default: see the header
  std::vector<Eigen::Vector3d> keep_inside;  ///< points the default bounds must contain (start, goal)
  long long max_voxels = kMaxVoxels;     ///< refused above this or kMaxVoxels (memory: one byte per voxel)
};

/// Occupancy grid of the cloud. Points outside explicit bounds are ignored. Throws
/// std::invalid_argument naming the setting (resolution, bounds) before allocating: the grid of
/// the bounds (given, or from the file) or of the cloud's extent is held to the voxel cap
/// (check_voxel_count).
VoxelMap voxelize(const PointCloud& cloud, const VoxelizeSettings& settings = {});

/// What load_cloud_map reads: a PLY file, voxelized at `resolution` (0: the file's `atrs`
/// comment, else 0.25), within `bounds` (default: as voxelize), for a map to be inflated by
/// robot_radius and by robot_radius + clearance (m).
struct CloudMapRequest {
  std::string path;
  double resolution = 0.0;
  std::optional<Bounds> bounds;
  std::vector<Eigen::Vector3d> keep_inside;  ///< points the default bounds must contain
  double robot_radius = 0.3, clearance = 0.5;
};
/// The names errors give the request's fields: a CLI's options or a binding's arguments.
struct CloudMapFields {
  std::string resolution = "resolution", bounds = "bounds", robot_radius = "robot_radius", clearance = "clearance";
};
struct CloudMap {
  VoxelMap raw;             ///< the occupancy grid, not inflated
  std::size_t points = 0;   ///< the cloud's point count
};
/// read_ply + voxelize with every size checked before anything large is allocated: the given
/// resolution and bounds against the ranges and the voxel cap (before the file is read), then the
/// resolution used (the file's: "<path>: resolution"), the bounds at it, both inflation radii
/// against the inflation cap; what voxelize still refuses is the file's (the message is prefixed
/// with the path). Throws std::invalid_argument naming the field (CloudMapFields).
CloudMap load_cloud_map(const CloudMapRequest& request, const CloudMapFields& fields = {});

}  // namespace atrs::envgen
