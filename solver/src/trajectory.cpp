#include "atrs/solver/trajectory.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>

namespace atrs {

Trajectory::Trajectory(std::vector<TrajectoryPiece> pieces) : pieces_(std::move(pieces)) {}

double Trajectory::total_duration() const {
  double t = 0.0;
  for (const auto& p : pieces_) t += p.duration;
  return t;
}

std::vector<double> Trajectory::knot_times() const {
  std::vector<double> t(pieces_.size() + 1, 0.0);
  for (size_t i = 0; i < pieces_.size(); ++i) t[i + 1] = t[i] + pieces_[i].duration;
  return t;
}

Vec3 Trajectory::evaluate_piece(int i, double t, int r) const {
  const TrajectoryPiece& piece = pieces_.at(static_cast<size_t>(i));
  Vec3 out = Vec3::Zero();
  // Horner on the r-th derivative: sum_{k>=r} k!/(k-r)! c_k t^(k-r).
  for (int k = kNumCoeffs - 1; k >= r; --k) {
    double falling = 1.0;
    for (int j = 0; j < r; ++j) falling *= static_cast<double>(k - j);
    out = out * t + falling * piece.coeffs.row(k).transpose();
  }
  return out;
}

Vec3 Trajectory::evaluate(double t, int r) const {
  if (pieces_.empty()) throw std::logic_error("Trajectory::evaluate: empty trajectory");
  t = std::max(0.0, t);
  for (int i = 0; i < num_segments(); ++i) {
    const double T = pieces_[i].duration;
    if (t < T || i + 1 == num_segments()) return evaluate_piece(i, std::min(t, T), r);
    t -= T;
  }
  return Vec3::Zero();  // unreachable
}

double Trajectory::piece_energy(int i) const {
  const TrajectoryPiece& piece = pieces_.at(static_cast<size_t>(i));
  const double T = piece.duration;
  // Jerk of an axis is j(t) = sum_{k=3..5} k(k-1)(k-2) c_k t^(k-3); integrate j^2 exactly.
  double J = 0.0;
  for (int d = 0; d < 3; ++d)
    for (int k = 3; k < kNumCoeffs; ++k)
      for (int l = 3; l < kNumCoeffs; ++l) {
        const double fk = k * (k - 1) * (k - 2), fl = l * (l - 1) * (l - 2);
        const int e = k + l - 5;
        J += fk * fl * piece.coeffs(k, d) * piece.coeffs(l, d) * std::pow(T, e) / e;
      }
  return J;
}

double Trajectory::energy() const {
  double J = 0.0;
  for (int i = 0; i < num_segments(); ++i) J += piece_energy(i);
  return J;
}

}  // namespace atrs
