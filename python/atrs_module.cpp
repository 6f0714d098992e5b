// Python bindings (pybind11), the extension `atrs._atrs` of the package `atrs` (python/atrs/):
// problem sets, the CADMM solver with its step/split API and per-segment metrics, the
// re-splitting environment (so that a Python policy can drive the re-splitting), the built-in and
// TorchScript policies, the Planner, point clouds, and trajectories sampled as NumPy arrays.
// Results are records of atrs._types (dicts with attribute access). C++ errors that name a field
// (std::invalid_argument, atrs::JsonError, atrs::ProblemError) arrive as atrs.InputError, a
// ValueError with the same message. The solver, the episode loop and the planner run with the GIL
// released, so that environments stepped from several Python threads use several cores.
#include <pybind11/eigen.h>
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <array>
#include <cmath>
#include <limits>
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
#include "atrs/rl/policy_factory.hpp"
#include "atrs/rl/torchscript_policy.hpp"
#include "atrs/solver/cadmm.hpp"
#include "atrs/solver/json_io.hpp"

namespace py = pybind11;
using namespace atrs;

namespace {

/// The point cloud's voxelization request of PlanningMap.from_ply and Replanner.
envgen::CloudMapRequest cloud_request(const std::string& path, double resolution, std::vector<Eigen::Vector3d> keep_inside,
                                      double robot_radius, double clearance) {
  envgen::CloudMapRequest req;
  req.path = path;
  req.resolution = resolution;
  req.keep_inside = std::move(keep_inside);
  req.robot_radius = robot_radius;
  req.clearance = clearance;
  return req;
}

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

/// A record of atrs._types (a dict with attribute access) holding d.
py::object record(const char* type, py::dict d) { return py::module_::import("atrs._types").attr(type)(std::move(d)); }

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
  d["dense_checks"] = in.dense_checks;
  d["refinements"] = in.refinements;
  d["refine_rounds"] = in.refine_rounds;
  d["refine_iterations"] = in.refine_iterations;
  d["refine_rows"] = in.refine_rows;
  d["refined"] = in.refined;
  d["setup_time"] = in.setup_time;
  d["solve_time"] = in.solve_time;
  d["refine_time"] = in.refine_time;
  d["message"] = in.message;
  return d;
}

/// Per-segment metrics as a record of (N,) arrays.
py::object metrics_record(const std::vector<SegmentMetrics>& ms) {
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
  return record("SegmentMetrics", d);
}

CadmmSettings settings_or_default(const std::optional<std::string>& json) {
  return json ? settings_from_json(*json) : CadmmSettings{};
}

py::object result_record(const CadmmResult& r) {
  py::dict d = info_dict(r.info);
  d["success"] = r.success;
  d["feasibility"] = r.feasibility.to_string();
  d["trajectory"] = r.trajectory;
  return record("SolveResult", d);
}

constexpr float kInf = std::numeric_limits<float>::infinity();
using FloatRows = py::array_t<float, py::array::c_style | py::array::forcecast>;

/// An (n, D) float32 array -> n rows of D values, each finite and in [lo, hi]; rows < 0 accepts any
/// n. Anything else is refused naming `field`, the shape or the entry (no clipping).
template <std::size_t D>
std::vector<std::array<float, D>> rows_from(const FloatRows& a, const std::string& field, py::ssize_t rows, float lo,
                                            float hi) {
  const std::string dim = std::to_string(D);
  if (a.ndim() != 2 || a.shape(1) != static_cast<py::ssize_t>(D) || (rows >= 0 && a.shape(0) != rows)) {
    std::string got = "(";
    for (py::ssize_t d = 0; d < a.ndim(); ++d) got += (d ? ", " : "") + std::to_string(a.shape(d));
    got += a.ndim() == 1 ? ",)" : ")";
    throw std::invalid_argument(field + ": expected shape (N, " + dim + ")" +
                                (rows >= 0 ? " = (" + std::to_string(rows) + ", " + dim + ")" : "") + ", got " + got);
  }
  std::vector<std::array<float, D>> out(static_cast<std::size_t>(a.shape(0)));
  auto v = a.unchecked<2>();
  for (py::ssize_t i = 0; i < a.shape(0); ++i)
    for (std::size_t d = 0; d < D; ++d) {
      const float x = v(i, static_cast<py::ssize_t>(d));
      if (!std::isfinite(x) || x < lo || x > hi) {
        std::ostringstream m;
        m << field << ": entry [" << i << ", " << d << "] is " << x << ", expected a finite value";
        if (std::isfinite(lo)) m << " in [" << lo << ", " << hi << "]";
        throw std::invalid_argument(m.str());
      }
      out[static_cast<std::size_t>(i)][d] = x;
    }
  return out;
}

