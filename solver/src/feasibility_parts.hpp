#pragma once
// Internal to atrs_solver: check_feasibility in its two parts, so that the solver's stopping test
// can run the per-piece part in parallel (cadmm_stopping.cpp). Not installed.

#include <vector>

#include "atrs/solver/feasibility.hpp"

namespace atrs::detail {

/// The continuity part: p, v, a at the start, the goal and every knot into rep.max_continuity_gap.
void check_continuity(const Trajectory& traj, const State& start, const State& goal, FeasibilityReport& rep);
/// Its part owned by pieces [begin, end): piece i's end against piece i + 1's start (the goal for
/// the last piece) and, for piece 0, the start.
void check_continuity_pieces(const Trajectory& traj, const State& start, const State& goal, int begin, int end,
                             FeasibilityReport& rep);

/// The per-piece part for pieces [begin, end): the corridor violation and every ball family's
/// excess at `samples_per_segment` uniform times, raised into `rep` (a non-finite value makes its
/// field infinite).
void check_pieces(const Trajectory& traj, const std::vector<const Polytope*>& corridors, const Limits& limits,
                  int samples_per_segment, int begin, int end, FeasibilityReport& rep);

/// Raises every field of `into` to `part`'s (the maximum does not depend on the order of parts).
void merge_reports(FeasibilityReport& into, const FeasibilityReport& part);

}  // namespace atrs::detail
