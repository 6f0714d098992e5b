// atrs::Replanner (replanner.hpp): the receding-horizon cycle of `atrs replan`, as a library.
#include "atrs/replanner.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <stdexcept>
#include <string>
#include <utility>

#include <Eigen/Geometry>

namespace atrs {

namespace {

using Clock = std::chrono::steady_clock;
double ms_since(Clock::time_point t0) { return std::chrono::duration<double, std::milli>(Clock::now() - t0).count(); }

/// Polyline with arc-length parametrization.
struct Route {
  std::vector<Eigen::Vector3d> p;
  std::vector<double> s;

  explicit Route(std::vector<Eigen::Vector3d> pts) : p(std::move(pts)), s(p.size(), 0.0) {
    for (std::size_t i = 1; i < p.size(); ++i) s[i] = s[i - 1] + (p[i] - p[i - 1]).norm();
  }
  double length() const { return s.back(); }
  Eigen::Vector3d tangent(double x) const {
    x = std::clamp(x, 0.0, length());
    std::size_t i = static_cast<std::size_t>(std::upper_bound(s.begin(), s.end(), x) - s.begin());
    i = std::clamp<std::size_t>(i, 1, p.size() - 1);
    const Eigen::Vector3d d = p[i] - p[i - 1];
    return d.norm() > 0 ? Eigen::Vector3d(d.normalized()) : Eigen::Vector3d::UnitX();
  }
  Eigen::Vector3d at(double x) const {
    x = std::clamp(x, 0.0, length());
    const std::size_t i = static_cast<std::size_t>(std::upper_bound(s.begin(), s.end(), x) - s.begin());
    if (i >= p.size()) return p.back();
    const double L = s[i] - s[i - 1];
    return L > 0 ? Eigen::Vector3d(p[i - 1] + (x - s[i - 1]) / L * (p[i] - p[i - 1])) : p[i];
  }
  /// Arc length of the closest route point to q among arc lengths in [lo, hi].
  double project(const Eigen::Vector3d& q, double lo, double hi) const {
    double best_s = lo, best_d = 1e300;
    for (std::size_t i = 1; i < p.size(); ++i) {
      if (s[i] < lo || s[i - 1] > hi) continue;
      const Eigen::Vector3d d = p[i] - p[i - 1];
      const double L2 = d.squaredNorm();
      double u = L2 > 0 ? (q - p[i - 1]).dot(d) / L2 : 0.0;
      u = std::clamp(u, 0.0, 1.0);
      const double dist = (p[i - 1] + u * d - q).norm();
      const double si = std::clamp(s[i - 1] + u * (s[i] - s[i - 1]), lo, hi);
      if (dist < best_d) best_d = dist, best_s = si;
    }
    return best_s;
  }
};

bool finite(const State& s) { return s.p.allFinite() && s.v.allFinite() && s.a.allFinite(); }

}  // namespace

PlannerOptions ReplannerOptions::default_planner_options() {
  PlannerOptions p;
  p.solver = CadmmSettings::tight_durations();
  p.hard_cap_factor = 1.0;
  p.front_end.duration_floor.min_duration = 0.05;
  p.front_end.goal_velocity_along_path = true;
  p.front_end.start_braking_piece = true;
  // Local A*: a small box around start and goal and a bounded search keep the latency bounded.
  p.front_end.astar.search_margin = 5.0;
  p.front_end.astar.max_expansions = 400000;
  return p;
}

void ReplannerOptions::validate() const {
  planner.validate();
  auto bad = [](const char* f, const char* why) { throw std::invalid_argument(std::string("replanner.") + f + ": " + why); };
  if (!(horizon > 0 && std::isfinite(horizon))) bad("horizon", "must be finite and positive");
  if (!std::isfinite(end_speed)) bad("end_speed", "must be finite (< 0: the cruise speed)");
  if (!(backtrack >= 0 && std::isfinite(backtrack))) bad("backtrack", "must be finite and >= 0");
  if (!(robot_radius >= 0 && std::isfinite(robot_radius))) bad("robot_radius", "must be finite and >= 0");
  if (!(path_clearance >= 0 && std::isfinite(path_clearance))) bad("path_clearance", "must be finite and >= 0");
}

struct Replanner::Impl {
  ReplannerOptions opt;
  PlanningMap map;
  std::optional<envgen::VoxelMap> raw;
  Route route;
  Planner planner;
  Trajectory active;
  bool has_active = false;
  double active_t0 = 0, last_time = -INFINITY, s_cur = 0;