/// Rows of D values -> an (n, D) float32 array.
template <std::size_t D>
py::array_t<float> rows_array(const std::vector<std::array<float, D>>& rows) {
  py::array_t<float> a({static_cast<py::ssize_t>(rows.size()), static_cast<py::ssize_t>(D)});
  auto v = a.mutable_unchecked<2>();
  for (std::size_t i = 0; i < rows.size(); ++i)
    for (std::size_t d = 0; d < D; ++d) v(static_cast<py::ssize_t>(i), static_cast<py::ssize_t>(d)) = rows[i][d];
  return a;
}

/// One action per segment: an (n, 4) array of finite values in [-1, 1] (the action space, rl/env.hpp).
std::vector<rl::Action> actions_from(const FloatRows& a, int n) {
  return rows_from<rl::kActDim>(a, "actions", n, -1.0f, 1.0f);
}

/// planner_method_from_string with the argument's name in front of its message.
PlannerMethod method_from(const std::string& s) {
  try {
    return planner_method_from_string(s);
  } catch (const std::invalid_argument& e) {
    throw std::invalid_argument(std::string("method: ") + e.what());
  }
}

/// The policy a Python object wraps: built-in by name or a TorchScript file.
struct PyPolicy {
  std::string name;
  std::unique_ptr<rl::Policy> policy;
};

// Problems, states and trajectories, and problem-set files.
void bind_problem(py::module_& m) {
  py::class_<State>(m, "State", "A flat-output state: position p (m), velocity v (m/s), acceleration a (m/s^2)")
      .def(py::init([](const Eigen::Vector3d& p, const Eigen::Vector3d& v, const Eigen::Vector3d& a) {
             State s;
             s.p = p, s.v = v, s.a = a;
             return s;
           }),
           py::arg("p"), py::arg("v") = Eigen::Vector3d::Zero(), py::arg("a") = Eigen::Vector3d::Zero(),
           "State(p, v=0, a=0): 3-vectors in m, m/s, m/s^2")
      .def_readwrite("p", &State::p, "position (m), shape (3,)")
      .def_readwrite("v", &State::v, "velocity (m/s), shape (3,)")
      .def_readwrite("a", &State::a, "acceleration (m/s^2), shape (3,)");

  py::class_<Problem>(m, "Problem",
                      "A chain of N convex corridor segments from start to goal, with initial durations and the "
                      "vehicle's limits (read with load_problem_set)")
      .def_property_readonly("num_segments", &Problem::num_segments, "N, the number of segments")
      .def_readonly("start", &Problem::start, "start State (p, v, a)")
      .def_readonly("goal", &Problem::goal, "goal State (p, v, a)")
      .def_readonly("meta", &Problem::meta, "generator metadata (map, density, seed, ...) as strings")
      .def_property_readonly("knots",
                             [](const Problem& p) {
                               Eigen::MatrixXd k(static_cast<Eigen::Index>(p.knots.size()), 3);
                               for (std::size_t i = 0; i < p.knots.size(); ++i) k.row(static_cast<Eigen::Index>(i)) = p.knots[i];
                               return k;
                             },
                             "(N + 1, 3) float64: the front end's knots (m), start and goal included")
      .def_property_readonly("durations",
                             [](const Problem& p) {
                               Eigen::VectorXd d(p.num_segments());
                               for (int i = 0; i < p.num_segments(); ++i) d[i] = p.segments[static_cast<std::size_t>(i)].duration;
                               return d;
                             },
                             "(N,) float64: the initial segment durations T_i (s)");
  m.def("load_problem_set", &load_problem_set, py::arg("path"),
        "load_problem_set(path) -> list[Problem]: the problems of an atrs-problems/1 JSON file (`atrs generate`). "
        "InputError naming the bad field; an empty set is refused.");
  m.def("save_problem_set", &save_problem_set, py::arg("path"), py::arg("problems"),
        "save_problem_set(path, problems): writes problems as an atrs-problems/1 JSON file");

  py::class_<Trajectory>(m, "Trajectory", "Piecewise quintic polynomial trajectory (physical coefficients)")
      .def_property_readonly("num_segments", &Trajectory::num_segments, "number of polynomial pieces")
      .def_property_readonly("duration", &Trajectory::total_duration, "total duration (s)")
      .def_property_readonly("energy", &Trajectory::energy, "closed-form jerk energy, integral of |jerk|^2 (m^2/s^5)")
      .def_property_readonly("piece_energies",
                             [](const Trajectory& t) {
                               Eigen::VectorXd e(t.num_segments());
                               for (int i = 0; i < t.num_segments(); ++i) e[i] = t.piece_energy(i);
                               return e;
                             },
                             "(pieces,) float64: the closed-form jerk energy of each piece (m^2/s^5; sums to energy)")
      .def_property_readonly("knot_times", &Trajectory::knot_times, "piece boundaries (s), from 0 to duration")
      .def("sample", &sample, py::arg("rate_hz"),
           "sample(rate_hz) -> (M, 13) float64: columns t (s), position (3, m), velocity (3, m/s), acceleration "
           "(3, m/s^2), jerk (3, m/s^3) at t = k / rate_hz for t <= duration (at most 10^7 rows)");
}

