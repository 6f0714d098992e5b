#pragma once
// Problem definition for the corridor-constrained trajectory optimizer.
//
// A problem is a chain of N segments from `start` to `goal`. Segment i has an initial duration
// T_i > 0 and a convex corridor {p : A_i p <= b_i} (H-polytope, any number of rows). `knots`
// holds the N+1 front-end knot positions (knots[0] = start.p, knots[N] = goal.p); knot i and
// knot i+1 lie in corridor i, which both proves the corridor non-empty and warm-starts the solver.

#include <stdexcept>
#include <string>
#include <vector>

#include <Eigen/Core>

namespace atrs {

/// Flat-output state: position (m), velocity (m/s), acceleration (m/s^2).
struct State {
  Eigen::Vector3d p = Eigen::Vector3d::Zero();
  Eigen::Vector3d v = Eigen::Vector3d::Zero();
  Eigen::Vector3d a = Eigen::Vector3d::Zero();
};

/// Dynamic limits, Euclidean norms.
struct Limits {
  double v_max = 3.0;  ///< max speed ||v|| (m/s), > 0
  double a_max = 5.0;  ///< max acceleration ||a|| (m/s^2), > 0
};

/// Convex polytope {p : A p <= b}.
struct Polytope {
  Eigen::Matrix<double, Eigen::Dynamic, 3> A;
  Eigen::VectorXd b;

  int rows() const { return static_cast<int>(A.rows()); }
  /// max_r (a_r . p - b_r) / ||a_r||: signed distance-like violation (<= 0 inside).
  double violation(const Eigen::Vector3d& p) const;
  bool contains(const Eigen::Vector3d& p, double tol = 1e-9) const { return violation(p) <= tol; }
  /// Axis-aligned box [lo, hi].
  static Polytope box(const Eigen::Vector3d& lo, const Eigen::Vector3d& hi);
};

struct Segment {
  double duration = 1.0;  ///< initial duration T_i (s), > 0
  Polytope corridor;      ///< convex safe region of the segment
};

struct Problem {
  State start;
  State goal;
  std::vector<Eigen::Vector3d> knots;  ///< N+1 knot positions, start to goal
  std::vector<Segment> segments;       ///< N segments
  Limits limits;
  std::string meta = "{}";  ///< opaque JSON object (map kind, seed, length, ...) kept through I/O

  int num_segments() const { return static_cast<int>(segments.size()); }
};

/// Invalid input; the message names the offending field (e.g. "segments[3].duration").
class ProblemError : public std::invalid_argument {
 public:
  using std::invalid_argument::invalid_argument;
};

/// Throws ProblemError naming the first bad field: NaN/inf anywhere, no segments, knot count !=
/// N+1, non-positive duration or limit, empty corridor (no rows, zero row normal, or a knot of
/// the segment outside it), start or goal outside its corridor.
void validate(const Problem& problem);

}  // namespace atrs