  Impl(ReplannerOptions o, PlanningMap m, std::vector<Eigen::Vector3d> pts)
      : opt((o.validate(), std::move(o))), map(std::move(m)), route(check_route(std::move(pts))), planner(opt.planner) {}

  static std::vector<Eigen::Vector3d> check_route(std::vector<Eigen::Vector3d> pts) {
    if (pts.size() < 2) throw std::invalid_argument("route: at least two points (start and goal) are required");
    for (std::size_t i = 0; i < pts.size(); ++i)
      if (!pts[i].allFinite()) throw std::invalid_argument("route[" + std::to_string(i) + "]: not finite");
    return pts;
  }
};

Replanner::Replanner(const envgen::VoxelMap& raw, std::vector<Eigen::Vector3d> route, ReplannerOptions options) {
  options.validate();
  PlanningMap m = PlanningMap::from_raw(raw, options.robot_radius, options.path_clearance);
  impl_ = std::make_unique<Impl>(std::move(options), std::move(m), std::move(route));
  impl_->raw = raw;
}

Replanner::Replanner(PlanningMap map, std::vector<Eigen::Vector3d> route, ReplannerOptions options)
    : impl_(std::make_unique<Impl>(std::move(options), std::move(map), std::move(route))) {}

Replanner::~Replanner() = default;
Replanner::Replanner(Replanner&&) noexcept = default;
Replanner& Replanner::operator=(Replanner&&) noexcept = default;

ReplanResult Replanner::replan(const State& state, double time) {
  Impl& I = *impl_;
  if (!finite(state)) throw std::invalid_argument("replan.state: not finite");
  if (!std::isfinite(time)) throw std::invalid_argument("replan.time: not finite");
  if (time < I.last_time) throw std::invalid_argument("replan.time: earlier than the previous cycle's");
  I.last_time = time;
  const auto t0 = Clock::now();
  ReplanResult res;
  const PlannerOptions& popt = I.opt.planner;
  const Route& route = I.route;
  I.s_cur = std::max(I.s_cur, route.project(state.p, I.s_cur - I.opt.backtrack, I.s_cur + I.opt.horizon));
  res.route_s = I.s_cur;
  const double s_goal = std::min(I.s_cur + I.opt.horizon, route.length());
  const double end_speed =
      I.opt.end_speed >= 0 ? I.opt.end_speed : popt.front_end.speed_factor * popt.front_end.limits.v_max;
  State g;
  g.p = route.at(s_goal);
  const double brake = popt.front_end.accel_factor * popt.front_end.limits.a_max;
  g.v = std::min(end_speed, std::sqrt(2 * brake * std::max(0.0, route.length() - s_goal))) * route.tangent(s_goal);
  res.local_goal = g;
  State x0 = state;
  const double vmax = popt.front_end.limits.v_max, amax = popt.front_end.limits.a_max;
  if (x0.v.norm() > vmax) x0.v *= 0.999 * vmax / x0.v.norm(), res.start_clamped = true;
  if (x0.a.norm() > amax) x0.a *= 0.999 * amax / x0.a.norm(), res.start_clamped = true;
  res.start = x0;
  // The local A* box also covers the route from here to the local goal, which holds a path: a
  // winding route (a maze) otherwise leaves the start/goal box and the whole map is searched.
  FrontEndSettings fe_settings = popt.front_end;
  Eigen::AlignedBox3d cover(route.at(I.s_cur));
  cover.extend(g.p);
  for (std::size_t i = 0; i < route.p.size(); ++i)
    if (route.s[i] > I.s_cur && route.s[i] < s_goal) cover.extend(route.p[i]);
  fe_settings.astar.cover_lo = cover.min();
  fe_settings.astar.cover_hi = cover.max();
  const FrontEndResult fe = build_problem(I.map, x0, g, fe_settings);
  res.front_end = fe.status;
  res.astar_ms = fe.astar_ms;
  res.corridor_ms = fe.corridor_ms;
  res.segments_initial = fe.problem.num_segments();
  res.start_snapped = fe.start_snapped;
  res.start_braking = fe.start_braking;
  if (fe.status == FrontEndStatus::ok) {
    res.problem = fe.problem;
    res.plan = I.planner.plan(fe.problem);
    res.solve_ms = res.plan.solve_ms;
    res.inference_ms = res.plan.inference_ms;
    res.success = res.plan.success;
    if (!res.success) res.message = std::string("solve: ") + to_string(res.plan.status) + " without success";
  } else {
    res.message = std::string("front end: ") + to_string(fe.status) + (fe.message.empty() ? "" : ": " + fe.message);
  }
  if (res.success) {
    I.active = res.plan.trajectory;
    I.active_t0 = time;
    I.has_active = true;
  }
  res.total_ms = ms_since(t0);
  return res;
}

bool Replanner::has_trajectory() const { return impl_->has_active; }
const Trajectory& Replanner::trajectory() const { return impl_->active; }
double Replanner::trajectory_start() const { return impl_->active_t0; }

State Replanner::reference(double time) const {
  const Impl& I = *impl_;
  if (!I.has_active) {
    State s;
    s.p = I.route.p.front();
    return s;
  }
  return state_at(I.active, std::clamp(time - I.active_t0, 0.0, I.active.total_duration()));
}

bool Replanner::goal_reached(const State& s, double tol_p, double tol_v) const {
  return (s.p - impl_->route.p.back()).norm() < tol_p && s.v.norm() < tol_v;
}

void Replanner::update_map(const Eigen::Vector3d& lo, const Eigen::Vector3d& hi, bool occupied) {
  Impl& I = *impl_;
  if (!I.raw) throw std::logic_error("Replanner::update_map: built from inflated maps only (use the raw-map constructor)");
  if (!lo.allFinite() || !hi.allFinite() || !(hi.array() >= lo.array()).all())
    throw std::invalid_argument("update_map: the box needs finite corners with hi >= lo");
  envgen::VoxelMap& raw = *I.raw;
  const double res = raw.resolution();
  // Voxels whose centres lie in [lo, hi].
  // Indices clamped to just outside the grid in floating point first: a box corner far away
  // cannot overflow the conversion to int.
  const Eigen::Vector3i n(raw.nx() - 1, raw.ny() - 1, raw.nz() - 1);
  Eigen::Vector3i a, b;
  for (int d = 0; d < 3; ++d) {
    const double lo_i = std::ceil((lo[d] - raw.origin()[d]) / res - 0.5 - 1e-9);
    const double hi_i = std::floor((hi[d] - raw.origin()[d]) / res - 0.5 + 1e-9);
    a[d] = static_cast<int>(std::clamp(lo_i, -1.0, n[d] + 1.0));
    b[d] = static_cast<int>(std::clamp(hi_i, -1.0, n[d] + 1.0));
  }
  a = a.cwiseMax(Eigen::Vector3i::Zero());
  b = b.cwiseMin(n);
  if ((b.array() < a.array()).any()) return;  // the box holds no voxel centre
  for (int k = a.z(); k <= b.z(); ++k)
    for (int j = a.y(); j <= b.y(); ++j)
      for (int i = a.x(); i <= b.x(); ++i) raw.set(i, j, k, occupied);
  // Inflated: changes within robot_radius of the box; clearance: within robot_radius + clearance.
  const int ri = static_cast<int>(std::floor(I.opt.robot_radius / res + 1e-9)) + 1;
  const int rc = static_cast<int>(std::floor(I.opt.path_clearance / res + 1e-9)) + 1;
  raw.inflate_region(I.opt.robot_radius, a - Eigen::Vector3i::Constant(ri), b + Eigen::Vector3i::Constant(ri), I.map.inflated);
  if (I.opt.path_clearance > 0)
    I.map.inflated.inflate_region(I.opt.path_clearance, a - Eigen::Vector3i::Constant(ri + rc),
                                  b + Eigen::Vector3i::Constant(ri + rc), I.map.clearance);
  else
    I.map.clearance = I.map.inflated;
}

bool Replanner::trajectory_blocked(std::optional<double> from_time) const {
  const Impl& I = *impl_;
  if (!I.has_active) return false;
  const double T = I.active.total_duration();
  const double t_begin = from_time ? std::clamp(*from_time - I.active_t0, 0.0, T) : 0.0;
  const double step = 0.25 * I.map.inflated.resolution() / std::max(0.1, I.opt.planner.front_end.limits.v_max);
  for (double t = t_begin; t <= T + 1e-12; t += step)
    if (I.map.inflated.occupied_at(I.active.position(std::min(t, T)))) return true;
  return false;
}

const PlanningMap& Replanner::map() const { return impl_->map; }
const ReplannerOptions& Replanner::options() const { return impl_->opt; }
double Replanner::route_length() const { return impl_->route.length(); }

}  // namespace atrs