// Solver settings, solve() and the step-wise Solver.
void bind_solver(py::module_& m) {
  using py::gil_scoped_release;
  m.def("default_settings_json", [] { return settings_to_json(CadmmSettings{}); },
        "default_settings_json() -> str: the default solver settings (certified stop and polishing) as JSON; "
        "edit and pass as settings=");
  m.def("admm_only_settings_json", [] { return settings_to_json(CadmmSettings::admm_only()); },
        "admm_only_settings_json() -> str: the MDP's solver settings (certified stop, no polishing) as JSON");
  m.def("tight_settings_json", [] { return settings_to_json(CadmmSettings::tight_durations()); },
        "tight_settings_json() -> str: the preset for durations at the speed limit (replanning) as JSON");
  m.def("solve",
        [](const Problem& pb, const std::optional<std::string>& settings) {
          const CadmmSettings st = settings_or_default(settings);
          CadmmResult r;
          {
            gil_scoped_release release;
            r = solve_problem(pb, st);
          }
          return result_record(r);
        },
        py::arg("problem"), py::arg("settings") = py::none(),
        "solve(problem, settings=None) -> SolveResult: the fixed-structure solve (TOP). settings: solver settings "
        "JSON text (default: default_settings_json()). Runs without the GIL.");

  py::class_<CadmmSolver>(m, "Solver", "The step-wise CADMM solver with re-splitting")
      .def(py::init([](const std::optional<std::string>& settings) { return CadmmSolver(settings_or_default(settings)); }),
           py::arg("settings") = py::none(), "Solver(settings=None): settings as JSON text (default: the defaults)")
      .def("setup", &CadmmSolver::setup, py::arg("problem"), py::call_guard<gil_scoped_release>(),
           "setup(problem): factorizes the problem's segments; iterations restart from 0")
      .def("step",
           [](CadmmSolver& s, int k) {
             if (k < 1) throw std::invalid_argument("k: the iteration count must be >= 1 (got " + std::to_string(k) + ")");
             gil_scoped_release release;
             return std::string(to_string(s.step(k)));
           },
           py::arg("k") = 1,
           "step(k=1) -> str: runs up to k >= 1 ADMM iterations; returns the status ('unsolved', 'solved', "
           "'max_iterations', 'diverged', 'time_limit')")
      .def("split",
           [](CadmmSolver& s, int segment, double spatial_ratio, std::optional<double> time_ratio, double inflation) {
             const double tr = time_ratio ? *time_ratio : std::clamp(s.split_time_fraction(segment, spatial_ratio), 0.1, 0.9);
             s.split({segment, spatial_ratio, tr, inflation});
           },
           py::arg("segment"), py::arg("spatial_ratio") = 0.5, py::arg("time_ratio") = py::none(),
           py::arg("inflation") = 0.0,
           "split(segment, spatial_ratio=0.5, time_ratio=None, inflation=0.0): splits segment at the fraction "
           "spatial_ratio of its arc length, giving the first child time_ratio of its duration (default: the neutral "
           "ratio that keeps the trajectory) and both children (1 + inflation) of their share")
      .def("split_time_fraction", &CadmmSolver::split_time_fraction, py::arg("segment"), py::arg("spatial_ratio"),
           "split_time_fraction(segment, spatial_ratio) -> float: the time fraction at which the segment's "
           "polynomial reaches that arc-length fraction")
      .def_property_readonly("num_segments", &CadmmSolver::num_segments, "current N (grows with splits)")
      .def_property_readonly("info", [](const CadmmSolver& s) { return record("SolverInfo", info_dict(s.info())); },
                             "SolverInfo of the current iterate")
      .def_property_readonly("segment_metrics", [](const CadmmSolver& s) { return metrics_record(s.segment_metrics()); },
                             "SegmentMetrics: one (N,) array per metric")
      .def("trajectory", &CadmmSolver::trajectory, "trajectory() -> Trajectory: the current iterate")
      .def("result", [](const CadmmSolver& s) { return result_record(s.result()); },
           "result() -> SolveResult: the current iterate with its dense feasibility re-check");

}

