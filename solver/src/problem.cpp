#include "atrs/solver/problem.hpp"

#include "atrs/solver/cadmm.hpp"  // kBallFamilies
#include "problem_checks.hpp"

#include <algorithm>
#include <cmath>
#include <functional>
#include <limits>
#include <string>
#include <vector>

#include <Eigen/Cholesky>
#include <Eigen/Eigenvalues>

namespace atrs {

double Polytope::violation(const Eigen::Vector3d& p) const {
  double worst = -std::numeric_limits<double>::infinity();
  for (int r = 0; r < rows(); ++r) {
    const double n = A.row(r).norm();
    worst = std::max(worst, (A.row(r).dot(p) - b(r)) / n);
  }
  return worst;
}

Polytope Polytope::box(const Eigen::Vector3d& lo, const Eigen::Vector3d& hi) {
  Polytope P;
  P.A.setZero(6, 3);
  P.b.resize(6);
  for (int d = 0; d < 3; ++d) {
    P.A(2 * d, d) = 1.0;
    P.b(2 * d) = hi(d);
    P.A(2 * d + 1, d) = -1.0;
    P.b(2 * d + 1) = -lo(d);
  }
  return P;
}

namespace {

template <typename Derived>
void require_finite(const Eigen::MatrixBase<Derived>& m, const std::string& field) {
  if (!m.allFinite()) throw ProblemError(field + ": contains NaN or infinity");
}

void validate_state(const State& s, const std::string& field) {
  require_finite(s.p, field + ".p");
  require_finite(s.v, field + ".v");
  require_finite(s.a, field + ".a");
}

}  // namespace

namespace detail {

bool recession_ray_free(const Eigen::Matrix<double, Eigen::Dynamic, 3>& A) {
  // A polytope is unbounded iff some d != 0 has A d <= 0. With the normals spanning R^3 the
  // recession cone is pointed, and if it is not {0} it has an extreme ray on which two
  // independent rows are tight: d = +-(a_i x a_j).
  const int m = static_cast<int>(A.rows());
  for (int i = 0; i < m; ++i)
    for (int j = i + 1; j < m; ++j) {
      Eigen::Vector3d d = A.row(i).transpose().cross(A.row(j).transpose());
      const double n = d.norm();
      if (n < 1e-9) continue;
      d /= n;
      for (const double sgn : {1.0, -1.0}) {
        bool recedes = true;
        for (int r = 0; r < m && recedes; ++r) recedes = sgn * A.row(r).dot(d) <= kBoundedTolerance;
        if (recedes) return false;
      }
    }
  return true;
}

bool positive_combination_certifies(const Eigen::Matrix<double, Eigen::Dynamic, 3>& A, const Eigen::Matrix3d& AtA,
                                    double smallest_eigenvalue) {
  // lambda = 1 - A (A'A)^-1 A' 1: the nearest point to 1 with A' lambda = 0. If lambda >= delta > 0
  // and every row of A d were <= t = 2 kBoundedTolerance for some unit d, then
  // sum_r lambda_r (a_r' d) = (A' lambda)' d gives |a_r' d| <= B = max(t, (t sum lambda + |A' lambda|)
  // / delta) for every r, so |A d|^2 <= m B^2, while |A d|^2 >= the smallest eigenvalue of A'A:
  // when that exceeds m B^2 no such d exists, and recession_ray_free() holds by a margin of twice
  // its tolerance (Stiemke's lemma, made quantitative).
  const int m = static_cast<int>(A.rows());
  const Eigen::VectorXd lambda = Eigen::VectorXd::Ones(m) - A * AtA.ldlt().solve(A.colwise().sum().transpose());
  const double delta = lambda.minCoeff();
  if (!(delta > 0)) return false;
  const double t = 2 * kBoundedTolerance;
  const double B = std::max(t, (t * lambda.sum() + (A.transpose() * lambda).norm()) / delta);
  return smallest_eigenvalue > m * B * B;
}

}  // namespace detail

bool is_bounded(const Polytope& P) {
  // If the normals span less than R^3, a d orthogonal to all of them recedes. Otherwise a
  // positive combination of the normals that sums to zero proves boundedness in O(m) for the
  // usual corridor; failing that, the O(m^3) search for a receding extreme ray decides.
  const int m = P.rows();
  Eigen::Matrix<double, Eigen::Dynamic, 3> A(m, 3);
  for (int r = 0; r < m; ++r) A.row(r) = P.A.row(r).normalized();
  const Eigen::Matrix3d AtA = A.transpose() * A;
  const Eigen::Vector3d ev = Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d>(AtA, Eigen::EigenvaluesOnly).eigenvalues();
  if (!(ev(0) > 1e-12 * std::max(1.0, ev(2)))) return false;
  return detail::positive_combination_certifies(A, AtA, ev(0)) || detail::recession_ray_free(A);
}

namespace {

// The checks of validate() that do not look at the segments, in its order.
void validate_globals(const Problem& pb) {
  const int N = pb.num_segments();
  if (N < 1) throw ProblemError("segments: at least one segment is required");
  if (N > kMaxSegments)
    throw ProblemError("segments: " + std::to_string(N) + " segments, more than the cap of " +
                       std::to_string(kMaxSegments));
  validate_state(pb.start, "start");
  validate_state(pb.goal, "goal");
  for (const BallFamily& f : kBallFamilies)
    if (!(std::isfinite(pb.limits.*f.limit) && pb.limits.*f.limit > 0))
      throw ProblemError(std::string("limits.") + f.limit_key + ": must be a finite positive number");
  if (static_cast<int>(pb.knots.size()) != N + 1)
    throw ProblemError("knots: expected " + std::to_string(N + 1) + " knots (segments + 1), got " +
                       std::to_string(pb.knots.size()));
  for (int j = 0; j <= N; ++j) require_finite(pb.knots[j], "knots[" + std::to_string(j) + "]");
}

// Segment i's checks (its duration and corridor, and the start, goal and knots it holds).
void validate_segment(const Problem& pb, int i) {
  const int N = pb.num_segments();
  const std::string f = "segments[" + std::to_string(i) + "]";
  const Segment& s = pb.segments[i];
  if (!(std::isfinite(s.duration) && s.duration > 0))
    throw ProblemError(f + ".duration: must be a finite positive number (got " +
                       std::to_string(s.duration) + ")");
  const Polytope& P = s.corridor;
  if (P.rows() == 0) throw ProblemError(f + ".corridor: empty (no rows)");
  if (P.rows() > kMaxCorridorRows)
    throw ProblemError(f + ".corridor: " + std::to_string(P.rows()) + " rows, more than the cap of " +
                       std::to_string(kMaxCorridorRows));
  if (P.b.size() != P.A.rows()) throw ProblemError(f + ".corridor: A and b row counts differ");
  require_finite(P.A, f + ".corridor");
  require_finite(P.b, f + ".corridor");
  const Eigen::VectorXd norm = P.A.rowwise().norm();
  for (int r = 0; r < P.rows(); ++r)
    if (norm(r) < 1e-12) throw ProblemError(f + ".corridor[" + std::to_string(r) + "]: zero normal vector");
  for (int r = 0; r < P.rows(); ++r)  // the common empty case: two opposite rows that exclude each other
    for (int q = r + 1; q < P.rows(); ++q) {
      const double nr = norm(r), nq = norm(q);
      if (P.A.row(r).dot(P.A.row(q)) < -(1 - 1e-12) * nr * nq && P.b(r) / nr + P.b(q) / nq < -1e-9)
        throw ProblemError(f + ".corridor: empty (rows " + std::to_string(r) + " and " + std::to_string(q) +
                           " exclude each other)");
    }
  if (!is_bounded(P)) throw ProblemError(f + ".corridor: unbounded (its rows leave a direction free)");
  constexpr double kTol = 1e-6;
  if (i == 0 && !P.contains(pb.start.p, kTol))
    throw ProblemError("start.p: outside the corridor of segments[0] (violation " +
                       std::to_string(P.violation(pb.start.p)) + " m)");
  if (i == N - 1 && !P.contains(pb.goal.p, kTol))
    throw ProblemError("goal.p: outside the corridor of segments[" + std::to_string(i) +
                       "] (violation " + std::to_string(P.violation(pb.goal.p)) + " m)");
  for (int j : {i, i + 1}) {
    if (P.contains(pb.knots[j], kTol)) continue;
    const std::string violation = std::to_string(P.violation(pb.knots[j]));
    // knots[i] is shared with segment i-1, whose corridor already holds it: no overlap.
    if (j == i && i > 0)
      throw ProblemError(f + ".corridor: does not overlap segments[" + std::to_string(i - 1) +
                         "].corridor at their shared knots[" + std::to_string(j) + "] (violation " + violation +
                         " m), or is empty");
    throw ProblemError(f + ".corridor: empty or misplaced, knots[" + std::to_string(j) +
                       "] lies outside it (violation " + violation + " m)");
  }
}

}  // namespace

void validate(const Problem& pb) {
  validate_globals(pb);
  for (int i = 0; i < pb.num_segments(); ++i) validate_segment(pb, i);
}

namespace detail {

void validate_with(const Problem& pb, const std::function<void(int, const std::function<void(int)>&)>& for_each) {
  validate_globals(pb);
  std::vector<std::string> error(static_cast<std::size_t>(pb.num_segments()));
  for_each(pb.num_segments(), [&](int i) {
    try {
      validate_segment(pb, i);
    } catch (const ProblemError& e) {
      error[static_cast<std::size_t>(i)] = e.what();
    }
  });
  for (const std::string& e : error)  // the first failing segment's, as validate() reports
    if (!e.empty()) throw ProblemError(e);
}

}  // namespace detail

}  // namespace atrs
