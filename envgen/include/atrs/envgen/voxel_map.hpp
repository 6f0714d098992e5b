#pragma once
// 3D voxel occupancy grid. Voxel (i, j, k) covers [origin + res*(i,j,k), origin + res*(i+1,j+1,k+1))
// and its centre is origin + res*(i + 0.5, j + 0.5, k + 0.5). Storage is x-fastest:
// index = i + nx * (j + ny * k).

#include <cstdint>
#include <string>
#include <vector>

#include <Eigen/Core>

namespace atrs::envgen {

/// Caps on every grid size a user can set (map size and resolution, point-cloud bounds and
/// resolution, inflation radii), checked before anything is allocated. A grid stores one byte per
/// voxel; a PlanningMap holds two grids of the raw map's size (inflated, clearance), a Replanner
/// the raw one as well.
constexpr long long kMaxVoxels = 400'000'000;
/// Largest inflation radius in voxels: the dilation keeps the ball's offsets in memory
/// (4/3 pi r^3 of them, about 8.8 million, 105 MB, at 128; `atrs generate` allows 5 m at 0.05 m,
/// 100 voxels).
constexpr int kMaxInflationVoxels = 128;

/// Throws std::invalid_argument "<field>: the grid would have N voxels (nx x ny x nz), more than
/// the cap of <cap>" if nx * ny * nz exceeds cap (the product is taken in floating point, so no
/// count overflows; an infinite count is over the cap), or "<field>: ..." if a count is NaN or
/// below 1.
void check_voxel_count(double nx, double ny, double nz, const std::string& field, long long cap = kMaxVoxels);
/// Throws std::invalid_argument naming `field` if radius (m) is not finite and >= 0, or is more
/// than kMaxInflationVoxels voxels of edge `resolution`.
void check_inflation_radius(double radius, double resolution, const std::string& field);

class VoxelMap {
 public:
  VoxelMap() = default;
  /// Empty map of nx * ny * nz voxels of edge `resolution` (m) with its min corner at `origin`.
  /// Throws std::invalid_argument above kMaxVoxels voxels.
  VoxelMap(const Eigen::Vector3d& origin, double resolution, int nx, int ny, int nz);

  int nx() const { return nx_; }
  int ny() const { return ny_; }
  int nz() const { return nz_; }
  long size() const { return static_cast<long>(nx_) * ny_ * nz_; }
  double resolution() const { return res_; }
  const Eigen::Vector3d& origin() const { return origin_; }
  Eigen::Vector3d extent() const { return res_ * Eigen::Vector3d(nx_, ny_, nz_); }
  Eigen::Vector3d upper() const { return origin_ + extent(); }

  long index(int i, int j, int k) const { return i + static_cast<long>(nx_) * (j + static_cast<long>(ny_) * k); }
  bool in_bounds(int i, int j, int k) const { return i >= 0 && j >= 0 && k >= 0 && i < nx_ && j < ny_ && k < nz_; }
  bool contains(const Eigen::Vector3d& p) const;
  /// Voxel containing p (may be out of bounds; check with in_bounds). A point far outside the
  /// grid, or a NaN coordinate, gives an out-of-bounds voxel.
  Eigen::Vector3i voxel_of(const Eigen::Vector3d& p) const;
  Eigen::Vector3d center(int i, int j, int k) const;
  Eigen::Vector3d center(long idx) const;

  bool occupied(int i, int j, int k) const { return cells_[index(i, j, k)] != 0; }
  bool occupied(long idx) const { return cells_[idx] != 0; }
  /// Out-of-bounds points count as occupied (the workspace boundary is a wall).
  bool occupied_at(const Eigen::Vector3d& p) const;
  void set(int i, int j, int k, bool occ) { cells_[index(i, j, k)] = occ ? 1 : 0; }
  void set(long idx, bool occ) { cells_[idx] = occ ? 1 : 0; }
  const std::vector<std::uint8_t>& cells() const { return cells_; }
  std::vector<std::uint8_t>& cells() { return cells_; }

  long count_occupied() const;
  double density() const { return size() ? static_cast<double>(count_occupied()) / size() : 0.0; }

  /// Dilation by a ball of `radius` (m): a voxel becomes occupied if any occupied voxel centre
  /// lies within radius of its centre. Parallel over z-slices (OpenMP). Throws
  /// std::invalid_argument ("radius: ...") above kMaxInflationVoxels voxels.
  VoxelMap inflated(double radius) const;
  /// The same dilation, written into `out` (a map of the same grid) for the voxels of the index
  /// box [lo, hi] only (clamped to the grid): out there becomes exactly what inflated(radius)
  /// would hold. For local map updates.
  void inflate_region(double radius, const Eigen::Vector3i& lo, const Eigen::Vector3i& hi, VoxelMap& out) const;

  /// True if the straight segment a-b stays in free voxels (sampled every resolution/4).
  bool segment_free(const Eigen::Vector3d& a, const Eigen::Vector3d& b) const;

  /// Binary little-endian PLY point cloud of the occupied voxel centres (float x, y, z), with
  /// `comment atrs ... resolution R` and `comment atrs bounds x0 y0 z0 x1 y1 z1` (point_cloud.hpp).
  void write_ply(const std::string& path) const;

 private:
  Eigen::Vector3d origin_ = Eigen::Vector3d::Zero();
  double res_ = 0.25;
  int nx_ = 0, ny_ = 0, nz_ = 0;
  std::vector<std::uint8_t> cells_;
};

}  // namespace atrs::envgen
