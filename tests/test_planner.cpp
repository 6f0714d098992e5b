// The deployment library (atrs::planner, linked as the shared library users get) and atrs replan.
// Oracles: CadmmSolver on the same problem, Trajectory evaluation, the dense feasibility check
// against the input corridors, and the input problem's boundary states.
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>

#include <unistd.h>

#include "support/files.hpp"

#include <catch2/catch.hpp>
#include <nlohmann/json.hpp>

#include "atrs/planner.hpp"
#include "atrs/rl/env.hpp"

namespace fs = std::filesystem;
using namespace atrs;

namespace {

const std::string kData = std::string(ATRS_SOURCE_DIR) + "/data";

using atrs::testing::slurp;

std::vector<const Polytope*> corridors_of(const Problem& pb, const std::vector<int>& origin) {
  std::vector<const Polytope*> out;
  for (int o : origin) out.push_back(&pb.segments.at(static_cast<size_t>(o)).corridor);
  return out;
}

double max_coeff_diff(const Trajectory& a, const Trajectory& b) {
  double d = 0;
  for (int i = 0; i < a.num_segments(); ++i) {
    d = std::max(d, (a.pieces()[i].coeffs - b.pieces()[i].coeffs).cwiseAbs().maxCoeff());
    d = std::max(d, std::abs(a.pieces()[i].duration - b.pieces()[i].duration));
  }
  return d;
}

/// The 40 m x 20 m forest of the map-planning tests, with start (2, 10, 2) and goal (36, 10, 2)
/// moved to free space if the draw put an obstacle there (deterministic: seed 3).
struct ForestScene {
  PlanningMap map;
  State start, goal;
};
ForestScene forest_scene() {
  envgen::MapSettings ms;
  ms.kind = envgen::MapKind::forest;
  ms.size = {40, 20, 5};
  ms.forest_cubes = 40;
  ms.seed = 3;
  ForestScene sc{PlanningMap::from_settings(ms), {}, {}};
  sc.start.p = {2, 10, 2};
  sc.goal.p = {36, 10, 2};
  for (State* s : {&sc.start, &sc.goal})
    for (int k = 0; k < 20 && sc.map.clearance.occupied_at(s->p); ++k) s->p.y() += 0.5;
  return sc;
}

}  // namespace

TEST_CASE("planner method none gives CadmmSolver's result on the same problem", "[planner]") {
  // Short instances converge, the first medium one of the set hits the iteration cap.
  const auto shorts = load_problem_set(kData + "/problems/perlin_0.2_short.json");
  const auto mediums = load_problem_set(kData + "/problems/forest_medium.json");
  const int which = GENERATE(0, 1, 2, 3, 100);
  const Problem& pb = which < 100 ? shorts.at(static_cast<size_t>(which)) : mediums.at(0);
  CAPTURE(which, pb.num_segments());
  CadmmSettings st;
  st.num_threads = 1;
  CadmmSolver solver(st);
  solver.setup(pb);
  const CadmmResult ref = solver.solve();

  PlannerOptions opt;
  opt.method = PlannerMethod::none;
  opt.threads = 1;
  Planner planner(opt);
  const PlanResult r = planner.plan(pb);
  CHECK(r.status == ref.info.status);
  CHECK(r.success == ref.success);
  CHECK(r.iterations == ref.info.iterations);
  CHECK(r.num_splits == 0);
  REQUIRE(r.trajectory.num_segments() == ref.trajectory.num_segments());
  CHECK(max_coeff_diff(r.trajectory, ref.trajectory) == 0.0);
  CHECK(r.inference_ms >= 0.0);
  CHECK(r.solve_ms > 0.0);
  CHECK(r.total_ms >= r.solve_ms);
}

TEST_CASE("planner with splits: piece origins map every piece to its input corridor", "[planner]") {
  const auto set = load_problem_set(kData + "/problems/perlin_0.2_medium.json");
  PlannerOptions opt;
  opt.method = PlannerMethod::heuristic;
  opt.split_after_refinement = false;  // polished, the chain is certified at its first refinement, unsplit
  Planner planner(opt);
  const Problem& pb = set.at(0);
  const PlanResult r = planner.plan(pb);
  REQUIRE(r.num_splits > 0);
  REQUIRE(static_cast<int>(r.piece_origin.size()) == r.trajectory.num_segments());
  CHECK(r.trajectory.num_segments() == pb.num_segments() + r.num_splits);
  int split_pieces = 0;
  for (size_t i = 0; i < r.piece_origin.size(); ++i) {
    if (i > 0) CHECK(r.piece_origin[i] >= r.piece_origin[i - 1]);
    split_pieces += r.piece_split[i] ? 1 : 0;
  }
  CHECK(split_pieces >= 2);
  CHECK(split_pieces <= 2 * r.num_splits);
  // Independent re-check: the same dense report against the *input* corridors via the origins.
  const FeasibilityReport fr = check_feasibility(r.trajectory, corridors_of(pb, r.piece_origin), pb.limits, pb.start,
                                                 pb.goal, r.feasibility.samples_per_segment);
  CHECK(fr.max_corridor_violation == Approx(r.feasibility.max_corridor_violation).margin(1e-12));
  CHECK(fr.max_continuity_gap == Approx(r.feasibility.max_continuity_gap).margin(1e-12));
}

