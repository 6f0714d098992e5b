#pragma once
// The front end's settings, shared by envgen::ProblemGenerator and atrs::Planner.

#include <string>
#include <vector>

#include "atrs/envgen/astar.hpp"
#include "atrs/envgen/corridor.hpp"
#include "atrs/solver/problem.hpp"

namespace atrs::envgen {

/// The front end, map to problem, of the ProblemGenerator and of atrs::Planner (build_problem):
/// A* on the map inflated by robot_radius + path_clearance (fallback: robot_radius only),
/// line-of-sight shortening and short pieces merged (shortened_pieces), pieces <=
/// max_piece_length, one convex corridor per piece on the map inflated by robot_radius
/// (corridor_segments), durations from a trapezoidal speed profile from the start speed through
/// the cruise speed to the goal speed, floored (DurationFloor). The generator's problems start and
/// end at rest: goal_velocity_along_path and start_braking_piece apply to the planner only.
struct FrontEndSettings {
  double max_piece_length = 4.5;  ///< front-end pieces are at most this long (m), > 0
  double min_piece_length = 1.0;  ///< pieces at least this long wherever merge_short_pieces finds
                                  ///< a move (m), in [0, max_piece_length); 0 = off
  double speed_factor = 0.6;      ///< initial durations: cruise speed = speed_factor * v_max, in (0, 1]
  double accel_factor = 0.5;      ///< ... and acceleration = accel_factor * a_max, in (0, 1]
  DurationFloor duration_floor;  ///< ... then floored (minimum, and relative to the neighbours)
  /// The goal keeps its speed ||goal.v|| but moves along the path's last piece (the direction in
  /// which the last corridor is entered). For receding-horizon local goals passed in motion: a
  /// direction taken from elsewhere (the global route's tangent) can point 25-50 degrees across the
  /// local corridor and makes the solve far slower (docs/BENCHMARKS.md, "Deployment").
  bool goal_velocity_along_path = false;
  /// Braking-aware start, for starts in motion (online replanning). The straight stop from the
  /// start, at the profile's deceleration accel_factor * a_max, ends at
  ///   p_b = start.p + d v / ||v||,  d = max(||v||^2 / (2 accel_factor a_max), 2 resolution).
  /// If p_b lies outside the first corridor, the segment start.p-p_b is free, and A* finds a path
  /// from p_b, the path becomes start.p, p_b, then that path: the first corridor then contains the
  /// stop. Otherwise the path is unchanged. Without it, a start that moves fast towards a face of
  /// its first corridor can make the local problem infeasible as posed (docs/BENCHMARKS.md,
  /// "Deployment").
  bool start_braking_piece = false;
  Limits limits{3.0, 5.0};        ///< dynamic limits of the planned problem
  AStarSettings astar;    ///< A* settings (search box margin, expansion cap, weight)
  CorridorSettings corridor;

  /// Throws std::invalid_argument naming `prefix`.field.
  void validate(const std::string& prefix) const;
};

/// The front end's one time allocation: initial durations of the pieces of the polyline `knots`.
/// Along the arc length s in [0, S] the speed goes from v0 to the cruise speed
/// v = speed_factor v_max at |acceleration| a = accel_factor a_max, cruises, and goes to v1 at S
/// (v0, v1 clamped to [0, v_max]); the cruise speed is lowered to
/// sqrt(a S + (v0^2 + v1^2) / 2) when the path is too short for it (the triangular profile), and
/// if even the change from v0 to v1 does not fit, the speed changes uniformly over the path.
/// Rest to rest (the generator's problems) it is the trapezoid: t(s) = sqrt(2 s / a) while
/// accelerating, vp / a + (s - s_a) / vp cruising, T - sqrt(2 (S - s) / a) braking. Piece i gets
/// t(s_{i+1}) - t(s_i), at least duration_floor.min_duration, then apply_duration_floor.
std::vector<double> initial_durations(const std::vector<Eigen::Vector3d>& knots, double v0, double v1,
                                      const FrontEndSettings& st);

/// The problem through front-end knots (knots[0] = start.p, knots.back() = goal.p): start, goal,
/// knots, st.limits, initial_durations from ||start.v|| to ||goal.v||, and one corridor per piece
/// on `inflated` (corridor_segments; piece 0's is `first` when given). Throws std::runtime_error
/// "piece i: ..." when a piece is blocked.
Problem problem_through(const std::vector<Eigen::Vector3d>& knots, const State& start, const State& goal,
                        const VoxelMap& inflated, const FrontEndSettings& st, const Polytope* first = nullptr);

}  // namespace atrs::envgen
