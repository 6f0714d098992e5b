#pragma once
// atrs::Planner: the deployment API of ATRS (library atrs::planner, `find_package(atrs)`).
//
//   atrs::PlannerOptions opt;
//   opt.method = atrs::PlannerMethod::policy;
//   opt.policy_path = "atrs_policy.pt";                 // exported by `atrs export`
//   atrs::Planner planner(opt);
//   atrs::PlanResult r = planner.plan(problem);          // corridors + durations given
//   atrs::MapPlanResult m = planner.plan(map, start, goal);  // A*, corridors, then the same solve
//
// plan(problem) runs the CADMM solver (solver/include/atrs/solver/cadmm.hpp) through the
// re-splitting decision loop of the paper (Sec. III-B..D; rl/include/atrs/rl/env.hpp): every
// `decision_interval` iterations the method looks at every segment's solver state and may split
// one segment. Methods: none (fixed structure, the paper's "TOP"), heuristic (split the segment
// with the largest residual at 0.5 / 0.5, no inflation), policy (the learned TorchScript policy).
// With `none` the result is exactly CadmmSolver::solve() on the same problem and settings.
//
// The header exposes std and Eigen types only (no LibTorch, oneTBB or nlohmann): the policy and
// the decision loop live behind a pimpl. A Planner is not thread-safe; use one per thread.

#include <memory>
#include <string>
#include <vector>

#include "atrs/envgen/astar.hpp"
#include "atrs/envgen/corridor.hpp"
#include "atrs/envgen/front_end.hpp"
#include "atrs/envgen/maps.hpp"
#include "atrs/envgen/voxel_map.hpp"
#include "atrs/rl/policy.hpp"
#include "atrs/solver/cadmm.hpp"
#include "atrs/solver/json_io.hpp"

namespace atrs {

enum class PlannerMethod {
  none,       ///< fixed structure (TOP): never split
  heuristic,  ///< split the largest-residual segment at every decision step (0.5 / 0.5, no inflation)
  rule,       ///< the fixed re-splitting rule of PlannerOptions::rule (rl::RulePolicy)
  policy,     ///< the learned re-splitting policy (PlannerOptions::policy_path)
};
const char* to_string(PlannerMethod m);
/// Accepts "none" (or "top"), "heuristic", "rule", "policy" (or "atrs"); throws std::invalid_argument.
PlannerMethod planner_method_from_string(const std::string& s);

/// The front end's settings: envgen::FrontEndSettings (atrs/envgen/front_end.hpp), the same
/// struct the ProblemGenerator takes.
using FrontEndSettings = envgen::FrontEndSettings;

struct PlannerOptions {
  PlannerMethod method = PlannerMethod::none;
  std::string policy_path;        ///< TorchScript policy (`atrs export`); required iff method == policy
  CadmmSettings solver;           ///< solver settings; solver.max_iterations is the iteration budget.
                                  ///< For online replanning (local problems that start in motion) or
                                  ///< tight durations, CadmmSettings::tight_durations() is better
  /// method policy only: replace `solver` by the solver settings recorded in the policy file
  /// (`atrs export` records the training run's; a policy's observations depend on them, e.g.
  /// models/atrs_policy_limit.pt was trained on the tight preset without polishing).
  bool solver_from_policy = false;
  int threads = 1;                ///< solver worker threads (0 = all; overrides solver.num_threads);
                                  ///< inference always runs on 1 thread
  // Decision loop; the defaults are those the shipped policy was trained with (configs/train_policy.json).
  int decision_interval = 20;     ///< ADMM iterations per decision step, >= 1
  double gate_threshold = 0.3;    ///< a segment bids for a split when its gate exceeds this, in (-1, 1)
  double n_max_factor = 1.5;      ///< soft segment budget N_max = ceil(n_max_factor * N_0), >= 1
  double hard_cap_factor = 2.0;   ///< no split once N >= ceil(hard_cap_factor * N_max), >= 1
  double min_split_duration = 0.1;  ///< (s) no split that would make a child shorter, >= 0
  /// no split (and no policy call) while the chain's time tightness is below this, in [0, 4]
  /// (rl::EnvSettings::min_time_tightness); 0 = regardless of it; -1 = the gate the policy file
  /// records (rl::TorchScriptPolicy::min_time_tightness; 0 for other methods or a file without one)
  double min_time_tightness = -1.0;
  /// polished: no split of a structure before its first refinement (rl::EnvSettings::split_after_refinement)
  bool split_after_refinement = true;
  /// method policy: where the certificate proves the structure infeasible and the policy bids
  /// nothing, split as the blind rule does (rl::EnvSettings::split_if_infeasible)
  bool split_if_infeasible = true;
  FrontEndSettings front_end;     ///< used by plan(map, start, goal)
  rl::RuleSettings rule;          ///< method rule: the rule (the shipped policy's teacher: configs/train_policy.json demo.rule)

