#include "atrs/envgen/voxel_map.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <sstream>
#include <stdexcept>
#include <string>

namespace atrs::envgen {

namespace {

std::string num(double v) {
  std::ostringstream s;
  s << v;
  return s.str();
}

/// A voxel count as an integer (in scientific notation when it is astronomically large).
std::string count(double v) { return v < 1e15 ? std::to_string(static_cast<long long>(v)) : num(v); }

}  // namespace

void check_voxel_count(double nx, double ny, double nz, const std::string& field, long long cap) {
  for (double c : {nx, ny, nz})
    if (!(c >= 1))  // NaN included; an infinite count is over the cap below
      throw std::invalid_argument(field + ": every axis needs a voxel count >= 1 (got " + num(nx) + " x " + num(ny) +
                                  " x " + num(nz) + ")");
  const double total = nx * ny * nz;
  if (total > static_cast<double>(cap))
    throw std::invalid_argument(field + ": the grid would have " + count(total) + " voxels (" + count(nx) + " x " +
                                count(ny) + " x " + count(nz) + "), more than the cap of " + std::to_string(cap) +
                                " (coarser resolution or smaller bounds)");
}

void check_inflation_radius(double radius, double resolution, const std::string& field) {
  if (!(std::isfinite(radius) && radius >= 0)) throw std::invalid_argument(field + ": must be finite and >= 0");
  if (!(resolution > 0) || radius / resolution > kMaxInflationVoxels)
    throw std::invalid_argument(field + ": " + num(radius) + " m is " + count(std::floor(radius / resolution)) +
                                " voxels of edge " + num(resolution) + " m, more than the cap of " +
                                std::to_string(kMaxInflationVoxels) + " voxels");
}

VoxelMap::VoxelMap(const Eigen::Vector3d& origin, double resolution, int nx, int ny, int nz)
    : origin_(origin), res_(resolution), nx_(nx), ny_(ny), nz_(nz) {
  if (!(resolution > 0) || nx <= 0 || ny <= 0 || nz <= 0)
    throw std::invalid_argument("VoxelMap: resolution and sizes must be positive");
  check_voxel_count(nx, ny, nz, "VoxelMap");
  cells_.assign(static_cast<size_t>(size()), 0);
}

bool VoxelMap::contains(const Eigen::Vector3d& p) const {
  const Eigen::Vector3d u = upper();
  return (p.array() >= origin_.array()).all() && (p.array() < u.array()).all();
}

namespace {

/// floor(g) as a voxel index, exact within 10^9 voxels of the grid (beyond any axis length the
/// voxel cap allows); farther away, or NaN, it is clamped to -10^9 or 10^9: out of bounds too,
/// with room for neighbour offsets, and without an out-of-range conversion.
int cell_index(double g) {
  const double f = std::floor(g);
  if (!(f >= -1e9)) return -1'000'000'000;
  return f > 1e9 ? 1'000'000'000 : static_cast<int>(f);
}

}  // namespace

Eigen::Vector3i VoxelMap::voxel_of(const Eigen::Vector3d& p) const {
  const Eigen::Vector3d g = (p - origin_) / res_;
  return Eigen::Vector3i(cell_index(g.x()), cell_index(g.y()), cell_index(g.z()));
}

Eigen::Vector3d VoxelMap::center(int i, int j, int k) const {
  return origin_ + res_ * Eigen::Vector3d(i + 0.5, j + 0.5, k + 0.5);
}

Eigen::Vector3d VoxelMap::center(long idx) const {
  const int i = static_cast<int>(idx % nx_);
  const int j = static_cast<int>((idx / nx_) % ny_);
  const int k = static_cast<int>(idx / (static_cast<long>(nx_) * ny_));
  return center(i, j, k);
}

bool VoxelMap::occupied_at(const Eigen::Vector3d& p) const {
  const Eigen::Vector3i v = voxel_of(p);
  return !in_bounds(v.x(), v.y(), v.z()) || occupied(v.x(), v.y(), v.z());
}

long VoxelMap::count_occupied() const {
  long n = 0;
  for (std::uint8_t c : cells_) n += c != 0;
  return n;
}

namespace {

/// Offsets of the ball of `radius` on a grid of edge res: a voxel centre within radius of an
/// occupied centre becomes occupied.
std::vector<Eigen::Vector3i> ball_offsets(double radius, double res) {
  const int r = static_cast<int>(std::floor(radius / res + 1e-9));
  std::vector<Eigen::Vector3i> ball;
  for (int dk = -r; dk <= r; ++dk)
    for (int dj = -r; dj <= r; ++dj)
      for (int di = -r; di <= r; ++di)
        if ((di * di + dj * dj + dk * dk) * res * res <= radius * radius + 1e-12) ball.emplace_back(di, dj, dk);
  return ball;
}

}  // namespace

VoxelMap VoxelMap::inflated(double radius) const {
  if (!(radius <= 0)) check_inflation_radius(radius, res_, "radius");  // NaN included
  VoxelMap out = *this;
  if (radius <= 0) return out;
  const std::vector<Eigen::Vector3i> ball = ball_offsets(radius, res_);
  // Gather formulation (each output voxel reads its neighbourhood): parallel loops write only
  // their own voxel, so the result is independent of the thread count.
#pragma omp parallel for schedule(static)
  for (int k = 0; k < nz_; ++k)
    for (int j = 0; j < ny_; ++j)
      for (int i = 0; i < nx_; ++i) {
        if (occupied(i, j, k)) continue;
        for (const auto& o : ball) {
          const int a = i + o.x(), b = j + o.y(), c = k + o.z();
          if (in_bounds(a, b, c) && occupied(a, b, c)) {
            out.set(i, j, k, true);
            break;
          }
        }
      }
  return out;
}

void VoxelMap::inflate_region(double radius, const Eigen::Vector3i& lo, const Eigen::Vector3i& hi, VoxelMap& out) const {
  if (out.nx_ != nx_ || out.ny_ != ny_ || out.nz_ != nz_)
    throw std::invalid_argument("inflate_region: the output map has another grid");
  if (!(radius <= 0)) check_inflation_radius(radius, res_, "radius");
  const std::vector<Eigen::Vector3i> ball = radius > 0 ? ball_offsets(radius, res_) : std::vector<Eigen::Vector3i>{};
  const Eigen::Vector3i a = lo.cwiseMax(Eigen::Vector3i::Zero());
  const Eigen::Vector3i b = hi.cwiseMin(Eigen::Vector3i(nx_ - 1, ny_ - 1, nz_ - 1));
  for (int k = a.z(); k <= b.z(); ++k)
    for (int j = a.y(); j <= b.y(); ++j)
      for (int i = a.x(); i <= b.x(); ++i) {
        bool occ = occupied(i, j, k);
        for (std::size_t q = 0; !occ && q < ball.size(); ++q) {
          const Eigen::Vector3i& o = ball[q];
          const int x = i + o.x(), y = j + o.y(), z = k + o.z();
          occ = in_bounds(x, y, z) && occupied(x, y, z);
        }
        out.set(i, j, k, occ);
      }
}

bool VoxelMap::segment_free(const Eigen::Vector3d& a, const Eigen::Vector3d& b) const {
  const double len = (b - a).norm();
  const int n = std::max(1, static_cast<int>(std::ceil(len / (0.25 * res_))));
  for (int s = 0; s <= n; ++s)
    if (occupied_at(a + (b - a) * (static_cast<double>(s) / n))) return false;
  return true;
}

void VoxelMap::write_ply(const std::string& path) const {
  const long n = count_occupied();
  const std::string tmp = path + ".tmp";
  {
    std::ofstream out(tmp, std::ios::binary | std::ios::trunc);
    if (!out) throw std::runtime_error(path + ": cannot open for writing");
    const Eigen::Vector3d hi = upper();
    out.precision(17);
    // The bounds line lets read_ply + voxelize rebuild this grid voxel for voxel.
    out << "ply\nformat binary_little_endian 1.0\ncomment atrs voxel map, occupied voxel centres, resolution "
        << res_ << "\ncomment atrs bounds " << origin_.x() << ' ' << origin_.y() << ' ' << origin_.z() << ' ' << hi.x()
        << ' ' << hi.y() << ' ' << hi.z() << "\nelement vertex " << n
        << "\nproperty float x\nproperty float y\nproperty float z\nend_header\n";
    std::vector<char> buf;
    buf.reserve(1 << 20);
    auto put = [&](float f) {
      char b[4];
      std::memcpy(b, &f, 4);  // x86-64 and aarch64 are little-endian; PLY asks for little-endian
      buf.insert(buf.end(), b, b + 4);
    };
    for (long idx = 0; idx < size(); ++idx) {
      if (!cells_[idx]) continue;
      const Eigen::Vector3d c = center(idx);
      put(static_cast<float>(c.x()));
      put(static_cast<float>(c.y()));
      put(static_cast<float>(c.z()));
      if (buf.size() > (1u << 20) - 12) {
        out.write(buf.data(), static_cast<std::streamsize>(buf.size()));
        buf.clear();
      }
    }
    out.write(buf.data(), static_cast<std::streamsize>(buf.size()));
    if (!out) throw std::runtime_error(path + ": write failed");
  }
  if (std::rename(tmp.c_str(), path.c_str()) != 0) throw std::runtime_error(path + ": cannot rename temporary file");
}

}  // namespace atrs::envgen