TEST_CASE("planner decision-loop defaults are the environment's (the policy's training settings)", "[planner]") {
  const PlannerOptions p;
  const rl::EnvSettings e;
  CHECK(p.decision_interval == e.decision_interval);
  CHECK(p.gate_threshold == e.gate_threshold);
  CHECK(p.n_max_factor == e.n_max_factor);
  CHECK(p.hard_cap_factor == e.hard_cap_factor);
  CHECK(p.min_split_duration == e.min_split_duration);
  CHECK(p.split_after_refinement == e.split_after_refinement);
}

TEST_CASE("planner with the shipped policy reports inference apart from solve", "[planner][policy]") {
  // At the speed limit (time tightness above the file's gate) the policy is asked at every step
  // (from the first with split_after_refinement off; polished, it would wait for iteration 25,
  // where these chains are certified).
  const auto set = load_problem_set(kData + "/problems/perlin_0.2_short_limit.json");
  PlannerOptions opt;
  opt.method = PlannerMethod::policy;
  opt.policy_path = kData + "/models/atrs_policy.pt";
  opt.split_after_refinement = false;
  Planner planner(opt);
  int successes = 0;
  for (int i = 0; i < 3; ++i) {
    const PlanResult r = planner.plan(set.at(static_cast<size_t>(i)));
    successes += r.success ? 1 : 0;
    CHECK(r.inference_ms > 0.0);
    CHECK(r.solve_ms > 0.0);
    // The solver's own timers (setup, iterations, splits) lie inside the non-inference part.
    CHECK(r.solve_ms + 1e-6 >= 1e3 * (r.info.setup_time + r.info.solve_time));
    CHECK(r.solve_ms + r.inference_ms == Approx(r.total_ms));
  }
  CHECK(successes >= 2);
}

TEST_CASE("planner method rule runs rl::RulePolicy: the same episode as run_episode with that rule", "[planner]") {
  // The shipped policy's teacher (configs/train_policy.json demo.rule) on the at-limit chains,
  // where it splits; oracle: the C++ episode loop with the same rule and decision settings.
  const auto problems = load_problem_set(kData + "/problems/perlin_0.2_short_limit.json");
  PlannerOptions opt;
  opt.method = planner_method_from_string("rule");
  opt.solver = CadmmSettings::tight_durations();
  opt.solver.stop.polish = false;
  opt.rule.key = 4;
  opt.rule.eta = 0.3;
  opt.rule.max_fill = 0.672;
  opt.rule.min_time_tightness = 0.93;
  Planner planner(opt);
  int splits = 0;
  for (int i = 0; i < 4; ++i) {
    const Problem& pb = problems.at(static_cast<size_t>(i));
    const PlanResult r = planner.plan(pb);
    rl::EnvSettings env;
    env.solver = opt.solver;
    env.solver.num_threads = opt.threads;
    rl::ResplitEnv e(pb, 0, env);
    rl::RulePolicy rule(opt.rule);
    const rl::EpisodeResult want = rl::run_episode(e, rule);
    CHECK(r.iterations == want.iterations);
    CHECK(r.num_splits == want.splits);
    CHECK(r.success == want.success);
    splits += r.num_splits;
  }
  CHECK(splits > 0);  // the rule acts on these chains
  CHECK(std::string(to_string(PlannerMethod::rule)) == "rule");
  opt.rule.eta = 0.5;
  CHECK_THROWS_WITH(Planner(opt), Catch::Contains("planner.rule.eta"));
}

TEST_CASE("the shipped policy's gate: below its time tightness the policy is not asked and the plan is TOP's",
          "[planner][policy]") {
  // The generator's default durations (speed factor 0.6, time tightness ~0.6) lie below the gate
  // the file records (0.85, atrs export --min-time-tightness): no inference, TOP's iterations and
  // trajectory. An explicit gate of 0 asks the policy again.
  const auto set = load_problem_set(kData + "/problems/perlin_0.2_short.json");
  PlannerOptions opt;
  opt.method = PlannerMethod::policy;
  opt.policy_path = kData + "/models/atrs_policy.pt";
  Planner gated(opt);
  opt.min_time_tightness = 0.0;
  opt.split_after_refinement = false;  // asked from the first step (polished, these are certified at 25)
  Planner ungated(opt);
  Planner top(PlannerOptions{});
  for (int i = 0; i < 4; ++i) {
    const Problem& pb = set.at(static_cast<size_t>(i));
    const PlanResult g = gated.plan(pb), u = ungated.plan(pb), t = top.plan(pb);
    CHECK(g.inference_ms == 0.0);
    CHECK(u.inference_ms > 0.0);
    CHECK(g.num_splits == 0);
    CHECK(g.iterations == t.iterations);
    CHECK(g.trajectory.energy() == t.trajectory.energy());
  }
  opt.min_time_tightness = 5.0;
  CHECK_THROWS_WITH(Planner(opt), Catch::Contains("min_time_tightness"));
}

