#pragma once
// Piecewise quintic trajectory: segment i covers global time [t_i, t_i + T_i) with
// p(t) = sum_k c_{i,k} (t - t_i)^k, coefficients in increasing powers of local time (physical).

#include <vector>

#include "atrs/solver/polynomial.hpp"

namespace atrs {

struct TrajectoryPiece {
  double duration = 0.0;             ///< T_i (s)
  Coeffs coeffs = Coeffs::Zero();    ///< physical coefficients, row k = power k, column = axis
};

class Trajectory {
 public:
  Trajectory() = default;
  explicit Trajectory(std::vector<TrajectoryPiece> pieces);

  int num_segments() const { return static_cast<int>(pieces_.size()); }
  const std::vector<TrajectoryPiece>& pieces() const { return pieces_; }
  double total_duration() const;
  /// Start time of each piece plus the end time (N+1 values).
  std::vector<double> knot_times() const;

  /// Derivative r (0 = position, 1 = velocity, 2 = acceleration, 3 = jerk) at global time t,
  /// clamped to [0, total_duration]. At a knot the later piece is used.
  Vec3 evaluate(double t, int r = 0) const;
  Vec3 position(double t) const { return evaluate(t, 0); }
  Vec3 velocity(double t) const { return evaluate(t, 1); }
  Vec3 acceleration(double t) const { return evaluate(t, 2); }
  Vec3 jerk(double t) const { return evaluate(t, 3); }
  /// Derivative r of piece i at local time t in [0, T_i].
  Vec3 evaluate_piece(int i, double t, int r) const;

  /// Sum over pieces of int ||jerk||^2 dt (closed form).
  double energy() const;
  double piece_energy(int i) const;

 private:
  std::vector<TrajectoryPiece> pieces_;
};

}  // namespace atrs
