#include "atrs/envgen/front_end.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>

namespace atrs::envgen {

void FrontEndSettings::validate(const std::string& prefix) const {
  const auto bad = [&](const char* f, const char* why) { throw std::invalid_argument(prefix + "." + f + ": " + why); };
  if (!(max_piece_length > 0)) bad("max_piece_length", "must be positive");
  if (!(min_piece_length >= 0 && min_piece_length < max_piece_length))
    bad("min_piece_length", "must be in [0, max_piece_length)");
  duration_floor.validate(prefix + ".duration_floor");
  if (!(speed_factor > 0 && speed_factor <= 1)) bad("speed_factor", "must be in (0, 1]");
  if (!(accel_factor > 0 && accel_factor <= 1)) bad("accel_factor", "must be in (0, 1]");
  if (!(limits.v_max > 0 && limits.a_max > 0)) bad("limits", "v_max and a_max must be positive");
  if (!(astar.heuristic_weight >= 1)) bad("astar.heuristic_weight", "must be >= 1");
  if (!(corridor.box_margin > 0)) bad("corridor.box_margin", "must be positive");
}

namespace {

// The speed profile of initial_durations (front_end.hpp): phase 1 from v0 to vp over [0, d1],
// cruise at vp over [d1, S - d3], phase 3 from vp to v1 over [S - d3, S]; or one uniform change
// from v0 to v1 over [0, S]. Each time is written so that its rest-to-rest value is the
// trapezoid's closed form (0 / a and 0 * 0 vanish exactly).
class SpeedProfile {
 public:
  SpeedProfile(double S, double v0, double v, double a, double v1) : S_(S), v0_(std::max(0.0, v0)), v1_(std::max(0.0, v1)), a_(a) {
    if (!(S > 0)) return;
    vp_ = std::max({v, v1_, 1e-3});
    auto change = [&](double from, double to) { return std::abs(to * to - from * from) / (2 * a); };
    if (change(v0_, vp_) + change(vp_, v1_) > S) {
      // Triangular: (vp^2 - v0^2) / 2a + (vp^2 - v1^2) / 2a = S.
      const double vp2 = a * S + 0.5 * (v0_ * v0_ + v1_ * v1_);
      if (vp2 <= std::max(v0_, v1_) * std::max(v0_, v1_)) {
        uniform_ = true;
        v0_ = std::max(v0_, 1e-3);
        alpha_ = (v1_ * v1_ - v0_ * v0_) / (2 * S);
        return;
      }
      vp_ = std::sqrt(vp2);
    }
    d1_ = change(v0_, vp_);
    d3_ = change(vp_, v1_);
    t1_ = std::abs(vp_ - v0_) / a;
    total_ = (t1_ + (vp_ - v1_) / a) + (S - (d1_ + d3_)) / vp_;
  }

  double time_at(double x) const {
    if (!(S_ > 0)) return 0.0;
    x = std::clamp(x, 0.0, S_);
    if (uniform_) {
      if (std::abs(alpha_) < 1e-12) return x / v0_;
      return (std::sqrt(std::max(0.0, v0_ * v0_ + 2 * alpha_ * x)) - v0_) / alpha_;
    }
    if (x <= d1_) {  // from v0 towards vp: accelerating (or braking when v0 > vp)
      const double sign = vp_ >= v0_ ? 1.0 : -1.0, w = v0_ / a_;
      return sign * (std::sqrt(std::max(0.0, w * w + sign * 2 * x / a_)) - w);
    }
    if (x <= S_ - d3_) return t1_ + (x - d1_) / vp_;
    // Braking to v1: the time left from x is that of accelerating from v1 over the distance left.
    const double r = std::max(0.0, S_ - x), w = v1_ / a_;
    return total_ - (std::sqrt(w * w + 2 * r / a_) - w);
  }

 private:
  double S_, v0_, v1_, a_;
  double vp_ = 1.0, d1_ = 0, d3_ = 0, t1_ = 0, total_ = 0, alpha_ = 0;
  bool uniform_ = false;
};

}  // namespace

std::vector<double> initial_durations(const std::vector<Eigen::Vector3d>& knots, double v0, double v1,
                                      const FrontEndSettings& st) {
  if (knots.size() < 2) throw std::invalid_argument("initial_durations: at least two knots are required");
  std::vector<double> s(knots.size(), 0.0);
  for (size_t i = 1; i < knots.size(); ++i) s[i] = s[i - 1] + (knots[i] - knots[i - 1]).norm();
  const double v_max = st.limits.v_max;
  const SpeedProfile prof(s.back(), std::min(v0, v_max), st.speed_factor * v_max, st.accel_factor * st.limits.a_max,
                          std::min(v1, v_max));
  std::vector<double> T(knots.size() - 1);
  for (size_t i = 0; i + 1 < knots.size(); ++i)
    T[i] = std::max(st.duration_floor.min_duration, prof.time_at(s[i + 1]) - prof.time_at(s[i]));
  apply_duration_floor(T, st.duration_floor);
  return T;
}

Problem problem_through(const std::vector<Eigen::Vector3d>& knots, const State& start, const State& goal,
                        const VoxelMap& inflated, const FrontEndSettings& st, const Polytope* first) {
  Problem pb;
  pb.start = start;
  pb.goal = goal;
  pb.knots = knots;
  pb.limits = st.limits;
  const std::vector<double> T = initial_durations(knots, start.v.norm(), goal.v.norm(), st);
  pb.segments = corridor_segments(inflated, knots, T, st.corridor, first);
  return pb;
}

}  // namespace atrs::envgen
