// Python bindings (pybind11), module `atrs`: problem sets, the CADMM solver with its step/split
// API and per-segment metrics, the re-splitting environment (so that a Python policy can drive
// the re-splitting), the built-in and TorchScript policies, the Planner, point clouds, and
// trajectories sampled as NumPy arrays. C++ errors that name a field (std::invalid_argument,
// atrs::JsonError, atrs::ProblemError) arrive as ValueError with the same message.
#include <pybind11/eigen.h>
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <cmath>
#include <memory>
#include <optional>
#include <sstream>
#include <string>
#include <vector>

#include "atrs/envgen/point_cloud.hpp"
#include "atrs/planner.hpp"
#include "atrs/replanner.hpp"
#include "atrs/rl/env.hpp"
#include "atrs/rl/policy.hpp"
#include "atrs/rl/torchscript_policy.hpp"
#include "atrs/solver/cadmm.hpp"
#include "atrs/solver/json_io.hpp"

namespace py = pybind11;
using namespace atrs;

namespace {

constexpr long kMaxSampleRows = 10'000'000;  ///< rows of Trajectory.sample (104 bytes each)

/// (M, 13) array: t, p (3), v (3), a (3), jerk (3) at t = k / rate_hz while t <= duration.
py::array_t<double> sample(const Trajectory& traj, double rate_hz) {
  if (!(rate_hz > 0) || !std::isfinite(rate_hz)) throw std::invalid_argument("rate_hz: must be finite and positive");
  const double T = traj.total_duration();
  const double rows = std::floor(T * rate_hz + 1e-9) + 1;
  if (!(rows <= kMaxSampleRows))
    throw std::invalid_argument("rate_hz: " + std::to_string(rate_hz) + " Hz over " + std::to_string(T) +
                                " s gives more than the cap of " + std::to_string(kMaxSampleRows) + " samples");
  const long m = static_cast<long>(rows);
  py::array_t<double> out({m, 13L});
  auto a = out.mutable_unchecked<2>();
  for (long k = 0; k < m; ++k) {
    const double t = static_cast<double>(k) / rate_hz;
    a(k, 0) = t;
    for (int r = 0; r < 4; ++r) {
      const Vec3 v = traj.evaluate(t, r);
      for (int d = 0; d < 3; ++d) a(k, 1 + 3 * r + d) = v[d];
    }
  }
  return out;
}

py::dict info_dict(const CadmmInfo& in) {
  py::dict d;
  d["status"] = std::string(to_string(in.status));
  d["iterations"] = in.iterations;
  d["num_segments"] = in.num_segments;
  d["num_splits"] = in.num_splits;
  d["primal_residual"] = in.primal_residual;
  d["dual_residual"] = in.dual_residual;
  d["energy"] = in.energy;
  d["lower_bound"] = in.lower_bound;
  d["relative_gap"] = in.relative_gap;
  d["sample_violation"] = in.sample_violation;
  d["refined"] = in.refined;
  d["setup_time"] = in.setup_time;
  d["solve_time"] = in.solve_time;
  d["message"] = in.message;
  return d;
}

/// Per-segment metrics as a dict of (N,) arrays.
py::dict metrics_dict(const std::vector<SegmentMetrics>& ms) {
  const auto n = static_cast<py::ssize_t>(ms.size());
  auto col = [&](double SegmentMetrics::*f) {
    py::array_t<double> a(n);
    auto v = a.mutable_unchecked<1>();
    for (py::ssize_t i = 0; i < n; ++i) v(i) = ms[static_cast<std::size_t>(i)].*f;
    return a;
  };
  py::dict d;
  d["primal_residual"] = col(&SegmentMetrics::primal_residual);
  d["dual_residual"] = col(&SegmentMetrics::dual_residual);
  d["epsilon"] = col(&SegmentMetrics::epsilon);
  d["dual_norm"] = col(&SegmentMetrics::dual_norm);
  d["energy"] = col(&SegmentMetrics::energy);
  d["duration"] = col(&SegmentMetrics::duration);
  d["left_residual"] = col(&SegmentMetrics::left_residual);
  d["right_residual"] = col(&SegmentMetrics::right_residual);
  d["constraint_residual"] = col(&SegmentMetrics::constraint_residual);
  d["corridor_multiplier"] = col(&SegmentMetrics::corridor_multiplier);
  d["velocity_multiplier"] = col(&SegmentMetrics::velocity_multiplier);
  d["acceleration_multiplier"] = col(&SegmentMetrics::acceleration_multiplier);
  d["peak_speed_ratio"] = col(&SegmentMetrics::peak_speed_ratio);
  d["peak_acceleration_ratio"] = col(&SegmentMetrics::peak_acceleration_ratio);
  d["mean_speed_ratio"] = col(&SegmentMetrics::mean_speed_ratio);
  return d;
}

CadmmSettings settings_or_default(const std::optional<std::string>& json) {
  return json ? settings_from_json(*json) : CadmmSettings{};
}

/// One action per segment: an (n, 4) array of finite values in [-1, 1] (the action space, rl/env.hpp);
/// anything else is refused, naming the argument (no clipping).
std::vector<rl::Action> actions_from(const py::array_t<float, py::array::c_style | py::array::forcecast>& a, int n) {
  if (a.ndim() != 2 || a.shape(0) != n || a.shape(1) != rl::kActDim) {
    std::string got = "(";
    for (py::ssize_t d = 0; d < a.ndim(); ++d) got += (d ? ", " : "") + std::to_string(a.shape(d));
    got += a.ndim() == 1 ? ",)" : ")";
    throw std::invalid_argument("actions: expected shape (N, " + std::to_string(rl::kActDim) + ") = (" +
                                std::to_string(n) + ", " + std::to_string(rl::kActDim) + "), got " + got);
  }
  std::vector<rl::Action> out(static_cast<std::size_t>(n));
  auto v = a.unchecked<2>();
  for (py::ssize_t i = 0; i < n; ++i)
    for (int d = 0; d < rl::kActDim; ++d) {
      const float x = v(i, d);
      if (!std::isfinite(x) || x < -1.0f || x > 1.0f) {
        std::ostringstream s;
        s << "actions: entry [" << i << ", " << d << "] is " << x << ", expected a finite value in [-1, 1]";
        throw std::invalid_argument(s.str());
      }
      out[static_cast<std::size_t>(i)][static_cast<std::size_t>(d)] = x;
    }
  return out;
}

/// The built-in policies of run_episode; any other name must be a TorchScript policy file.
constexpr const char* kEpisodeMethods = "'none' (or 'top'), 'heuristic', 'rule'";

/// A policy argument that is neither a built-in name nor a file path (it has no '/' and does not
/// end in .pt) is an unknown method name: refused before anything is read as a file.
bool looks_like_policy_file(const std::string& s) {
  return s.find('/') != std::string::npos || (s.size() > 3 && s.compare(s.size() - 3, 3, ".pt") == 0);
}

py::array_t<float> observations_array(const std::vector<rl::Observation>& obs) {
  py::array_t<float> a({static_cast<py::ssize_t>(obs.size()), static_cast<py::ssize_t>(rl::kObsDim)});
  auto v = a.mutable_unchecked<2>();
  for (std::size_t i = 0; i < obs.size(); ++i)
    for (int d = 0; d < rl::kObsDim; ++d) v(static_cast<py::ssize_t>(i), d) = obs[i][static_cast<std::size_t>(d)];
  return a;
}

py::dict result_dict(const CadmmResult& r) {
  py::dict d = info_dict(r.info);
  d["success"] = r.success;
  d["feasibility"] = r.feasibility.to_string();
  d["trajectory"] = r.trajectory;
  return d;
}

}  // namespace

