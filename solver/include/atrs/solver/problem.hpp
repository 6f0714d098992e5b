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

/// Size caps, checked by the loaders before they allocate (docs/ROBUSTNESS.md). Generated
/// instances use at most a few hundred segments and ~30 rows per corridor.
constexpr int kMaxSegments = 100000;     ///< segments per problem
constexpr int kMaxCorridorRows = 1000;   ///< halfspace rows per corridor
constexpr int kMaxProblems = 100000;     ///< problems per problem set

/// Throws ProblemError naming the first bad field: NaN/inf anywhere, no segments or more than
/// kMaxSegments, knot count != N+1, non-positive duration or limit, empty corridor (no rows, zero
/// row normal, or a knot of the segment outside it), more than kMaxCorridorRows rows, an
/// unbounded corridor, start or goal outside its corridor, consecutive corridors that do not
/// share their common knot.
void validate(const Problem& problem);

/// True when {p : A p <= b} has no recession direction (A d <= 0 only for d = 0). Rows must have
/// non-zero normals. O(rows) when a positive combination of the normals that sums to zero proves
/// it (the usual corridor), else an O(rows^3) search for a receding extreme ray.
bool is_bounded(const Polytope& polytope);

}  // namespace atrs