  /// Throws std::invalid_argument naming the bad field.
  void validate() const;
};

struct PlanResult {
  bool success = false;           ///< solved AND the dense feasibility report within tolerances
  SolverStatus status = SolverStatus::unsolved;
  Trajectory trajectory;          ///< physical coefficients, see trajectory.hpp
  CadmmInfo info;                 ///< iterations, residuals, penalties, solver timings
  FeasibilityReport feasibility;  ///< dense re-check of the final trajectory
  int num_splits = 0;
  int iterations = 0;
  std::vector<int> piece_origin;  ///< per trajectory piece: the input segment it descends from
  std::vector<bool> piece_split;  ///< per trajectory piece: true if it was created by a split
  double inference_ms = 0;        ///< time in the method's act() (policy forward passes)
  double solve_ms = 0;            ///< total_ms - inference_ms: solver setup, iterations, splits, observations,
                                  ///< final dense feasibility check
  double total_ms = 0;            ///< wall time of plan(problem)
};

/// Inflated maps the front end plans on. Build once per map (inflation of a 200 x 200 x 5 m map at
/// 0.25 m takes ~1 s), reuse for every plan.
struct PlanningMap {
  envgen::VoxelMap inflated;   ///< obstacles grown by the robot radius: corridors are built on it
  envgen::VoxelMap clearance;  ///< grown by robot radius + path clearance: A* prefers it
  /// Inflates a raw occupancy map. Throws std::invalid_argument naming robot_radius or
  /// path_clearance if it is negative, not finite, or above envgen::kMaxInflationVoxels voxels.
  static PlanningMap from_raw(const envgen::VoxelMap& raw, double robot_radius = 0.3, double path_clearance = 0.5);
  /// Builds one of the paper's maps (envgen::make_map: perlin, forest, maze) and inflates it.
  static PlanningMap from_settings(const envgen::MapSettings& settings, double robot_radius = 0.3,
                                   double path_clearance = 0.5);
};

enum class FrontEndStatus {
  ok,
  start_blocked,    ///< the start lies in an inflated obstacle, no free voxel within two voxels
  goal_blocked,     ///< the goal lies in an inflated obstacle
  no_path,          ///< A* found no path (within its box and expansion cap)
  corridor_failed,  ///< a piece could not get a corridor containing it
};
const char* to_string(FrontEndStatus s);

struct FrontEndResult {
  FrontEndStatus status = FrontEndStatus::no_path;
  Problem problem;                       ///< valid iff status == ok
  std::vector<Eigen::Vector3d> path;     ///< shortened front-end path (start ... goal)
  long expansions = 0;                   ///< A* node expansions
  bool start_snapped = false;            ///< the start was in an inflated obstacle voxel: A* left from the
                                         ///< nearest free voxel (within two), the path from the start
  bool start_braking = false;             ///< the path begins with the start's braking piece
                                         ///< (FrontEndSettings::start_braking_piece)
  double astar_ms = 0;                   ///< A*, shortening and piece splitting
  double corridor_ms = 0;                ///< corridors and durations
  std::string message;                   ///< detail when status != ok
};

/// Map -> problem: the front end alone (see FrontEndSettings). start.v / start.a may be non-zero
/// (online replanning from the current state); the goal state is used as given.
FrontEndResult build_problem(const PlanningMap& map, const State& start, const State& goal,
                             const FrontEndSettings& settings = {});

struct MapPlanResult {
  bool success = false;  ///< front end ok and plan.success
  FrontEndResult front_end;
  PlanResult plan;       ///< empty unless front_end.status == ok
};

class Planner {
 public:
  /// Validates the options and loads the policy. Throws std::invalid_argument naming the bad
  /// option or the policy file and what is wrong with it.
  explicit Planner(PlannerOptions options = {});
  ~Planner();
  Planner(Planner&&) noexcept;
  Planner& operator=(Planner&&) noexcept;

  const PlannerOptions& options() const;
  /// The solver settings plan() uses (options().solver, or the policy's with solver_from_policy).
  const CadmmSettings& solver_settings() const;

  /// Solves a problem. Throws ProblemError / std::invalid_argument naming the bad field.
  PlanResult plan(const Problem& problem);
  /// Front end (build_problem with options().front_end) and solve.
  MapPlanResult plan(const PlanningMap& map, const State& start, const State& goal);

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

/// Samples of p, v, a and jerk at t = k / rate_hz, k = 0, 1, ... while t <= duration (the time
/// column is exactly uniform; the end point is included only if it falls on the grid).
/// CSV header: t,px,py,pz,vx,vy,vz,ax,ay,az,jx,jy,jz. Throws std::invalid_argument if
/// rate_hz is not finite and positive.
std::string trajectory_to_csv(const Trajectory& traj, double rate_hz);
/// Writes trajectory_to_csv / trajectory_to_json (format atrs-trajectory/1, docs/FORMATS.md).
void write_trajectory_csv(const std::string& path, const Trajectory& traj, double rate_hz);
void write_trajectory_json(const std::string& path, const Trajectory& traj);

/// The part of a trajectory between global times t0 < t1 (clamped to [0, duration]) as a new
/// trajectory starting at time 0 (pieces cut at t0, t1 and re-expanded around their new start).
Trajectory slice_trajectory(const Trajectory& traj, double t0, double t1);
/// p, v, a of the trajectory at global time t (clamped).
State state_at(const Trajectory& traj, double t);

}  // namespace atrs