namespace {
// The solver settings the shipped policy was trained with, as its file records them: the tight
// preset without polishing, with the refinement's first working set of that time (rows within
// 0.05 m and 2 % of a limit; the defaults are now 1 m and 10 %, docs/BENCHMARKS.md, "Where a
// polished solve's time goes").
CadmmSettings shipped_policy_solver() {
  CadmmSettings s = CadmmSettings::tight_durations();
  s.stop.polish = false;
  s.stop.refine_near_corridor = 0.05;
  s.stop.refine_near_limit = 0.02;
  return s;
}
}  // namespace

TEST_CASE("the shipped policy splits where durations are at the speed limit, solves what TOP solves in fewer iterations",
          "[planner][policy]") {
  // The bundled Map A short chains generated with cruise at v_max (perlin_0.2_short_limit.json:
  // speed factor 1.0, seed 121, neither a training nor an evaluation seed), every method on the
  // tight preset without polishing (the settings the policy was trained on, and the fixed
  // structure's best there: docs/BENCHMARKS.md, "Re-splitting in each regime and mode"). Oracles:
  // TOP on the same problems, and the dense re-check of every policy trajectory against the input
  // corridors.
  const auto problems = load_problem_set(kData + "/problems/perlin_0.2_short_limit.json");
  REQUIRE(problems.size() == 8);
  PlannerOptions top;
  top.solver = shipped_policy_solver();
  PlannerOptions pol;  // the solver from the policy file: the settings recorded by atrs export
  pol.method = PlannerMethod::policy;
  pol.policy_path = kData + "/models/atrs_policy.pt";
  pol.solver_from_policy = true;
  Planner p_top(top), p_pol(pol);
  CadmmSettings expect = top.solver;
  expect.num_threads = pol.threads;
  CHECK(settings_to_json(p_pol.solver_settings()) == settings_to_json(expect));
  const int cap = top.solver.max_iterations;
  int it_top = 0, it_pol = 0, splits = 0, ok_top = 0, ok_pol = 0;
  for (const Problem& pb : problems) {
    const PlanResult a = p_top.plan(pb), b = p_pol.plan(pb);
    CHECK(a.num_splits == 0);
    it_top += a.success ? a.iterations : cap;
    it_pol += b.success ? b.iterations : cap;
    ok_top += a.success ? 1 : 0;
    ok_pol += b.success ? 1 : 0;
    splits += b.num_splits;
    if (b.success) {
      const FeasibilityReport fr = check_feasibility(b.trajectory, corridors_of(pb, b.piece_origin), pb.limits,
                                                     pb.start, pb.goal, 100);
      CHECK(fr.within(top.solver.feasibility));
    }
  }
  CHECK(splits > 0);
  CHECK(ok_pol >= ok_top);
  CHECK(it_pol < it_top);
}

TEST_CASE("at the generator's default durations the shipped policy needs at most TOP's iterations plus 2 %",
          "[planner][policy]") {
  // The bundled Map A short chains at the default speed factor 0.6, both methods on the default
  // solver without polishing (what `atrs evaluate` and the MDP use there). Oracle: TOP on the
  // same problems; a split that costs iterations there is the failure this guards against. Both
  // with the file's gate (which these chains are below) and without it (the network's own bids).
  const auto problems = load_problem_set(kData + "/problems/perlin_0.2_short.json");
  PlannerOptions top;
  top.solver = CadmmSettings::admm_only();
  const int cap = top.solver.max_iterations;
  Planner p_top(top);
  for (const double gate : {-1.0, 0.0}) {
    CAPTURE(gate);
    PlannerOptions pol = top;
    pol.method = PlannerMethod::policy;
    pol.policy_path = kData + "/models/atrs_policy.pt";
    pol.min_time_tightness = gate;
    Planner p_pol(pol);
    long it_top = 0, it_pol = 0;
    int ok_top = 0, ok_pol = 0;
    for (const Problem& pb : problems) {
      const PlanResult a = p_top.plan(pb), b = p_pol.plan(pb);
      it_top += a.success ? a.iterations : cap;
      it_pol += b.success ? b.iterations : cap;
      ok_top += a.success ? 1 : 0;
      ok_pol += b.success ? 1 : 0;
    }
    CAPTURE(it_top, it_pol, problems.size());
    CHECK(ok_pol >= ok_top);
    CHECK(static_cast<double>(it_pol) <= 1.02 * static_cast<double>(it_top));
  }
}

TEST_CASE("solver_from_policy takes the training run's solver settings, or says why not", "[planner][policy]") {
  // The shipped policy was trained on the tight preset without polishing (configs/train_policy.json).
  PlannerOptions opt;
  opt.method = PlannerMethod::policy;
  opt.policy_path = kData + "/models/atrs_policy.pt";
  opt.solver_from_policy = true;
  opt.solver.max_iterations = 7;  // replaced
  const Planner p(opt);
  CadmmSettings expect = shipped_policy_solver();
  expect.num_threads = 1;
  CHECK(settings_to_json(p.solver_settings()) == settings_to_json(expect));
  opt = PlannerOptions{};
  opt.solver_from_policy = true;
  CHECK_THROWS_WITH(Planner(opt), Catch::Contains("planner.solver_from_policy"));
}