// Policies, the re-splitting MDP and run_episode.
void bind_policy_and_env(py::module_& m) {
  using py::gil_scoped_release;
  py::class_<PyPolicy>(m, "Policy",
                       "A re-splitting policy: 'none' (or 'top'), 'heuristic', 'rule', or a TorchScript file from "
                       "`atrs export` (a path ending in .pt or containing '/')")
      .def(py::init([](const std::string& name) { return PyPolicy{name, rl::make_policy(name)}; }), py::arg("name"),
           "Policy(name): InputError naming `policy` for an unknown name or a file that does not load")
      .def_readonly("name", &PyPolicy::name, "the name or path it was made from")
      .def("act",
           [](PyPolicy& p, const FloatRows& obs) {
             const std::vector<rl::Observation> o =
                 rows_from<rl::kObsDim>(obs, "observations", -1, -kInf, kInf);
             return rows_array(p.policy->act(o));
           },
           py::arg("observations"),
           "act(observations) -> (N, 4) float32 actions [gate, ratio, bias, inflation] in [-1, 1] for (N, OBS_DIM) "
           "float32 observations (one row per segment)");

  // The re-splitting MDP: observations (N, 16), actions (N, 4) = [gate, ratio, bias, inflation].
  py::class_<rl::ResplitEnv>(m, "ResplitEnv",
                             "The re-splitting MDP around the solver, one episode (the C++ loop protocol; "
                             "atrs.ResplitGymEnv wraps it in Gymnasium's)")
      .def(py::init([](const Problem& pb, int k_base, const std::optional<std::string>& settings, int decision_interval,
                       const std::string& observation) {
             if (k_base < 0) throw std::invalid_argument("k_base: must be >= 0 (got " + std::to_string(k_base) + ")");
             rl::EnvSettings st;
             if (settings) st.solver = settings_from_json(*settings);
             st.decision_interval = decision_interval;
             st.observation = rl::observation_set_from_string(observation, "observation");
             st.validate();
             gil_scoped_release release;
             return rl::ResplitEnv(pb, k_base, st);
           }),
           py::arg("problem"), py::arg("k_base") = 0, py::arg("settings") = py::none(),
           py::arg("decision_interval") = 20, py::arg("observation") = "extended",
           "ResplitEnv(problem, k_base=0, settings=None, decision_interval=20, observation='extended'). k_base: the "
           "iterations TOP needs on this problem (the reward's baseline); settings: solver settings JSON (default: the "
           "MDP's, admm_only_settings_json()); observation: 'extended' (16 features) or 'paper' (the paper's 11, the "
           "rest 0). The first decision_interval iterations run here, without the GIL.")
      .def("observations", [](const rl::ResplitEnv& e) { return rows_array(e.observations()); },
           "observations() -> (N, OBS_DIM) float32, one row per segment (OBSERVATION_NAMES)")
      .def("step",
           [](rl::ResplitEnv& e, const FloatRows& a) {
             if (e.done()) throw std::invalid_argument("actions: the episode is over (done is True)");
             const std::vector<rl::Action> acts = actions_from(a, e.num_segments());
             rl::StepResult r;
             {
               gil_scoped_release release;
               r = e.step(acts);
             }
             py::dict d;
             d["rewards"] = r.rewards;
             d["split"] = r.split ? py::object(py::int_(*r.split)) : py::object(py::none());
             d["next_index"] = r.next_index;
             d["done"] = r.done;
             d["success"] = r.success;
             return record("StepResult", d);
           },
           py::arg("actions"),
           "step(actions) -> StepResult. actions: (N, 4) array, one row [gate, ratio, bias, inflation] per segment, "
           "finite values in [-1, 1] (InputError otherwise, nothing is clipped). Runs one decision interval without "
           "the GIL.")
      .def_property_readonly("done", &rl::ResplitEnv::done, "whether the episode has ended")
      .def_property_readonly("iterations", &rl::ResplitEnv::iterations, "ADMM iterations so far")
      .def_property_readonly("num_segments", &rl::ResplitEnv::num_segments, "current N (the number of agents)")
      .def_property_readonly("n_max", &rl::ResplitEnv::n_max, "the soft segment budget N_max")
      .def_property_readonly("success", [](const rl::ResplitEnv& e) { return e.outcome().success; },
                             "solved and certified (final once done)")
      .def_property_readonly("status", [](const rl::ResplitEnv& e) { return std::string(to_string(e.solver().info().status)); },
                             "the solver's status: 'unsolved' while running; 'solved' or 'diverged' end the episode "
                             "(terminated), 'unsolved' at the budget, 'max_iterations' or 'time_limit' cut it "
                             "(truncated)")
      .def_property_readonly("solver", &rl::ResplitEnv::solver, py::return_value_policy::reference_internal,
                             "the Solver the episode runs (read-only use)");

  m.def("run_episode",
        [](const Problem& pb, const std::string& policy, const std::optional<std::string>& settings,
           int decision_interval) {
          rl::EnvSettings st;
          if (settings) st.solver = settings_from_json(*settings);
          st.decision_interval = decision_interval;
          st.validate();
          const std::unique_ptr<rl::Policy> p = rl::make_policy(policy);
          std::optional<rl::ResplitEnv> env;
          rl::EpisodeResult r;
          std::vector<int> segments;  // N after the first interval and after every decision step
          {
            gil_scoped_release release;
            env.emplace(pb, 0, st);
            r = rl::run_episode(*env, *p, [&](const rl::ResplitEnv& e) { segments.push_back(e.num_segments()); });
          }
          py::dict d;
          d["success"] = r.success;
          d["iterations"] = r.iterations;
          d["splits"] = r.splits;
          d["segments"] = r.segments;
          d["energy"] = r.energy;
          d["segments_per_step"] = segments;
          d["trajectory"] = env->solver().trajectory();
          return record("EpisodeResult", d);
        },
        py::arg("problem"), py::arg("policy") = "none", py::arg("settings") = py::none(),
        py::arg("decision_interval") = 20,
        "run_episode(problem, policy='none', settings=None, decision_interval=20) -> EpisodeResult: one episode in C++ "
        "with a Policy name: 'none' (or 'top'), 'heuristic', 'rule' or a TorchScript file (a path ending in .pt or "
        "containing '/'); another name is an InputError naming policy. settings: solver settings JSON (default: the "
        "MDP's). Runs without the GIL.");

}

