#include "atrs/solver/feasibility.hpp"

#include "atrs/solver/cadmm.hpp"  // kBallFamilies
#include "feasibility_parts.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <stdexcept>

namespace atrs {

bool FeasibilityReport::within(const FeasibilityTolerances& tol) const {
  if (!(max_continuity_gap <= tol.continuity && max_corridor_violation <= tol.corridor)) return false;
  for (const BallFamily& f : kBallFamilies)
    if (!(this->*f.excess <= tol.*f.tolerance * limits.*f.limit)) return false;
  return true;
}

std::string FeasibilityReport::to_string() const {
  char buf[128];
  std::snprintf(buf, sizeof buf, "continuity gap %.2e, corridor violation %.2e m", max_continuity_gap,
                max_corridor_violation);
  std::string out = buf;
  for (const BallFamily& f : kBallFamilies) {
    std::snprintf(buf, sizeof buf, ", %s excess %.2e %s", f.label, this->*f.excess, f.unit);
    out += buf;
  }
  std::snprintf(buf, sizeof buf, " (%d samples/segment)", samples_per_segment);
  return out + buf;
}

namespace detail {
namespace {
// A non-finite value makes its field infinite: a NaN must never pass as feasible.
void raise(double& field, double v) { field = std::isfinite(v) ? std::max(field, v) : INFINITY; }
}  // namespace

void check_continuity(const Trajectory& traj, const State& start, const State& goal, FeasibilityReport& rep) {
  check_continuity_pieces(traj, start, goal, 0, traj.num_segments(), rep);
}

void check_continuity_pieces(const Trajectory& traj, const State& start, const State& goal, int begin, int end,
                             FeasibilityReport& rep) {
  const int N = traj.num_segments();
  auto gap = [&](const Vec3& x, const Vec3& y) {
    const Vec3 d = x - y;
    raise(rep.max_continuity_gap, d.allFinite() ? d.cwiseAbs().maxCoeff() : INFINITY);
  };
  for (int i = begin; i < end; ++i) {
    const double T = traj.pieces()[i].duration;
    if (i == 0) {
      gap(traj.evaluate_piece(0, 0.0, 0), start.p);
      gap(traj.evaluate_piece(0, 0.0, 1), start.v);
      gap(traj.evaluate_piece(0, 0.0, 2), start.a);
    }
    if (i == N - 1) {
      gap(traj.evaluate_piece(N - 1, T, 0), goal.p);
      gap(traj.evaluate_piece(N - 1, T, 1), goal.v);
      gap(traj.evaluate_piece(N - 1, T, 2), goal.a);
    } else {
      for (int r = 0; r < 3; ++r) gap(traj.evaluate_piece(i, T, r), traj.evaluate_piece(i + 1, 0.0, r));
    }
  }
}

void check_pieces(const Trajectory& traj, const std::vector<const Polytope*>& corridors, const Limits& limits,
                  int samples_per_segment, int begin, int end, FeasibilityReport& rep) {
  for (int i = begin; i < end; ++i) {
    const double T = traj.pieces()[i].duration;
    const Polytope& P = *corridors[i];
    for (int k = 0; k < samples_per_segment; ++k) {
      const double t = T * k / (samples_per_segment - 1);
      const Vec3 p = traj.evaluate_piece(i, t, 0);
      raise(rep.max_corridor_violation, p.allFinite() ? P.violation(p) : INFINITY);
      for (const BallFamily& f : kBallFamilies)
        raise(rep.*f.excess, traj.evaluate_piece(i, t, f.derivative).norm() - limits.*f.limit);
    }
  }
}

void merge_reports(FeasibilityReport& into, const FeasibilityReport& part) {
  raise(into.max_continuity_gap, part.max_continuity_gap);
  raise(into.max_corridor_violation, part.max_corridor_violation);
  for (const BallFamily& f : kBallFamilies) raise(into.*f.excess, part.*f.excess);
}

}  // namespace detail

FeasibilityReport check_feasibility(const Trajectory& traj, const std::vector<const Polytope*>& corridors,
                                    const Limits& limits, const State& start, const State& goal,
                                    int samples_per_segment) {
  const int N = traj.num_segments();
  if (static_cast<int>(corridors.size()) != N)
    throw std::invalid_argument("check_feasibility: corridors must have one entry per trajectory piece");
  if (samples_per_segment < 2) throw std::invalid_argument("check_feasibility: samples_per_segment < 2");
  FeasibilityReport rep;
  rep.samples_per_segment = samples_per_segment;
  rep.limits = limits;
  detail::check_continuity(traj, start, goal, rep);
  detail::check_pieces(traj, corridors, limits, samples_per_segment, 0, N, rep);
  return rep;
}

}  // namespace atrs