TEST_CASE("planner options are validated with the field named", "[planner]") {
  PlannerOptions opt;
  opt.method = PlannerMethod::policy;
  CHECK_THROWS_WITH(Planner(opt), Catch::Contains("planner.policy_path"));
  opt.policy_path = kData + "/problems/perlin_0.2_short.json";  // not TorchScript
  CHECK_THROWS_WITH(Planner(opt), Catch::Contains("perlin_0.2_short.json"));
  opt = PlannerOptions{};
  opt.policy_path = "x.pt";
  CHECK_THROWS_WITH(Planner(opt), Catch::Contains("method is none"));
  opt = PlannerOptions{};
  opt.decision_interval = 0;
  CHECK_THROWS_WITH(Planner(opt), Catch::Contains("planner.decision_interval"));
  opt = PlannerOptions{};
  opt.solver.stop.gap_rel = -1;
  CHECK_THROWS_AS(Planner(opt), std::invalid_argument);
  CHECK_THROWS_AS(planner_method_from_string("tops"), std::invalid_argument);
}

TEST_CASE("CSV samples agree with Trajectory evaluation on a uniform time grid", "[planner][csv]") {
  const auto set = load_problem_set(kData + "/problems/perlin_0.2_short.json");
  Planner planner;
  const Trajectory traj = planner.plan(set.at(0)).trajectory;
  const double rate = GENERATE(7.0, 50.0, 200.0);
  CAPTURE(rate);
  std::istringstream csv(trajectory_to_csv(traj, rate));
  std::string line;
  std::getline(csv, line);
  CHECK(line == "t,px,py,pz,vx,vy,vz,ax,ay,az,jx,jy,jz");
  long k = 0;
  double max_err = 0;
  while (std::getline(csv, line)) {
    std::vector<double> v;
    std::stringstream ls(line);
    std::string cell;
    while (std::getline(ls, cell, ',')) v.push_back(std::stod(cell));
    REQUIRE(v.size() == 13);
    CHECK(v[0] == Approx(static_cast<double>(k) / rate).margin(1e-9));
    for (int r = 0; r < 4; ++r) {
      const Vec3 e = traj.evaluate(v[0], r);
      for (int c = 0; c < 3; ++c) max_err = std::max(max_err, std::abs(v[1 + 3 * r + c] - e[c]) / (1.0 + std::abs(e[c])));
    }
    ++k;
  }
  CHECK(k == static_cast<long>(std::floor(traj.total_duration() * rate + 1e-9)) + 1);
  CHECK((k - 1) / rate <= traj.total_duration() + 1e-12);
  CHECK(max_err < 1e-7);
  CHECK_THROWS_AS(trajectory_to_csv(traj, 0.0), std::invalid_argument);
  CHECK_THROWS_AS(trajectory_to_csv(traj, NAN), std::invalid_argument);
}

TEST_CASE("slice_trajectory reproduces the original between the cut times", "[planner]") {
  const auto set = load_problem_set(kData + "/problems/perlin_0.2_short.json");
  Planner planner;
  const Trajectory traj = planner.plan(set.at(1)).trajectory;
  const double T = traj.total_duration();
  const double t0 = GENERATE(0.0, 0.37, 2.5), len = GENERATE(0.25, 3.0, 1e3);
  CAPTURE(t0, len);
  const Trajectory s = slice_trajectory(traj, t0, t0 + len);
  CHECK(s.total_duration() == Approx(std::min(T, t0 + len) - t0).margin(1e-12));
  for (int k = 0; k <= 50; ++k) {
    const double tau = s.total_duration() * k / 50.0;
    for (int r = 0; r < 4; ++r) {
      const Vec3 a = s.evaluate(tau, r), b = traj.evaluate(t0 + tau, r);
      CHECK((a - b).norm() <= 1e-8 * (1.0 + b.norm()));
    }
  }
  const State x = state_at(traj, t0);
  CHECK((x.v - traj.velocity(t0)).norm() == 0.0);
}

TEST_CASE("plan from a map: front end and solve from a moving start state", "[planner][map]") {
  ForestScene sc = forest_scene();
  const PlanningMap& map = sc.map;
  State start = sc.start, goal = sc.goal;
  start.v = {1.5, 0.2, 0};
  start.a = {0.5, 0, 0};
  PlannerOptions opt;
  opt.method = PlannerMethod::heuristic;
  Planner planner(opt);
  const MapPlanResult m = planner.plan(map, start, goal);
  REQUIRE(m.front_end.status == FrontEndStatus::ok);
  const Problem& pb = m.front_end.problem;
  CHECK(pb.num_segments() >= 8);  // >= 34 m in pieces of <= 4.5 m
  CHECK(m.front_end.astar_ms > 0.0);
  CHECK(m.front_end.corridor_ms > 0.0);
  for (const auto& seg : pb.segments) CHECK(seg.duration > 0.0);
  REQUIRE(m.success);
  // The trajectory leaves from the given state and arrives at rest at the goal.
  const Trajectory& tr = m.plan.trajectory;
  CHECK((tr.evaluate(0, 0) - start.p).norm() < 1e-3);
  CHECK((tr.evaluate(0, 1) - start.v).norm() < 1e-3);
  CHECK((tr.evaluate(0, 2) - start.a).norm() < 1e-2);
  CHECK((tr.evaluate(tr.total_duration(), 0) - goal.p).norm() < 1e-3);
  CHECK(tr.evaluate(tr.total_duration(), 1).norm() < 1e-3);
  // Densely inside the corridors, which hold no inflated obstacle: check the map directly too.
  int blocked = 0;
  for (int k = 0; k <= 2000; ++k)
    blocked += map.inflated.occupied_at(tr.position(tr.total_duration() * k / 2000.0)) ? 1 : 0;
  CHECK(blocked <= 20);  // corridors exclude obstacle voxel centres, not whole voxels
  State blocked_start = start;
  blocked_start.p = {-1, 10, 2};
  CHECK(planner.plan(map, blocked_start, goal).front_end.status == FrontEndStatus::start_blocked);
}