// Deployment: the Planner and planning on a point cloud.
void bind_deployment(py::module_& m) {
  using py::gil_scoped_release;
  // Deployment: the Planner, and planning on a point cloud.
  py::class_<PlanningMap>(m, "PlanningMap", "Inflated occupancy maps the front end plans on")
      .def_static("from_ply",
                  [](const std::string& path, double resolution, double robot_radius, double clearance,
                     const std::vector<Eigen::Vector3d>& keep_inside) {
                    const envgen::CloudMapRequest req = cloud_request(path, resolution, keep_inside, robot_radius, clearance);
                    return PlanningMap::from_raw(envgen::load_cloud_map(req).raw, robot_radius, clearance);
                  },
                  py::arg("path"), py::arg("resolution") = 0.0, py::arg("robot_radius") = 0.3,
                  py::arg("clearance") = 0.5, py::arg("keep_inside") = std::vector<Eigen::Vector3d>{},
                  "from_ply(path, resolution=0.0, robot_radius=0.3, clearance=0.5, keep_inside=[]) -> PlanningMap: "
                  "voxelizes a PLY point cloud at resolution (m; 0: the file's, else 0.25) and inflates it by "
                  "robot_radius (m) and robot_radius + clearance (m, the margin A* prefers); keep_inside: points "
                  "(m) the map's box must contain");
  py::class_<Planner>(m, "Planner",
                      "Front end + solver + (optionally) a re-splitting policy: plans one problem or one start-goal "
                      "query on a map. Times in results are ms; positions m; durations s.")
      .def(py::init([](const std::string& method, const std::string& policy_path, int threads,
                       const std::optional<std::string>& settings) {
             PlannerOptions o;
             o.method = method_from(method);
             o.policy_path = policy_path;
             o.threads = threads;
             o.solver = settings_or_default(settings);
             return std::make_unique<Planner>(o);
           }),
           py::arg("method") = "none", py::arg("policy_path") = "", py::arg("threads") = 1,
           py::arg("settings") = py::none(),
           "Planner(method='none', policy_path='', threads=1, settings=None). method: 'none' (or 'top': the fixed "
           "structure), 'heuristic', 'rule' (rl::RulePolicy's defaults), or 'policy' (or 'atrs': the TorchScript "
           "policy at policy_path, e.g. atrs.shipped_policy(), behind the time-tightness gate the file records); threads: solver worker threads (0 = all); settings: solver settings JSON "
           "(default: default_settings_json(), polishing on). InputError naming the bad argument.")
      .def("plan",
           [](Planner& pl, const Problem& pb) {
             PlanResult r;
             {
               gil_scoped_release release;
               r = pl.plan(pb);
             }
             py::dict d = info_dict(r.info);
             d["success"] = r.success;
             d["iterations"] = r.iterations;
             d["num_splits"] = r.num_splits;
             d["inference_ms"] = r.inference_ms;
             d["total_ms"] = r.total_ms;
             d["trajectory"] = r.trajectory;
             return record("PlanResult", d);
           },
           py::arg("problem"), "plan(problem) -> PlanResult (runs without the GIL)")
      .def("plan_map",
           [](Planner& pl, const PlanningMap& map, const Eigen::Vector3d& start, const Eigen::Vector3d& goal) {
             State s, g;
             s.p = start;
             g.p = goal;
             MapPlanResult r;
             {
               gil_scoped_release release;
               r = pl.plan(map, s, g);
             }
             py::dict d;
             d["success"] = r.success;
             d["front_end"] = std::string(to_string(r.front_end.status));
             d["message"] = r.front_end.message;
             d["iterations"] = r.plan.iterations;
             d["trajectory"] = r.plan.trajectory;
             return record("MapPlanResult", d);
           },
           py::arg("map"), py::arg("start"), py::arg("goal"),
           "plan_map(map, start, goal) -> MapPlanResult: A*, corridors and the solve from start to goal (m, at rest)");

}

