#pragma once
// Dense feasibility check of a trajectory against corridors and dynamic limits, independent of
// the solver's K constraint samples: every piece is sampled at `samples_per_segment` uniformly
// spaced times (endpoints included).

#include <string>
#include <vector>

#include "atrs/solver/problem.hpp"
#include "atrs/solver/trajectory.hpp"

namespace atrs {

/// The success tolerances: strict, in physical units. The solver's returned trajectory
/// is continuous by construction, so `continuity` only guards against round-off.
struct FeasibilityTolerances {
  double continuity = 1e-6;       ///< max jump of p (m), v (m/s), a (m/s^2) at a knot or at the ends, > 0
  double corridor = 0.02;         ///< max corridor violation (m), > 0
  double velocity_rel = 0.01;     ///< max ||v|| / v_max - 1 (-), > 0
  double acceleration_rel = 0.02; ///< max ||a|| / a_max - 1 (-), > 0
};

struct FeasibilityReport {
  double max_continuity_gap = 0.0;  ///< max over knots and p/v/a components, incl. start/goal
  double max_corridor_violation = 0.0;  ///< m, 0 if inside everywhere
  double max_velocity_excess = 0.0;     ///< m/s above v_max, 0 if within
  double max_acceleration_excess = 0.0; ///< m/s^2 above a_max, 0 if within
  int samples_per_segment = 0;
  Limits limits;                        ///< the limits checked against

  bool within(const FeasibilityTolerances& tol) const;
  std::string to_string() const;
};

/// corridors[i] is the corridor of trajectory piece i (size must equal the piece count).
FeasibilityReport check_feasibility(const Trajectory& traj, const std::vector<const Polytope*>& corridors,
                                    const Limits& limits, const State& start, const State& goal,
                                    int samples_per_segment = 100);

}  // namespace atrs
