#pragma once
// Convex safe corridors by ellipsoid-based decomposition along a line segment (Liu et al., "Planning
// Dynamically Feasible Trajectories for Quadrotors Using Safe Flight Corridors in 3-D Complex
// Environments", RA-L 2017; the DecompUtil method):
//   1. Obstacles O = occupied voxel centres of the inflated map inside a local box around the
//      segment a-b (the segment's bounding box grown by box_margin, clipped to the workspace).
//   2. Ellipsoid around the segment: centre (a+b)/2, long semi-axis L/2 + end_margin along b-a,
//      the two short semi-axes equal, starting at min(long axis, max_short_axis) and shrunk until
//      no obstacle lies strictly inside.
//   3. Repeatedly take the remaining obstacle closest in the ellipsoid metric, add the half-space
//      tangent to the dilated ellipsoid at that point (moved inward by plane_clearance), and drop
//      every obstacle outside it. Finally add the six faces of the local box.
// The polytope then contains the ellipsoid, hence the whole segment, and no obstacle centre of O.

#include "atrs/envgen/voxel_map.hpp"
#include "atrs/solver/problem.hpp"

namespace atrs::envgen {

struct CorridorSettings {
  double box_margin = 2.5;       ///< local box = segment bounding box grown by this (m), > 0
  double end_margin = 0.05;      ///< long semi-axis exceeds L/2 by this (m), keeps the knots inside, > 0
  double max_short_axis = 3.0;   ///< initial short semi-axes cap (m), > 0
  double plane_clearance = 1e-3; ///< half-spaces are moved this far (m) off the obstacle point
};

/// Throws std::runtime_error if the segment itself is blocked (an obstacle centre on it).
Polytope segment_corridor(const VoxelMap& inflated, const Eigen::Vector3d& a, const Eigen::Vector3d& b,
                          const CorridorSettings& settings = {});

/// The one path-to-problem step of the generator and the planner: one segment per piece of
/// `knots`, its corridor on `inflated` (piece 0's taken from `first` when given) and duration T[i].
/// Throws std::runtime_error "piece i: ..." when a piece is blocked.
std::vector<Segment> corridor_segments(const VoxelMap& inflated, const std::vector<Eigen::Vector3d>& knots,
                                       const std::vector<double>& T, const CorridorSettings& settings,
                                       const Polytope* first = nullptr);

}  // namespace atrs::envgen
