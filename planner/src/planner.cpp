#include "atrs/planner.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <optional>
#include <stdexcept>

#include "atrs/rl/env.hpp"
#include "atrs/rl/policy.hpp"
#ifdef ATRS_PLANNER_WITH_TORCH
#include "atrs/rl/torchscript_policy.hpp"
#endif

namespace atrs {

namespace {

using Clock = std::chrono::steady_clock;
double ms_since(Clock::time_point t0) { return std::chrono::duration<double, std::milli>(Clock::now() - t0).count(); }

// Physical coefficients of piece c re-expanded around local time a: c'_k = sum_{j>=k} C(j,k) c_j a^(j-k).
Coeffs shift_coeffs(const Coeffs& c, double a) {
  Coeffs out = Coeffs::Zero();
  static const double binom[6][6] = {{1, 0, 0, 0, 0, 0},  {1, 1, 0, 0, 0, 0},  {1, 2, 1, 0, 0, 0},
                                     {1, 3, 3, 1, 0, 0},  {1, 4, 6, 4, 1, 0},  {1, 5, 10, 10, 5, 1}};
  for (int k = 0; k < kNumCoeffs; ++k)
    for (int j = k; j < kNumCoeffs; ++j) out.row(k) += binom[j][k] * std::pow(a, j - k) * c.row(j);
  return out;
}


}  // namespace

const char* to_string(PlannerMethod m) {
  switch (m) {
    case PlannerMethod::none: return "none";
    case PlannerMethod::heuristic: return "heuristic";
    case PlannerMethod::rule: return "rule";
    case PlannerMethod::policy: return "policy";
  }
  return "?";
}

PlannerMethod planner_method_from_string(const std::string& s) {
  if (s == "none" || s == "top") return PlannerMethod::none;
  if (s == "heuristic") return PlannerMethod::heuristic;
  if (s == "rule") return PlannerMethod::rule;
  if (s == "policy" || s == "atrs") return PlannerMethod::policy;
  throw std::invalid_argument("planner method '" + s + "': expected none (top), heuristic, rule or policy (atrs)");
}

const char* to_string(FrontEndStatus s) {
  switch (s) {
    case FrontEndStatus::ok: return "ok";
    case FrontEndStatus::start_blocked: return "start_blocked";
    case FrontEndStatus::goal_blocked: return "goal_blocked";
    case FrontEndStatus::no_path: return "no_path";
    case FrontEndStatus::corridor_failed: return "corridor_failed";
  }
  return "?";
}

void PlannerOptions::validate() const {
  auto bad = [](const std::string& f, const std::string& why) { throw std::invalid_argument("planner." + f + ": " + why); };
  if (method == PlannerMethod::policy && policy_path.empty()) bad("policy_path", "required by method policy");
  if (method != PlannerMethod::policy && !policy_path.empty())
    bad("policy_path", std::string("given, but method is ") + to_string(method) + " (set method = policy)");
  if (solver_from_policy && method != PlannerMethod::policy) bad("solver_from_policy", "needs method policy");
  if (threads < 0) bad("threads", "must be >= 0");
  if (decision_interval < 1) bad("decision_interval", "must be >= 1");
  if (!(gate_threshold > -1 && gate_threshold < 1)) bad("gate_threshold", "must be in (-1, 1)");
  if (!(n_max_factor >= 1)) bad("n_max_factor", "must be >= 1");
  if (!(hard_cap_factor >= 1)) bad("hard_cap_factor", "must be >= 1");
  if (!(min_split_duration >= 0)) bad("min_split_duration", "must be >= 0");
  if (!(min_time_tightness == -1 || (min_time_tightness >= 0 && min_time_tightness <= 4)))
    bad("min_time_tightness", "must be -1 (the policy's) or in [0, 4]");
  try {
    rule.validate();
  } catch (const std::invalid_argument& e) {
    throw std::invalid_argument(std::string("planner.") + e.what());  // "planner.rule.<field>: ..."
  }
  front_end.validate("planner.front_end");
  solver.validate();
}

PlanningMap PlanningMap::from_raw(const envgen::VoxelMap& raw, double robot_radius, double path_clearance) {
  // Finite, >= 0 and within the inflation cap at this resolution (envgen::kMaxInflationVoxels).
  envgen::check_inflation_radius(robot_radius, raw.resolution(), "robot_radius");
  envgen::check_inflation_radius(path_clearance, raw.resolution(), "path_clearance");
  PlanningMap m;
  m.inflated = raw.inflated(robot_radius);
  m.clearance = path_clearance > 0 ? m.inflated.inflated(path_clearance) : m.inflated;
  return m;
}

PlanningMap PlanningMap::from_settings(const envgen::MapSettings& settings, double robot_radius, double path_clearance) {
  settings.validate();
  return from_raw(envgen::make_map(settings), robot_radius, path_clearance);
}

FrontEndResult build_problem(const PlanningMap& map, const State& start, const State& goal,
                             const FrontEndSettings& st) {
  FrontEndResult out;
  const auto t0 = Clock::now();
  // A trajectory that grazes a corridor face can be inside an inflated obstacle *voxel* (corridors
  // exclude obstacle voxel centres, not whole voxels): A* then leaves from the nearest free voxel
  // within two voxels, and the path still starts at the start.
  Eigen::Vector3d search_start = start.p;
  if (map.inflated.occupied_at(start.p)) {
    const Eigen::Vector3i v0 = map.inflated.voxel_of(start.p);
    double best = 1e300;
    for (int dz = -2; dz <= 2; ++dz)
      for (int dy = -2; dy <= 2; ++dy)
        for (int dx = -2; dx <= 2; ++dx) {
          const Eigen::Vector3i v = v0 + Eigen::Vector3i(dx, dy, dz);
          if (!map.inflated.in_bounds(v.x(), v.y(), v.z()) || map.inflated.occupied(v.x(), v.y(), v.z())) continue;
          const Eigen::Vector3d c = map.inflated.center(v.x(), v.y(), v.z());
          if ((c - start.p).norm() < best) best = (c - start.p).norm(), search_start = c;
        }
    if (best == 1e300) {
      out.status = FrontEndStatus::start_blocked;
      out.message = "start in an inflated obstacle (no free voxel within two voxels) or outside the map";
      return out;
    }
    out.start_snapped = true;
  }
  if (map.inflated.occupied_at(goal.p)) {
    out.status = FrontEndStatus::goal_blocked;
    out.message = "goal in an inflated obstacle or outside the map";
    return out;
  }
  // A* on the clearance map if it can (as atrs generate does: wider corridors, fewer short
  // pieces), else on the inflated map; first both within the search box, then both on the whole
  // map (a clearance search of the whole map that finds nothing costs ~0.4 s on a 200 m map, where
  // the inflated map often has a path in the box). Then line-of-sight shortening; the path
  // starts at `from`.
  auto front_path = [&](const Eigen::Vector3d& search_from, const Eigen::Vector3d& from, long& expansions,
                        std::vector<Eigen::Vector3d>& pieces) {
    const bool use_clearance = !map.clearance.occupied_at(search_from) && !map.clearance.occupied_at(goal.p);
    envgen::AStarSettings in_box = st.astar, whole = st.astar;
    in_box.whole_map_fallback = false;
    whole.search_margin = map.inflated.extent().maxCoeff() + 1.0;  // the box is then the whole map
    envgen::AStarResult path;
    const envgen::VoxelMap* planning = nullptr;
    for (const envgen::AStarSettings* as : {&in_box, &whole}) {
      if (as == &whole && !st.astar.whole_map_fallback) break;
      for (const envgen::VoxelMap* m : {&map.clearance, &map.inflated}) {
        if (m == &map.clearance && !use_clearance) continue;
        path = envgen::astar(*m, search_from, goal.p, *as);
        expansions += path.expansions;
        if (path.found) {
          planning = m;
          break;
        }
      }
      if (planning) break;
    }
    if (!planning) return false;
    pieces = envgen::shortened_pieces(*planning, map.inflated, path.path, st.min_piece_length);
    pieces.front() = from;
    return true;
  };
  if (!front_path(search_start, start.p, out.expansions, out.path)) {
    out.status = FrontEndStatus::no_path;
    out.message = "A* found no path (" + std::to_string(out.expansions) + " expansions)";
    out.astar_ms = ms_since(t0);
    return out;
  }
  std::vector<Eigen::Vector3d> knots = envgen::split_long_pieces(out.path, st.max_piece_length);
  // Braking-aware start (FrontEndSettings::start_braking_piece): if the straight stop from the
  // start leaves the first corridor, the path begins with the stop itself.
  std::optional<Polytope> first_corridor;
  double first_corridor_ms = 0;  // counted with the corridors, not with A*
  if (st.start_braking_piece && start.v.norm() > 0 && knots.size() >= 2) {
    const double a_b = st.accel_factor * st.limits.a_max;
    const double speed = std::min(start.v.norm(), st.limits.v_max);
    const double d = std::max(speed * speed / (2 * a_b), 2 * map.inflated.resolution());
    const Eigen::Vector3d p_b = start.p + d * start.v.normalized();
    const auto tc = Clock::now();
    try {
      first_corridor = envgen::segment_corridor(map.inflated, knots[0], knots[1], st.corridor);
    } catch (const std::runtime_error&) {
      // reported by the corridor loop below
    }
    first_corridor_ms = ms_since(tc);
    const bool inside = first_corridor && first_corridor->contains(p_b);
    std::vector<Eigen::Vector3d> rest;
    long more = 0;
    if (!inside && !map.inflated.occupied_at(p_b) && map.inflated.segment_free(start.p, p_b) &&
        (goal.p - p_b).norm() > d && front_path(p_b, p_b, more, rest)) {
      std::vector<Eigen::Vector3d> path{start.p};
      path.insert(path.end(), rest.begin(), rest.end());
      out.path = std::move(path);
      knots = envgen::split_long_pieces(out.path, st.max_piece_length);
      first_corridor.reset();
      out.start_braking = true;
    }
    out.expansions += more;
  }
  out.astar_ms = ms_since(t0) - first_corridor_ms;

  const auto t1 = Clock::now();
  State local_goal = goal;
  if (st.goal_velocity_along_path && knots.size() >= 2) {
    const Eigen::Vector3d last = knots[knots.size() - 1] - knots[knots.size() - 2];
    if (last.norm() > 0) local_goal.v = goal.v.norm() * last.normalized();
  }
  try {
    out.problem = envgen::problem_through(knots, start, local_goal, map.inflated, st,
                                          first_corridor ? &*first_corridor : nullptr);
  } catch (const std::runtime_error& e) {
    out.status = FrontEndStatus::corridor_failed;
    out.message = e.what();
    out.corridor_ms = ms_since(t1) + first_corridor_ms;
    return out;
  }
  out.corridor_ms = ms_since(t1) + first_corridor_ms;
  try {
    validate(out.problem);
  } catch (const ProblemError& e) {
    out.status = FrontEndStatus::corridor_failed;
    out.message = e.what();
    return out;
  }
  out.status = FrontEndStatus::ok;
  return out;
}

struct Planner::Impl {
  PlannerOptions opt;
  rl::EnvSettings env;
  std::unique_ptr<rl::Policy> builtin;  // none, heuristic, rule (rl::make_builtin_policy)
#ifdef ATRS_PLANNER_WITH_TORCH
  std::unique_ptr<rl::TorchScriptPolicy> learned;
#endif
  rl::Policy* policy = nullptr;
};

Planner::Planner(PlannerOptions options) : impl_(std::make_unique<Impl>()) {
  Impl& I = *impl_;
  options.validate();
  I.opt = std::move(options);
  I.env.solver = I.opt.solver;
  I.env.solver.num_threads = I.opt.threads;
  I.env.decision_interval = I.opt.decision_interval;
  I.env.gate_threshold = I.opt.gate_threshold;
  I.env.n_max_factor = I.opt.n_max_factor;
  I.env.hard_cap_factor = I.opt.hard_cap_factor;
  I.env.min_split_duration = I.opt.min_split_duration;
  I.env.min_time_tightness = std::max(0.0, I.opt.min_time_tightness);
  I.env.split_after_refinement = I.opt.split_after_refinement;
  I.env.validate();
  switch (I.opt.method) {
    case PlannerMethod::none:
    case PlannerMethod::heuristic:
    case PlannerMethod::rule:
      I.builtin = rl::make_builtin_policy(to_string(I.opt.method), I.opt.rule);
      I.policy = I.builtin.get();
      break;
    case PlannerMethod::policy:
#ifdef ATRS_PLANNER_WITH_TORCH
      rl::set_network_threads(1);
      I.learned = std::make_unique<rl::TorchScriptPolicy>(I.opt.policy_path);
      I.policy = I.learned.get();
      I.env.split_if_infeasible = I.opt.split_if_infeasible;
      if (I.opt.min_time_tightness < 0) I.env.min_time_tightness = I.learned->min_time_tightness().value_or(0.0);
      if (I.opt.solver_from_policy) {
        const std::optional<CadmmSettings> trained = I.learned->training_solver();
        if (!trained)
          throw std::invalid_argument("planner.solver_from_policy: " + I.opt.policy_path +
                                      " records no training solver settings (exported before they were recorded)");
        I.env.solver = *trained;
        I.env.solver.num_threads = I.opt.threads;
        I.env.validate();
      }
      // TorchScript's profiling executor optimizes the graph over the first calls (the first takes
      // milliseconds): warm up here so that the first plan() is not the slow one.
      for (int k = 0; k < 3; ++k) I.policy->act(std::vector<rl::Observation>(4, rl::Observation{}));
#else
      throw std::invalid_argument("planner.method: policy needs ATRS built with LibTorch (ATRS_WITH_TORCH)");
#endif
      break;
  }
}

Planner::~Planner() = default;
Planner::Planner(Planner&&) noexcept = default;
Planner& Planner::operator=(Planner&&) noexcept = default;

const PlannerOptions& Planner::options() const { return impl_->opt; }
const CadmmSettings& Planner::solver_settings() const { return impl_->env.solver; }

PlanResult Planner::plan(const Problem& problem) {
  Impl& I = *impl_;
#ifdef ATRS_PLANNER_WITH_TORCH
  // LibTorch's intra-op pool size is per calling thread: set it in whichever thread plans.
  thread_local bool threads_set = false;
  if (I.learned && !threads_set) {
    rl::set_network_threads(1);
    threads_set = true;
  }
#endif
  const auto t0 = Clock::now();
  PlanResult r;
  rl::ResplitEnv env(problem, 0, I.env);  // validates the problem (throws ProblemError)
  r.piece_origin.resize(static_cast<size_t>(problem.num_segments()));
  for (int i = 0; i < problem.num_segments(); ++i) r.piece_origin[static_cast<size_t>(i)] = i;
  r.piece_split.assign(r.piece_origin.size(), false);
  double inference = 0;
  while (!env.done()) {
    std::vector<rl::Action> actions(static_cast<size_t>(env.num_segments()), rl::kNoSplitAction);
    if (env.splits_allowed()) {  // otherwise the actions are ignored: the policy is not asked
      const auto ti = Clock::now();
      actions = I.policy->act(env.observations());
      inference += ms_since(ti);
    }
    const rl::StepResult s = env.step(actions);
    if (s.split) {
      const auto i = static_cast<size_t>(*s.split);
      r.piece_origin.insert(r.piece_origin.begin() + static_cast<long>(i) + 1, r.piece_origin[i]);
      r.piece_split[i] = true;
      r.piece_split.insert(r.piece_split.begin() + static_cast<long>(i) + 1, true);
      ++r.num_splits;
    }
  }
  CadmmResult cr = env.solver().result();
  r.total_ms = ms_since(t0);
  r.success = cr.success;
  r.status = cr.info.status;
  r.trajectory = std::move(cr.trajectory);
  r.info = cr.info;
  r.feasibility = cr.feasibility;
  r.iterations = cr.info.iterations;
  r.inference_ms = inference;
  r.solve_ms = r.total_ms - inference;
  return r;
}

MapPlanResult Planner::plan(const PlanningMap& map, const State& start, const State& goal) {
  MapPlanResult out;
  out.front_end = build_problem(map, start, goal, impl_->opt.front_end);
  if (out.front_end.status != FrontEndStatus::ok) return out;
  out.plan = plan(out.front_end.problem);
  out.success = out.plan.success;
  return out;
}

std::string trajectory_to_csv(const Trajectory& traj, double rate_hz) {
  if (!(std::isfinite(rate_hz) && rate_hz > 0))
    throw std::invalid_argument("rate_hz: must be finite and positive (got " + std::to_string(rate_hz) + ")");
  std::string out = "t,px,py,pz,vx,vy,vz,ax,ay,az,jx,jy,jz\n";
  const double T = traj.total_duration();
  // k / rate, not a running sum, so that the time column is exactly uniform; 1e-9 keeps an end
  // point that lies on the grid despite rounding.
  const long n = static_cast<long>(std::floor(T * rate_hz + 1e-9));
  char row[512];
  for (long k = 0; k <= n; ++k) {
    const double t = static_cast<double>(k) / rate_hz;
    const Vec3 p = traj.evaluate(t, 0), v = traj.evaluate(t, 1), a = traj.evaluate(t, 2), j = traj.evaluate(t, 3);
    std::snprintf(row, sizeof row, "%.9g,%.9g,%.9g,%.9g,%.9g,%.9g,%.9g,%.9g,%.9g,%.9g,%.9g,%.9g,%.9g\n", t, p.x(),
                  p.y(), p.z(), v.x(), v.y(), v.z(), a.x(), a.y(), a.z(), j.x(), j.y(), j.z());
    out += row;
  }
  return out;
}

void write_trajectory_csv(const std::string& path, const Trajectory& traj, double rate_hz) {
  write_text_file(path, trajectory_to_csv(traj, rate_hz));
}

void write_trajectory_json(const std::string& path, const Trajectory& traj) {
  write_text_file(path, trajectory_to_json(traj, 1) + "\n");
}

Trajectory slice_trajectory(const Trajectory& traj, double t0, double t1) {
  const double T = traj.total_duration();
  t0 = std::clamp(t0, 0.0, T);
  t1 = std::clamp(t1, t0, T);
  std::vector<TrajectoryPiece> pieces;
  const std::vector<double> knots = traj.knot_times();
  for (int i = 0; i < traj.num_segments(); ++i) {
    const double a = std::max(t0, knots[static_cast<size_t>(i)]);
    const double b = std::min(t1, knots[static_cast<size_t>(i) + 1]);
    if (b - a <= 1e-12) continue;
    TrajectoryPiece p;
    p.duration = b - a;
    p.coeffs = shift_coeffs(traj.pieces()[static_cast<size_t>(i)].coeffs, a - knots[static_cast<size_t>(i)]);
    pieces.push_back(p);
  }
  return Trajectory(std::move(pieces));
}

State state_at(const Trajectory& traj, double t) {
  State s;
  s.p = traj.evaluate(t, 0);
  s.v = traj.evaluate(t, 1);
  s.a = traj.evaluate(t, 2);
  return s;
}

}  // namespace atrs