TEST_CASE("front end: goal_velocity_along_path keeps the goal speed along the last piece", "[planner][map]") {
  ForestScene sc = forest_scene();
  const PlanningMap& map = sc.map;
  const State start = sc.start;
  State goal = sc.goal;
  goal.v = {0.0, 1.8, 0.0};  // across the route (which runs along +x): as a global route's tangent can
  FrontEndSettings fs;
  const FrontEndResult as_given = build_problem(map, start, goal, fs);
  REQUIRE(as_given.status == FrontEndStatus::ok);
  CHECK((as_given.problem.goal.v - goal.v).norm() == 0.0);  // default: the goal state as given
  fs.goal_velocity_along_path = true;
  const FrontEndResult aligned = build_problem(map, start, goal, fs);
  REQUIRE(aligned.status == FrontEndStatus::ok);
  const auto& kn = aligned.problem.knots;
  const Eigen::Vector3d last = (kn[kn.size() - 1] - kn[kn.size() - 2]).normalized();
  CHECK(aligned.problem.goal.v.norm() == Approx(1.8).epsilon(1e-12));
  CHECK(aligned.problem.goal.v.normalized().dot(last) == Approx(1.0).epsilon(1e-12));
  CHECK(last.x() > 0.5);  // the last piece does head towards the goal, not across
  // The durations do not depend on the direction (the speed profile uses ||goal.v|| only).
  for (int i = 0; i < aligned.problem.num_segments(); ++i)
    CHECK(aligned.problem.segments[i].duration == as_given.problem.segments[i].duration);
  // A goal at rest stays at rest.
  goal.v.setZero();
  CHECK(build_problem(map, start, goal, fs).problem.goal.v.norm() == 0.0);
}

namespace {
/// Open space with one pillar ahead-right of a start that moves fast along +x while the goal lies
/// along +y: the A* path heads up +y and its first corridor is cut by the pillar's tangent plane
/// across the start's velocity.
PlanningMap pillar_map() {
  envgen::VoxelMap raw({-3, -3, 0}, 0.1, 80, 160, 30);
  for (int k = 0; k < raw.nz(); ++k)
    for (int j = 0; j < raw.ny(); ++j)
      for (int i = 0; i < raw.nx(); ++i) {
        const Eigen::Vector3d c = raw.center(i, j, k);
        if (c.x() > 0.9 && c.x() < 1.3 && c.y() > 1.2 && c.y() < 1.8) raw.set(i, j, k, true);
      }
  return PlanningMap::from_raw(raw, 0.3, 0.5);
}
/// Largest a_n = v_n^2 / (2 dist) over the faces of `c` the start moves towards: a trajectory with
/// |a| <= a_max that starts there stays behind every face only if this is <= a_max.
double stop_deceleration(const Polytope& c, const State& s) {
  double worst = 0;
  for (int r = 0; r < c.rows(); ++r) {
    const Eigen::Vector3d n = c.A.row(r).transpose();
    const double dist = (c.b[r] - n.dot(s.p)) / n.norm(), vn = n.dot(s.v) / n.norm();
    if (vn > 0) worst = std::max(worst, vn * vn / (2 * std::max(dist, 1e-12)));
  }
  return worst;
}
}  // namespace

