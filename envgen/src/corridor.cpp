#include "atrs/envgen/corridor.hpp"

#include <algorithm>
#include <cmath>
#include <numeric>
#include <stdexcept>

#include <Eigen/Geometry>

namespace atrs::envgen {

Polytope segment_corridor(const VoxelMap& map, const Eigen::Vector3d& a, const Eigen::Vector3d& b,
                          const CorridorSettings& st) {
  // 1. Local box and the obstacle centres inside it.
  const Eigen::Vector3d lo = (a.cwiseMin(b).array() - st.box_margin).max(map.origin().array()).matrix();
  const Eigen::Vector3d hi = (a.cwiseMax(b).array() + st.box_margin).min(map.upper().array()).matrix();
  const Eigen::Vector3i vlo = map.voxel_of(lo).cwiseMax(Eigen::Vector3i::Zero());
  const Eigen::Vector3i vhi = map.voxel_of(hi).cwiseMin(Eigen::Vector3i(map.nx() - 1, map.ny() - 1, map.nz() - 1));
  std::vector<Eigen::Vector3d> obs;
  for (int k = vlo.z(); k <= vhi.z(); ++k)
    for (int j = vlo.y(); j <= vhi.y(); ++j)
      for (int i = vlo.x(); i <= vhi.x(); ++i)
        if (map.occupied(i, j, k)) obs.push_back(map.center(i, j, k));

  // 2. Ellipsoid (frame R, semi-axes A, B, B) around the segment, shrunk to be obstacle-free.
  const Eigen::Vector3d d = 0.5 * (a + b);
  const double L = (b - a).norm();
  Eigen::Vector3d e1 = L > 1e-9 ? Eigen::Vector3d((b - a) / L) : Eigen::Vector3d::UnitX();
  Eigen::Vector3d e2 = e1.cross(Eigen::Vector3d::UnitZ());
  if (e2.norm() < 1e-6) e2 = e1.cross(Eigen::Vector3d::UnitX());
  e2.normalize();
  Eigen::Matrix3d R;
  R << e1, e2, e1.cross(e2);
  const double A = 0.5 * L + st.end_margin;
  double B = std::min(A, st.max_short_axis);
  std::vector<Eigen::Vector3d> local(obs.size());
  for (size_t n = 0; n < obs.size(); ++n) local[n] = R.transpose() * (obs[n] - d);
  for (;;) {
    double worst = 1.0;
    int arg = -1;
    for (size_t n = 0; n < local.size(); ++n) {
      const Eigen::Vector3d& q = local[n];
      const double v = (q.x() / A) * (q.x() / A) + (q.y() * q.y() + q.z() * q.z()) / (B * B);
      if (v < worst) {
        worst = v;
        arg = static_cast<int>(n);
      }
    }
    if (arg < 0) break;
    const Eigen::Vector3d& q = local[arg];
    const double radial2 = q.y() * q.y() + q.z() * q.z();
    const double axial = 1.0 - (q.x() / A) * (q.x() / A);
    if (radial2 < 1e-12 || axial <= 0) throw std::runtime_error("segment_corridor: obstacle on the segment");
    B = std::sqrt(radial2 / axial) * (1.0 - 1e-9);
  }

  // 3. Tangent half-spaces at obstacles in increasing ellipsoid distance.
  const Eigen::Vector3d inv_axes2(1.0 / (A * A), 1.0 / (B * B), 1.0 / (B * B));
  std::vector<double> dist(local.size());
  for (size_t n = 0; n < local.size(); ++n) dist[n] = local[n].cwiseProduct(local[n]).dot(inv_axes2);
  std::vector<size_t> order(local.size());
  std::iota(order.begin(), order.end(), 0);
  std::sort(order.begin(), order.end(), [&](size_t x, size_t y) { return dist[x] < dist[y] || (dist[x] == dist[y] && x < y); });
  std::vector<char> removed(local.size(), 0);
  std::vector<Eigen::Vector3d> normals;
  std::vector<double> offsets;
  for (size_t idx : order) {
    if (removed[idx]) continue;
    // Gradient of the ellipsoid form at the obstacle: outward normal of the tangent plane.
    const Eigen::Vector3d n = (R * local[idx].cwiseProduct(inv_axes2)).normalized();
    const double off = n.dot(obs[idx]) - st.plane_clearance;
    normals.push_back(n);
    offsets.push_back(off);
    for (size_t m = 0; m < obs.size(); ++m)
      if (!removed[m] && n.dot(obs[m]) >= off) removed[m] = 1;
  }
  Polytope P;
  const int rows = static_cast<int>(normals.size()) + 6;
  P.A.resize(rows, 3);
  P.b.resize(rows);
  for (size_t r = 0; r < normals.size(); ++r) {
    P.A.row(static_cast<Eigen::Index>(r)) = normals[r].transpose();
    P.b(static_cast<Eigen::Index>(r)) = offsets[r];
  }
  for (int ax = 0; ax < 3; ++ax) {
    const int r = static_cast<int>(normals.size()) + 2 * ax;
    P.A.row(r).setZero();
    P.A(r, ax) = 1.0;
    P.b(r) = hi(ax);
    P.A.row(r + 1).setZero();
    P.A(r + 1, ax) = -1.0;
    P.b(r + 1) = -lo(ax);
  }
  return P;
}

std::vector<Segment> corridor_segments(const VoxelMap& inflated, const std::vector<Eigen::Vector3d>& knots,
                                       const std::vector<double>& T, const CorridorSettings& settings,
                                       const Polytope* first) {
  std::vector<Segment> out;
  out.reserve(knots.size() > 0 ? knots.size() - 1 : 0);
  for (size_t i = 0; i + 1 < knots.size(); ++i) {
    Segment seg;
    seg.duration = T[i];
    try {
      seg.corridor = i == 0 && first ? *first : segment_corridor(inflated, knots[i], knots[i + 1], settings);
    } catch (const std::runtime_error& e) {
      throw std::runtime_error("piece " + std::to_string(i) + ": " + e.what());
    }
    out.push_back(std::move(seg));
  }
  return out;
}

}  // namespace atrs::envgen