PYBIND11_MODULE(atrs, m) {
  m.doc() = "ATRS: consensus-ADMM trajectory optimization over corridor chains, with learned re-splitting";
  py::register_exception_translator([](std::exception_ptr p) {
    try {
      if (p) std::rethrow_exception(p);
    } catch (const std::invalid_argument& e) {  // JsonError and ProblemError included
      PyErr_SetString(PyExc_ValueError, e.what());
    }
  });

  py::class_<State>(m, "State")
      .def(py::init([](const Eigen::Vector3d& p, const Eigen::Vector3d& v, const Eigen::Vector3d& a) {
             State s;
             s.p = p, s.v = v, s.a = a;
             return s;
           }),
           py::arg("p"), py::arg("v") = Eigen::Vector3d::Zero(), py::arg("a") = Eigen::Vector3d::Zero())
      .def_readwrite("p", &State::p)
      .def_readwrite("v", &State::v)
      .def_readwrite("a", &State::a);

  py::class_<Problem>(m, "Problem", "A chain of N corridor segments from start to goal")
      .def_property_readonly("num_segments", &Problem::num_segments)
      .def_readonly("start", &Problem::start)
      .def_readonly("goal", &Problem::goal)
      .def_readonly("meta", &Problem::meta)
      .def_property_readonly("knots",
                             [](const Problem& p) {
                               Eigen::MatrixXd k(static_cast<Eigen::Index>(p.knots.size()), 3);
                               for (std::size_t i = 0; i < p.knots.size(); ++i) k.row(static_cast<Eigen::Index>(i)) = p.knots[i];
                               return k;
                             })
      .def_property_readonly("durations", [](const Problem& p) {
        Eigen::VectorXd d(p.num_segments());
        for (int i = 0; i < p.num_segments(); ++i) d[i] = p.segments[static_cast<std::size_t>(i)].duration;
        return d;
      });
  m.def("load_problem_set", &load_problem_set, py::arg("path"),
        "Problems of an atrs-problems/1 JSON file (ValueError naming the bad field; an empty set is refused)");
  m.def("save_problem_set", &save_problem_set, py::arg("path"), py::arg("problems"));

  py::class_<Trajectory>(m, "Trajectory", "Piecewise quintic, physical coefficients")
      .def_property_readonly("num_segments", &Trajectory::num_segments)
      .def_property_readonly("duration", &Trajectory::total_duration)
      .def_property_readonly("energy", &Trajectory::energy)
      .def_property_readonly("piece_energies",
                             [](const Trajectory& t) {
                               Eigen::VectorXd e(t.num_segments());
                               for (int i = 0; i < t.num_segments(); ++i) e[i] = t.piece_energy(i);
                               return e;
                             },
                             "Closed-form jerk energy of each piece (sums to energy)")
      .def_property_readonly("knot_times", &Trajectory::knot_times)
      .def("sample", &sample, py::arg("rate_hz"),
           "(M, 13) array: t, position, velocity, acceleration, jerk at t = k / rate_hz");
  m.def("default_settings_json", [] { return settings_to_json(CadmmSettings{}); },
        "The default solver settings as JSON (edit and pass as settings=)");
  m.def("admm_only_settings_json", [] { return settings_to_json(CadmmSettings::admm_only()); },
        "The MDP's solver settings (certified stop, no polishing) as JSON");
  m.def("solve", [](const Problem& pb, const std::optional<std::string>& settings) {
          const CadmmSettings st = settings_or_default(settings);
          const CadmmResult r = solve_problem(pb, st);
          if (r.info.status == SolverStatus::invalid_input) throw std::invalid_argument(r.info.message);
          return result_dict(r);
        },
        py::arg("problem"), py::arg("settings") = py::none(),
        "Fixed-structure solve; settings: solver settings JSON text (default: the built-in defaults)");

  py::class_<CadmmSolver>(m, "Solver", "The step-wise CADMM solver with re-splitting")
      .def(py::init([](const std::optional<std::string>& settings) { return CadmmSolver(settings_or_default(settings)); }),
           py::arg("settings") = py::none())
      .def("setup", &CadmmSolver::setup, py::arg("problem"))
      .def("step",
           [](CadmmSolver& s, int k) {
             if (k < 1) throw std::invalid_argument("k: the iteration count must be >= 1 (got " + std::to_string(k) + ")");
             return std::string(to_string(s.step(k)));
           },
           py::arg("k") = 1, "Runs up to k >= 1 iterations; returns the status ('unsolved', 'solved', ...)")
      .def("split",
           [](CadmmSolver& s, int segment, double spatial_ratio, std::optional<double> time_ratio, double inflation) {
             const double tr = time_ratio ? *time_ratio : std::clamp(s.split_time_fraction(segment, spatial_ratio), 0.1, 0.9);
             s.split({segment, spatial_ratio, tr, inflation});
           },
           py::arg("segment"), py::arg("spatial_ratio") = 0.5, py::arg("time_ratio") = py::none(),
           py::arg("inflation") = 0.0, "Splits a segment (time_ratio default: the neutral one, keeping the trajectory)")
      .def("split_time_fraction", &CadmmSolver::split_time_fraction, py::arg("segment"), py::arg("spatial_ratio"))
      .def_property_readonly("num_segments", &CadmmSolver::num_segments)
      .def_property_readonly("info", [](const CadmmSolver& s) { return info_dict(s.info()); })
      .def_property_readonly("segment_metrics", [](const CadmmSolver& s) { return metrics_dict(s.segment_metrics()); })
      .def("trajectory", &CadmmSolver::trajectory)
      .def("result", [](const CadmmSolver& s) { return result_dict(s.result()); });

  // The re-splitting MDP: observations (N, 16), actions (N, 4) = [gate, ratio, bias, inflation].
  py::class_<rl::ResplitEnv>(m, "ResplitEnv", "The re-splitting MDP around the solver (one episode)")
      .def(py::init([](const Problem& pb, int k_base, const std::optional<std::string>& settings) {
             if (k_base < 0) throw std::invalid_argument("k_base: must be >= 0 (got " + std::to_string(k_base) + ")");
             rl::EnvSettings st;
             if (settings) st.solver = settings_from_json(*settings);
             return rl::ResplitEnv(pb, k_base, st);
           }),
           py::arg("problem"), py::arg("k_base") = 0, py::arg("settings") = py::none(),
           "settings: solver settings JSON (default: the MDP's, ADMM alone); the first decision_interval "
           "iterations run here")
      .def("observations", [](const rl::ResplitEnv& e) { return observations_array(e.observations()); })
      .def("step",
           [](rl::ResplitEnv& e, const py::array_t<float, py::array::c_style | py::array::forcecast>& a) {
             if (e.done()) throw std::invalid_argument("actions: the episode is over (done is True)");
             const rl::StepResult r = e.step(actions_from(a, e.num_segments()));
             py::dict d;
             d["rewards"] = r.rewards;
             d["split"] = r.split ? py::object(py::int_(*r.split)) : py::object(py::none());
             d["done"] = r.done;
             d["success"] = r.success;
             return d;
           },
           py::arg("actions"),
           "actions: (N, 4) array, one row [gate, ratio, bias, inflation] per segment, finite values in [-1, 1] "
           "(ValueError otherwise, nothing is clipped)")
      .def_property_readonly("done", &rl::ResplitEnv::done)
      .def_property_readonly("iterations", &rl::ResplitEnv::iterations)
      .def_property_readonly("num_segments", &rl::ResplitEnv::num_segments)
      .def_property_readonly("success", [](const rl::ResplitEnv& e) { return e.outcome().success; })
      .def_property_readonly("solver", &rl::ResplitEnv::solver, py::return_value_policy::reference_internal);

  m.def("run_episode",
        [](const Problem& pb, const std::string& policy, const std::optional<std::string>& settings) {
          const bool builtin = policy == "none" || policy == "top" || policy == "heuristic" || policy == "rule";
          if (!builtin && !looks_like_policy_file(policy))
            throw std::invalid_argument("policy: unknown method '" + policy + "', expected " + kEpisodeMethods +
                                        " or a TorchScript policy file (a path ending in .pt or containing '/')");
          rl::EnvSettings st;
          if (settings) st.solver = settings_from_json(*settings);
          rl::ResplitEnv env(pb, 0, st);
          std::unique_ptr<rl::Policy> p;
          if (policy == "none" || policy == "top") p = std::make_unique<rl::NonePolicy>();
          else if (policy == "heuristic") p = std::make_unique<rl::HeuristicPolicy>();
          else if (policy == "rule") p = std::make_unique<rl::RulePolicy>();
          else p = std::make_unique<rl::TorchScriptPolicy>(policy);  // a policy file
          const rl::EpisodeResult r = rl::run_episode(env, *p);
          py::dict d;
          d["success"] = r.success;
          d["iterations"] = r.iterations;
          d["splits"] = r.splits;
          d["segments"] = r.segments;
          d["energy"] = r.energy;
          d["trajectory"] = env.solver().trajectory();
          return d;
        },
        py::arg("problem"), py::arg("policy") = "none", py::arg("settings") = py::none(),
        "One episode in C++ with a built-in policy ('none' or 'top', 'heuristic', 'rule') or a TorchScript file "
        "(a path ending in .pt or containing '/'); another name is a ValueError naming policy");

  // Deployment: the Planner, and planning on a point cloud.
  py::class_<PlanningMap>(m, "PlanningMap", "Inflated occupancy maps the front end plans on")
      .def_static("from_ply",
                  [](const std::string& path, double resolution, double robot_radius, double clearance,
                     const std::vector<Eigen::Vector3d>& keep_inside) {
                    if (resolution != 0) envgen::check_resolution(resolution, "resolution");  // 0: the file's
                    const envgen::PointCloud cloud = envgen::read_ply(path);
                    envgen::VoxelizeSettings vs;
                    vs.resolution = resolution > 0 ? resolution : cloud.resolution.value_or(0.25);
                    vs.keep_inside = keep_inside;
                    envgen::check_inflation_radius(robot_radius, vs.resolution, "robot_radius");
                    envgen::check_inflation_radius(clearance, vs.resolution, "clearance");
                    return PlanningMap::from_raw(envgen::voxelize(cloud, vs), robot_radius, clearance);
                  },
                  py::arg("path"), py::arg("resolution") = 0.0, py::arg("robot_radius") = 0.3,
                  py::arg("clearance") = 0.5, py::arg("keep_inside") = std::vector<Eigen::Vector3d>{});
  py::class_<Planner>(m, "Planner", "Front end + solver + (optionally) a re-splitting policy")
      .def(py::init([](const std::string& method, const std::string& policy_path, int threads,
                       const std::optional<std::string>& settings) {
             PlannerOptions o;
             o.method = planner_method_from_string(method);
             o.policy_path = policy_path;
             o.threads = threads;
             o.solver = settings_or_default(settings);
             return std::make_unique<Planner>(o);
           }),
           py::arg("method") = "none", py::arg("policy_path") = "", py::arg("threads") = 1,
           py::arg("settings") = py::none())
      .def("plan",
           [](Planner& pl, const Problem& pb) {
             const PlanResult r = pl.plan(pb);
             py::dict d = info_dict(r.info);
             d["success"] = r.success;
             d["iterations"] = r.iterations;
             d["num_splits"] = r.num_splits;
             d["inference_ms"] = r.inference_ms;
             d["total_ms"] = r.total_ms;
             d["trajectory"] = r.trajectory;
             return d;
           },
           py::arg("problem"))
      .def("plan_map",
           [](Planner& pl, const PlanningMap& map, const Eigen::Vector3d& start, const Eigen::Vector3d& goal) {
             State s, g;
             s.p = start;
             g.p = goal;
             const MapPlanResult r = pl.plan(map, s, g);
             py::dict d;
             d["success"] = r.success;
             d["front_end"] = std::string(to_string(r.front_end.status));
             d["message"] = r.front_end.message;
             d["iterations"] = r.plan.iterations;
             d["trajectory"] = r.plan.trajectory;
             return d;
           },
           py::arg("map"), py::arg("start"), py::arg("goal"));

  py::class_<Replanner>(m, "Replanner", "Receding-horizon replanning along a route on a PLY map")
      .def(py::init([](const std::string& map_ply, const Eigen::MatrixXd& route, const std::string& method,
                       const std::string& policy_path, double horizon, double resolution, double robot_radius,
                       double clearance) {
             if (route.cols() != 3)
               throw std::invalid_argument("route: expected shape (M, 3), got (" + std::to_string(route.rows()) + ", " +
                                           std::to_string(route.cols()) + ")");
             if (resolution != 0) envgen::check_resolution(resolution, "resolution");  // 0: the file's
             std::vector<Eigen::Vector3d> pts;
             for (Eigen::Index i = 0; i < route.rows(); ++i) pts.emplace_back(route.row(i).transpose());
             const envgen::PointCloud cloud = envgen::read_ply(map_ply);
             envgen::VoxelizeSettings vs;
             vs.resolution = resolution > 0 ? resolution : cloud.resolution.value_or(0.25);
             vs.keep_inside = pts;
             envgen::check_inflation_radius(robot_radius, vs.resolution, "robot_radius");
             envgen::check_inflation_radius(clearance, vs.resolution, "clearance");
             ReplannerOptions o;
             o.planner.method = planner_method_from_string(method);
             o.planner.policy_path = policy_path;
             o.horizon = horizon;
             o.robot_radius = robot_radius;
             o.path_clearance = clearance;
             return std::make_unique<Replanner>(envgen::voxelize(cloud, vs), pts, o);
           }),
           py::arg("map_ply"), py::arg("route"), py::arg("method") = "none", py::arg("policy_path") = "",
           py::arg("horizon") = 10.0, py::arg("resolution") = 0.0, py::arg("robot_radius") = 0.3,
           py::arg("clearance") = 0.5)
      .def("replan",
           [](Replanner& r, const Eigen::Vector3d& p, const Eigen::Vector3d& v, const Eigen::Vector3d& a, double t) {
             State s;
             s.p = p, s.v = v, s.a = a;
             const ReplanResult rr = r.replan(s, t);
             py::dict d;
             d["success"] = rr.success;
             d["front_end"] = std::string(to_string(rr.front_end));
             d["message"] = rr.message;
             d["iterations"] = rr.plan.iterations;
             d["splits"] = rr.plan.num_splits;
             d["route_s"] = rr.route_s;
             d["braking_piece"] = rr.start_braking;
             d["astar_ms"] = rr.astar_ms;
             d["corridor_ms"] = rr.corridor_ms;
             d["solve_ms"] = rr.solve_ms;
             d["inference_ms"] = rr.inference_ms;
             d["total_ms"] = rr.total_ms;
             return d;
           },
           py::arg("p"), py::arg("v"), py::arg("a"), py::arg("time"))
      .def("reference",
           [](const Replanner& r, double t) {
             const State s = r.reference(t);
             return py::make_tuple(s.p, s.v, s.a);
           },
           py::arg("time"), "(p, v, a) of the active trajectory at time")
      .def("update_map", &Replanner::update_map, py::arg("lo"), py::arg("hi"), py::arg("occupied"))
      .def("trajectory_blocked", &Replanner::trajectory_blocked, py::arg("from_time") = py::none())
      .def_property_readonly("has_trajectory", &Replanner::has_trajectory)
      .def_property_readonly("trajectory_start", &Replanner::trajectory_start)
      .def("trajectory", &Replanner::trajectory)
      .def("goal_reached",
           [](const Replanner& r, const Eigen::Vector3d& p, const Eigen::Vector3d& v) {
             State s;
             s.p = p, s.v = v;
             return r.goal_reached(s);
           },
           py::arg("p"), py::arg("v"));
}