TEST_CASE("front end: start_braking_piece keeps the start's straight stop in the first corridor", "[planner][map]") {
  const PlanningMap map = pillar_map();
  State start, goal;
  start.p = {0, 0, 1.5};
  start.v = {2.9, 0, 0};
  goal.p = {0, 10, 1.5};
  FrontEndSettings fs;
  const FrontEndResult plain = build_problem(map, start, goal, fs);
  REQUIRE(plain.status == FrontEndStatus::ok);
  CHECK_FALSE(plain.start_braking);
  const double a_b = fs.accel_factor * fs.limits.a_max;
  const Eigen::Vector3d p_b = start.p + start.v.squaredNorm() / (2 * a_b) * start.v.normalized();
  const Polytope& c0 = plain.problem.segments[0].corridor;
  // The scene does what it is built for: the plain first corridor cuts the stop, so sharply that
  // the plain problem is infeasible as posed (measured: 6.5 m/s^2 needed against a_max = 5).
  REQUIRE_FALSE(c0.contains(p_b));
  CHECK(stop_deceleration(c0, start) > fs.limits.a_max);

  fs.start_braking_piece = true;
  const FrontEndResult braking = build_problem(map, start, goal, fs);
  REQUIRE(braking.status == FrontEndStatus::ok);
  CHECK(braking.start_braking);
  const Problem& pb = braking.problem;
  REQUIRE(pb.knots.size() >= 3);
  CHECK((pb.knots[0] - start.p).norm() == 0.0);
  CHECK((pb.knots[1] - p_b).norm() < 1e-12);
  CHECK(pb.segments[0].corridor.contains(start.p));
  CHECK(pb.segments[0].corridor.contains(p_b));
  CHECK((pb.knots.back() - goal.p).norm() == 0.0);
  CHECK(stop_deceleration(pb.segments[0].corridor, start) <= a_b + 1e-9);  // measured 1.0 m/s^2

  // Solved (success = certified and densely feasible); the plain problem, infeasible, is not.
  PlannerOptions opt;
  opt.solver = CadmmSettings::tight_durations();
  Planner planner(opt);
  CHECK(planner.plan(pb).success);
  CHECK_FALSE(planner.plan(plain.problem).success);

  // A start whose stop stays in the first corridor keeps the plain path: at rest, and slow.
  for (const double speed : {0.0, 0.5}) {
    CAPTURE(speed);
    State s = start;
    s.v = {speed, 0, 0};
    fs.start_braking_piece = false;
    const FrontEndResult off = build_problem(map, s, goal, fs);
    fs.start_braking_piece = true;
    const FrontEndResult on = build_problem(map, s, goal, fs);
    REQUIRE(on.status == FrontEndStatus::ok);
    CHECK_FALSE(on.start_braking);
    CHECK(on.problem.knots == off.problem.knots);
    CHECK(on.problem.segments[0].corridor.b == off.problem.segments[0].corridor.b);
  }
}

TEST_CASE("atrs config prints the presets, with --admm-only without polishing", "[planner][cli]") {
  const fs::path out = fs::temp_directory_path() / ("atrs_config_" + std::to_string(::getpid()) + ".json");
  auto printed = [&](const std::string& args) {
    const std::string cmd = std::string(ATRS_BINARY) + " config " + args + " > " + out.string() + " 2>/dev/null";
    REQUIRE(std::system(cmd.c_str()) == 0);
    return settings_from_json(slurp(out));
  };
  CHECK(settings_to_json(printed("")) == settings_to_json(CadmmSettings{}));
  CHECK(settings_to_json(printed("--admm-only")) == settings_to_json(CadmmSettings::admm_only()));
  CHECK(settings_to_json(printed("--preset tight")) == settings_to_json(CadmmSettings::tight_durations()));
  CadmmSettings tight_admm = CadmmSettings::tight_durations();
  tight_admm.stop.polish = false;
  CHECK(settings_to_json(printed("--preset tight --admm-only")) == settings_to_json(tight_admm));
  fs::remove(out);
}

TEST_CASE("atrs replan writes summary.json with the cycle figures", "[planner][cli]") {
  const fs::path dir = fs::temp_directory_path() / ("atrs_replan_" + std::to_string(::getpid()));
  fs::remove_all(dir);
  // atrs replan on a 40 m forest route into `out`, returning its summary.json.
  const auto replan = [](const std::string& args, const fs::path& out) {
    const std::string cmd = std::string(ATRS_BINARY) + " replan --map forest --seed 2 --route-length 40 --horizon 8 " +
                            args + " --out " + out.string() + " >/dev/null 2>&1";
    REQUIRE(std::system(cmd.c_str()) == 0);
    return nlohmann::json::parse(slurp(out / "summary.json"));
  };
  const auto s = replan("--cycles 4 --method heuristic", dir);
  for (const char* k : {"cycles", "failed_cycles", "latency_ms_median", "latency_ms_p99", "splits"}) {
    CAPTURE(k);
    CHECK(s.contains(k));
  }
  CHECK(s.at("cycles") == 4);
  CHECK(s.at("failed_cycles").get<int>() >= 0);
  CHECK(s.at("failed_cycles").get<int>() <= 4);
  CHECK(s.at("latency_ms_median").get<double>() > 0.0);
  CHECK(s.at("latency_ms_p99").get<double>() >= s.at("latency_ms_median").get<double>());
  CHECK(s.at("global").at("top").at("iterations").get<int>() > 0);
  // Without --method and --policy: the learned method with the shipped policy next to the binary.
  const auto s2 = replan("--cycles 2", dir / "default");
  CHECK(s2.at("method") == "atrs");
  CHECK(fs::equivalent(s2.at("policy").get<std::string>(), kData + "/models/atrs_policy.pt"));
  // --method rule: the planner's fixed rule (PlannerMethod::rule), no policy file needed.
  const auto s3 = replan("--cycles 2 --method rule", dir / "rule");
  CHECK(s3.at("method") == "rule");
  CHECK(s3.at("failed_cycles") == 0);
  // One CSV row per cycle; the executed trajectory covers cycles x period and is continuous.
  std::ifstream csv(dir / "cycles.csv");
  std::string line;
  int rows = -1;
  while (std::getline(csv, line)) ++rows;
  CHECK(rows == 4);
  const Trajectory exec = trajectory_from_json(slurp(dir / "executed.json"));
  CHECK(exec.total_duration() == Approx(4 * 0.25));
  // Joints are continuous to the solver's accepted continuity gap (a new local trajectory meets the
  // state it starts from to that tolerance, as do its own knots).
  const double gap = FeasibilityTolerances{}.continuity;
  for (int i = 1; i < exec.num_segments(); ++i)
    for (int r = 0; r < 3; ++r) {
      CAPTURE(i, r);
      CHECK((exec.evaluate_piece(i - 1, exec.pieces()[i - 1].duration, r) - exec.evaluate_piece(i, 0, r)).cwiseAbs().maxCoeff() <= gap);
    }
  CHECK(s.at("failed_cycles").get<int>() == 0);
  fs::remove_all(dir);
}