// The Replanner (receding-horizon replanning on a point cloud).
void bind_replanner(py::module_& m) {
  using py::gil_scoped_release;
  py::class_<Replanner>(m, "Replanner", "Receding-horizon replanning along a route on a PLY map")
      .def(py::init([](const std::string& map_ply, const Eigen::MatrixXd& route, const std::string& method,
                       const std::string& policy_path, double horizon, double resolution, double robot_radius,
                       double clearance) {
             if (route.cols() != 3)
               throw std::invalid_argument("route: expected shape (M, 3), got (" + std::to_string(route.rows()) + ", " +
                                           std::to_string(route.cols()) + ")");
             std::vector<Eigen::Vector3d> pts;
             for (Eigen::Index i = 0; i < route.rows(); ++i) pts.emplace_back(route.row(i).transpose());
             envgen::VoxelMap raw =
                 envgen::load_cloud_map(cloud_request(map_ply, resolution, pts, robot_radius, clearance)).raw;
             ReplannerOptions o;
             o.planner.method = method_from(method);
             o.planner.policy_path = policy_path;
             o.horizon = horizon;
             o.robot_radius = robot_radius;
             o.path_clearance = clearance;
             return std::make_unique<Replanner>(std::move(raw), pts, o);
           }),
           py::arg("map_ply"), py::arg("route"), py::arg("method") = "none", py::arg("policy_path") = "",
           py::arg("horizon") = 10.0, py::arg("resolution") = 0.0, py::arg("robot_radius") = 0.3,
           py::arg("clearance") = 0.5,
           "Replanner(map_ply, route, method='none', policy_path='', horizon=10.0, resolution=0.0, robot_radius=0.3, "
           "clearance=0.5). route: (M, 3) waypoints (m), start to goal; horizon: m of route ahead for the local goal; "
           "method and policy_path as Planner's; the map as PlanningMap.from_ply")
      .def("replan",
           [](Replanner& r, const Eigen::Vector3d& p, const Eigen::Vector3d& v, const Eigen::Vector3d& a, double t) {
             State s;
             s.p = p, s.v = v, s.a = a;
             ReplanResult rr;
             {
               gil_scoped_release release;
               rr = r.replan(s, t);
             }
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
             return record("ReplanResult", d);
           },
           py::arg("p"), py::arg("v"), py::arg("a"), py::arg("time"),
           "replan(p, v, a, time) -> ReplanResult: one cycle from the state (m, m/s, m/s^2) at time (s, "
           "non-decreasing); on failure the previous trajectory stays active")
      .def("reference",
           [](const Replanner& r, double t) {
             const State s = r.reference(t);
             return py::make_tuple(s.p, s.v, s.a);
           },
           py::arg("time"), "reference(time) -> (p, v, a): the active trajectory's state at time (s)")
      .def("update_map", &Replanner::update_map, py::arg("lo"), py::arg("hi"), py::arg("occupied"),
           "update_map(lo, hi, occupied): sets or clears the raw voxels whose centres lie in the box [lo, hi] (m)")
      .def("trajectory_blocked", &Replanner::trajectory_blocked, py::arg("from_time") = py::none(),
           "trajectory_blocked(from_time=None) -> bool: the active trajectory crosses an occupied inflated voxel "
           "(from from_time, s, or from its start)")
      .def_property_readonly("has_trajectory", &Replanner::has_trajectory, "whether a trajectory is active")
      .def_property_readonly("trajectory_start", &Replanner::trajectory_start, "the active trajectory's start time (s)")
      .def("trajectory", &Replanner::trajectory, "trajectory() -> Trajectory: the active trajectory")
      .def("goal_reached",
           [](const Replanner& r, const Eigen::Vector3d& p, const Eigen::Vector3d& v) {
             State s;
             s.p = p, s.v = v;
             return r.goal_reached(s);
           },
           py::arg("p"), py::arg("v"),
           "goal_reached(p, v) -> bool: at the route's end (within 0.1 m) and at rest (within 0.05 m/s)");
}

}  // namespace

PYBIND11_MODULE(_atrs, m) {
  m.doc() = "ATRS core (C++): consensus-ADMM trajectory optimization over corridor chains, with learned re-splitting. "
            "Import the package `atrs`, not this extension.";
  py::register_exception_translator([](std::exception_ptr p) {
    try {
      if (p) std::rethrow_exception(p);
    } catch (const std::invalid_argument& e) {  // JsonError and ProblemError included
      try {
        const py::object cls = py::module_::import("atrs._types").attr("InputError");
        PyErr_SetObject(cls.ptr(), cls(e.what()).ptr());
      } catch (const py::error_already_set&) {
        PyErr_SetString(PyExc_ValueError, e.what());
      }
    }
  });
  m.attr("OBS_DIM") = rl::kObsDim;
  m.attr("PAPER_OBS_DIM") = rl::kPaperObsDim;
  m.attr("ACT_DIM") = rl::kActDim;
  m.attr("OBSERVATION_NAMES") = rl::observation_layout();
  m.attr("ACTION_NAMES") = rl::action_layout();

  bind_problem(m);
  bind_solver(m);
  bind_policy_and_env(m);
  bind_deployment(m);
  bind_replanner(m);
}
