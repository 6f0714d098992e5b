#pragma once
// Receding-horizon replanning along a global route, as a robot runs it: the state estimator
// calls replan(state, time) once per cycle, map updates arrive between cycles.
//
// Cycle (replan): the state's position is projected onto the route, giving the arc length s.
// s never moves back by more than `backtrack`, nor forward by more than the horizon in one cycle.
// The local goal is route(s + horizon), or the route's end if that is closer. It is passed at
// min(end_speed, sqrt(2 a_brake d_end)) along the route's tangent, so that the vehicle can still
// stop at the end; the end itself is reached at rest. A start velocity or acceleration above the
// limits (the executed trajectory meets them to the feasibility tolerances only) is clamped to
// 0.999 of the limit. The front end (A*, corridors, durations: atrs::build_problem) and the solve
// (atrs::Planner: TOP, heuristic or the policy) follow. The local A* searches the box around the
// start, the local goal and the route between them, grown by front_end.astar.search_margin.
//
// On success the new trajectory becomes the active one, starting at `time`. On a failed cycle
// (front end or solve) the previous one stays active; the cycle's result says why. reference(t)
// is the active trajectory's state at time t: its end state after it ends, and the route's start
// at rest before any plan.
//
// Map updates: update_map(lo, hi, occupied) sets or clears the raw occupancy of a box. The
// inflated maps are recomputed only around it, and exactly: the result equals
// PlanningMap::from_raw of the updated raw map, voxel for voxel (tested). This needs the raw map,
// so a Replanner built from a PlanningMap alone refuses updates. trajectory_blocked() says whether
// the active trajectory now crosses an occupied voxel of the inflated map; the next replan plans
// around the obstacle.
//
// The header needs Eigen and std only (LibTorch, oneTBB and nlohmann stay inside the library).

#include <memory>
#include <optional>
#include <vector>

#include "atrs/planner.hpp"

namespace atrs {

struct ReplannerOptions {
  /// Method, policy, solver settings (CadmmSettings::tight_durations() is the preset for local
  /// problems that start in motion) and the front end. The front end's goal_velocity_along_path
  /// is on by default here: the route's tangent can point across the local corridor
  /// (docs/BENCHMARKS.md, "Deployment").
  PlannerOptions planner = default_planner_options();
  double horizon = 10.0;      ///< (m) of route ahead for the local goal, > 0
  double end_speed = -1;      ///< (m/s) speed at the local goal; < 0: the front end's cruise speed
  double backtrack = 1.0;     ///< (m) the projection may move back at most this, >= 0
  double robot_radius = 0.3;  ///< (m) inflation of the raw map (raw-map constructor only), >= 0
  double path_clearance = 0.5;  ///< (m) extra clearance A* prefers (raw-map constructor only), >= 0

  /// The planner options atrs replan uses: tight solver preset, hard cap factor 1 (a local chain
  /// gets no more than its budget), goal velocity along the path, the braking-aware start
  /// (FrontEndSettings::start_braking_piece), a local A* box.
  static PlannerOptions default_planner_options();
  /// Throws std::invalid_argument naming the bad field.
  void validate() const;
};

struct ReplanResult {
  bool success = false;          ///< a new trajectory was planned and is now the active one
  FrontEndStatus front_end = FrontEndStatus::no_path;
  std::string message;           ///< why the cycle failed (empty on success)
  PlanResult plan;               ///< the local solve (default when the front end failed)
  Problem problem;               ///< the local problem (valid when front_end == ok)
  int segments_initial = 0;      ///< segments of the local problem before any split
  bool start_snapped = false;    ///< A* left from the nearest free voxel (FrontEndResult::start_snapped)
  bool start_braking = false;    ///< the local path begins with the start's braking piece (FrontEndResult::start_braking)
  State start;                   ///< the start state used (after clamping)
  State local_goal;
  bool start_clamped = false;
  double route_s = 0;            ///< progress along the route (m)
  double astar_ms = 0, corridor_ms = 0, solve_ms = 0, inference_ms = 0;
  double total_ms = 0;           ///< wall time of replan()
};

class Replanner {
 public:
  /// From a raw occupancy map (inflated here with options.robot_radius and path_clearance): map
  /// updates are supported. The route: at least two points, start to goal. Throws
  /// std::invalid_argument naming the bad option or input.
  Replanner(const envgen::VoxelMap& raw, std::vector<Eigen::Vector3d> route, ReplannerOptions options = {});
  /// From already inflated maps (no map updates).
  Replanner(PlanningMap map, std::vector<Eigen::Vector3d> route, ReplannerOptions options = {});
  ~Replanner();
  Replanner(Replanner&&) noexcept;
  Replanner& operator=(Replanner&&) noexcept;

  /// One cycle from the current state at `time` (s, non-decreasing across calls). Throws
  /// std::invalid_argument on a non-finite state or time, or a time earlier than the last one.
  ReplanResult replan(const State& state, double time);

  bool has_trajectory() const;
  const Trajectory& trajectory() const;  ///< the active trajectory (empty before the first success)
  double trajectory_start() const;       ///< the time at which it starts
  State reference(double time) const;    ///< state to track at `time` (see the header)
  /// At the route's end, at rest (within tol_p and tol_v).
  bool goal_reached(const State& s, double tol_p = 0.1, double tol_v = 0.05) const;

  /// Sets (occupied = true) or clears the raw voxels whose centres lie in [lo, hi] and recomputes
  /// the inflated maps around them. Throws std::logic_error without a raw map, and
  /// std::invalid_argument on a non-finite or empty box.
  void update_map(const Eigen::Vector3d& lo, const Eigen::Vector3d& hi, bool occupied);
  /// The active trajectory crosses an occupied voxel of the inflated map (sampled every
  /// resolution / 4 along its path from now on, or from its start without `from_time`).
  bool trajectory_blocked(std::optional<double> from_time = std::nullopt) const;

  const PlanningMap& map() const;
  const ReplannerOptions& options() const;
  double route_length() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace atrs