TEST_CASE("atrs replan rejects bad input with exit status 2", "[planner][cli]") {
  auto status = [](const std::string& args) {
    const int rc = std::system((std::string(ATRS_BINARY) + " replan " + args + " >/dev/null 2>&1").c_str());
    return WIFEXITED(rc) ? WEXITSTATUS(rc) : -1;
  };
  const std::string out = (fs::temp_directory_path() / ("atrs_replan_bad_" + std::to_string(::getpid()))).string();
  CHECK(status("--method magic --out " + out) == 2);                      // unknown method
  CHECK(status("--policy /nonexistent/policy.pt --out " + out) == 2);     // missing file
  CHECK(status("--map moon --out " + out) == 2);                           // unknown map kind
  CHECK(status("--horizon -3 --out " + out) == 2);                         // out of range
  CHECK_FALSE(fs::exists(fs::path(out) / "summary.json"));
}

// ---------------------------------------------------------------------------------------------
// atrs::Replanner: the receding-horizon cycle as a library.

#include "atrs/replan_simulation.hpp"
#include "atrs/replanner.hpp"

namespace {

/// An empty 40 x 10 x 4 m map (the grid's outside counts as occupied) and a straight route.
envgen::VoxelMap open_map() { return envgen::VoxelMap(Eigen::Vector3d::Zero(), 0.25, 160, 40, 16); }
std::vector<Eigen::Vector3d> straight_route() { return {Eigen::Vector3d(2, 5, 2), Eigen::Vector3d(36, 5, 2)}; }

}  // namespace

TEST_CASE("replanner: map updates equal a fresh inflation of the updated raw map", "[planner][replan]") {
  envgen::MapSettings ms;
  ms.kind = envgen::MapKind::perlin;
  ms.size = Eigen::Vector3d(30, 20, 4);
  ms.density = 0.15;
  ms.seed = 3;
  envgen::VoxelMap raw = envgen::make_map(ms);
  ReplannerOptions opt;
  Replanner rp(raw, {Eigen::Vector3d(1, 1, 2), Eigen::Vector3d(29, 19, 2)}, opt);
  auto apply = [&](const Eigen::Vector3d& lo, const Eigen::Vector3d& hi, bool occ) {  // the oracle's own update
    for (long idx = 0; idx < raw.size(); ++idx) {
      const Eigen::Vector3d c = raw.center(idx);
      if ((c.array() >= lo.array()).all() && (c.array() <= hi.array()).all()) raw.set(idx, occ);
    }
  };
  const Eigen::Vector3d lo(10.1, 4.0, 0.0), hi(13.4, 9.2, 4.0);
  rp.update_map(lo, hi, true);
  apply(lo, hi, true);
  PlanningMap fresh = PlanningMap::from_raw(raw, opt.robot_radius, opt.path_clearance);
  CHECK(rp.map().inflated.cells() == fresh.inflated.cells());
  CHECK(rp.map().clearance.cells() == fresh.clearance.cells());
  // Clearing part of it (and of the original obstacles) too.
  const Eigen::Vector3d lo2(11.0, 2.0, 0.5), hi2(20.0, 8.0, 3.0);
  rp.update_map(lo2, hi2, false);
  apply(lo2, hi2, false);
  fresh = PlanningMap::from_raw(raw, opt.robot_radius, opt.path_clearance);
  CHECK(rp.map().inflated.cells() == fresh.inflated.cells());
  CHECK(rp.map().clearance.cells() == fresh.clearance.cells());
  CHECK_THROWS_WITH(rp.update_map(hi, lo, true), Catch::Contains("update_map"));
  Replanner inflated_only(PlanningMap::from_raw(raw), {Eigen::Vector3d(1, 1, 2), Eigen::Vector3d(29, 19, 2)});
  CHECK_THROWS_AS(inflated_only.update_map(lo, hi, true), std::logic_error);
}

