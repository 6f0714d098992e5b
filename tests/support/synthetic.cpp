#include "support/synthetic.hpp"

#include <cmath>

#include <Eigen/Geometry>

#include "atrs/solver/random.hpp"

namespace atrs::testing {

namespace {

Polytope oriented_box(const Eigen::Vector3d& a, const Eigen::Vector3d& b, double half_width, double margin) {
  const Eigen::Vector3d e1 = (b - a).normalized();
  Eigen::Vector3d e2 = e1.cross(Eigen::Vector3d::UnitZ());
  if (e2.norm() < 1e-6) e2 = e1.cross(Eigen::Vector3d::UnitX());
  e2.normalize();
  const Eigen::Vector3d e3 = e1.cross(e2);
  const Eigen::Vector3d c = 0.5 * (a + b);
  const double half_len = 0.5 * (b - a).norm() + margin;
  Polytope P;
  P.A.resize(6, 3);
  P.b.resize(6);
  const Eigen::Vector3d axes[3] = {e1, e2, e3};
  const double half[3] = {half_len, half_width, half_width};
  for (int k = 0; k < 3; ++k) {
    P.A.row(2 * k) = axes[k].transpose();
    P.b(2 * k) = axes[k].dot(c) + half[k];
    P.A.row(2 * k + 1) = -axes[k].transpose();
    P.b(2 * k + 1) = -axes[k].dot(c) + half[k];
  }
  return P;
}

}  // namespace

Problem make_chain(const ChainOptions& opt) {
  SplitMix64 rng(opt.seed * 0x2545F4914F6CDD1DULL + 12345);
  Problem pb;
  pb.limits = opt.limits;
  pb.knots.push_back(Eigen::Vector3d(0, 0, 2));
  double heading = rng.uniform(-M_PI, M_PI);
  for (int i = 0; i < opt.segments; ++i) {
    heading += rng.uniform(-opt.turn_angle, opt.turn_angle);
    const double slope = rng.uniform(-opt.climb, opt.climb);
    const double len = opt.piece_length * (1.0 + rng.uniform(-opt.length_jitter, opt.length_jitter));
    const Eigen::Vector3d dir = Eigen::Vector3d(std::cos(heading), std::sin(heading), slope).normalized();
    pb.knots.push_back(pb.knots.back() + len * dir);
    Segment s;
    s.duration = len / opt.speed;
    s.corridor = oriented_box(pb.knots[i], pb.knots[i + 1], opt.half_width, opt.end_margin);
    pb.segments.push_back(s);
  }
  pb.start.p = pb.knots.front();
  pb.goal.p = pb.knots.back();
  return pb;
}

Problem make_unconstrained_chain(const ChainOptions& opt) {
  Problem pb = make_chain(opt);
  for (auto& s : pb.segments) s.corridor = Polytope::box(Eigen::Vector3d::Constant(-1e4), Eigen::Vector3d::Constant(1e4));
  pb.limits = Limits{1e4, 1e5};
  return pb;
}

}  // namespace atrs::testing