TEST_CASE("simulated replanning executes each cycle's trajectory for one period, continuously", "[planner][replan]") {
  Replanner rp(open_map(), straight_route());
  State start;
  start.p = straight_route().front();
  std::vector<State> starts;
  std::vector<double> times;
  const SimulationResult sim = simulate_replanning(rp, start, {12, 0.25}, [&](const SimulatedCycle& c) {
    starts.push_back(c.start);
    times.push_back(c.t);
    CHECK(c.result->success);
  });
  REQUIRE(sim.cycles == 12);
  CHECK(sim.failed == 0);
  CHECK(sim.latency_ms.size() == 12);
  // Oracle: the executed trajectory lasts exactly the executed periods, and cycle c starts where
  // the flown trajectory is at t = 0.25 c (the executor tracks perfectly).
  CHECK(sim.executed.total_duration() == Approx(12 * 0.25).epsilon(1e-12));
  for (int c = 0; c < 12; ++c) {
    CAPTURE(c);
    CHECK(times[static_cast<std::size_t>(c)] == Approx(0.25 * c));
    CHECK((sim.executed.position(0.25 * c) - starts[static_cast<std::size_t>(c)].p).norm() < 1e-6);
  }
  CHECK(starts.back().v.norm() > 0.5);  // under way
  CHECK(median({3.0, 1.0, 2.0}) == 2.0);
  CHECK(percentile({5.0, 1.0, 4.0, 2.0, 3.0}, 99) == 5.0);
  CHECK_THROWS_WITH(simulate_replanning(rp, start, {0, 0.25}), Catch::Contains("simulation.cycles"));
  CHECK_THROWS_WITH(simulate_replanning(rp, start, {3, 0.0}), Catch::Contains("simulation.period"));
}

TEST_CASE("replanner: continuity across switches, a blocked route keeps the previous trajectory", "[planner][replan]") {
  Replanner rp(open_map(), straight_route());
  CHECK_FALSE(rp.has_trajectory());
  CHECK(rp.reference(0.0).p == straight_route().front());
  const double period = 0.25;
  State x = rp.reference(0.0);
  double t = 0;
  int cycles = 0;
  for (; cycles < 12; ++cycles) {
    const ReplanResult r = rp.replan(x, t);
    REQUIRE(r.success);
    REQUIRE(rp.has_trajectory());
    CHECK(rp.trajectory_start() == t);
    // The new trajectory starts in the state it was planned from: position, velocity and
    // acceleration continuous at the switch.
    const Trajectory& tr = rp.trajectory();
    CHECK((tr.position(0) - r.start.p).norm() < 1e-6);
    CHECK((tr.velocity(0) - r.start.v).norm() < 1e-6);
    CHECK((tr.acceleration(0) - r.start.a).norm() < 1e-5);
    CHECK((r.start.p - x.p).norm() < 1e-12);
    CHECK(r.total_ms >= r.solve_ms);
    t += period;
    x = rp.reference(t);
  }
  CHECK(x.v.norm() > 0.5);  // under way
  // A wall across the whole corridor ahead: the route is blocked.
  const Trajectory before = rp.trajectory();
  const double before_t0 = rp.trajectory_start();
  CHECK_FALSE(rp.trajectory_blocked(t));
  rp.update_map(Eigen::Vector3d(x.p.x() + 4.0, 0, 0), Eigen::Vector3d(x.p.x() + 4.6, 10, 4), true);
  CHECK(rp.trajectory_blocked(t));
  const ReplanResult fail = rp.replan(x, t);
  CHECK_FALSE(fail.success);
  CHECK_FALSE(fail.message.empty());
  CHECK(rp.trajectory_start() == before_t0);          // the previous trajectory stays active
  CHECK(rp.trajectory().energy() == before.energy());
  // The wall opens again: the next cycle succeeds and switches.
  rp.update_map(Eigen::Vector3d(x.p.x() + 4.0, 0, 0), Eigen::Vector3d(x.p.x() + 4.6, 10, 4), false);
  CHECK_FALSE(rp.trajectory_blocked(t));
  t += period;
  x = rp.reference(t);
  CHECK(rp.replan(x, t).success);
  CHECK(rp.trajectory_start() == t);
  // Run to the goal.
  for (int c = 0; c < 200 && !rp.goal_reached(x); ++c) {
    rp.replan(x, t);
    t += period;
    x = rp.reference(t);
  }
  CHECK(rp.goal_reached(x));
}

TEST_CASE("replanner: bad input names the field", "[planner][replan][errors]") {
  CHECK_THROWS_WITH(Replanner(open_map(), {Eigen::Vector3d(2, 5, 2)}), Catch::Contains("route"));
  ReplannerOptions bad;
  bad.horizon = 0;
  CHECK_THROWS_WITH(Replanner(open_map(), straight_route(), bad), Catch::Contains("replanner.horizon"));
  bad = ReplannerOptions{};
  bad.planner.decision_interval = 0;
  CHECK_THROWS_WITH(Replanner(open_map(), straight_route(), bad), Catch::Contains("planner.decision_interval"));
  Replanner rp(open_map(), straight_route());
  State nan_state;
  nan_state.p = Eigen::Vector3d(NAN, 5, 2);
  CHECK_THROWS_WITH(rp.replan(nan_state, 0.0), Catch::Contains("replan.state"));
  CHECK(rp.replan(rp.reference(0.0), 1.0).success);
  CHECK_THROWS_WITH(rp.replan(rp.reference(0.5), 0.5), Catch::Contains("replan.time"));
  CHECK_THROWS_WITH(rp.replan(rp.reference(2.0), NAN), Catch::Contains("replan.time"));
}
