// CADMM solver: closed-form oracle, split monotonicity, honest failure reporting, thread-count
// invariance, step-wise API and invalid-input errors.
#include <catch2/catch.hpp>

#include <memory>
#include <string>

#include "atrs/solver/cadmm.hpp"
#include "support/synthetic.hpp"
#include "support/test_config.hpp"

using namespace atrs;
using namespace atrs::testing;

namespace {

double max_position_gap(const Trajectory& a, const Trajectory& b, int samples = 2000) {
  const double T = std::min(a.total_duration(), b.total_duration());
  double worst = 0;
  for (int k = 0; k <= samples; ++k) {
    const double t = T * k / samples;
    worst = std::max(worst, (a.position(t) - b.position(t)).norm());
  }
  return worst;
}

}  // namespace

TEST_CASE("oracle 1: without active constraints CADMM returns the single min-jerk quintic", "[cadmm][oracle]") {
  const int N = GENERATE(1, 3, 6, 10);
  const std::uint64_t seed = GENERATE(1, 2);
  CAPTURE(N, seed);
  ChainOptions opt;
  opt.segments = N;
  opt.seed = seed;
  const Problem pb = make_unconstrained_chain(opt);
  // Without active rows the problem is a pure consensus one, where small penalties converge
  // fastest; the optimum (checked below) does not depend on them.
  CadmmSettings st = tight_settings();
  st.rho = Penalties{1.0, 1.0, 1.0, 1.0};
  st.stop.gap_rel = 1e-11;  // positions are ~sqrt(gap) away: the chain's low modes are flat
  st.stop.gap_abs = 1e-14;
  st.max_iterations = 200000;
  const CadmmResult r = solve_problem(pb, st);
  REQUIRE(r.info.status == SolverStatus::solved);
  REQUIRE(r.success);
  const double T = r.trajectory.total_duration();
  const Trajectory single({TrajectoryPiece{
      T, min_jerk_quintic(pb.start.p, pb.start.v, pb.start.a, pb.goal.p, pb.goal.v, pb.goal.a, T)}});
  CAPTURE(r.info.iterations, r.trajectory.energy(), single.energy());
  CHECK(r.trajectory.energy() == Approx(single.energy()).epsilon(kClosedFormEnergyRel));
  CHECK(max_position_gap(r.trajectory, single) < kClosedFormPositionTol);
}

TEST_CASE("oracle 3: splitting a segment (eta = 0) never raises the optimal energy", "[cadmm][split]") {
  const std::uint64_t seed = GENERATE(1, 2, 3);
  const int which = GENERATE(0, 4, 7);
  const double ratio = GENERATE(0.3, 0.5);
  CAPTURE(seed, which, ratio);
  ChainOptions opt;
  opt.segments = 8;
  opt.seed = seed;
  const Problem pb = make_chain(opt);
  const CadmmResult base = solve_problem(pb, tight_settings());
  REQUIRE(base.success);

  CadmmSolver solver(tight_settings());
  solver.setup(pb);
  solver.step(150);  // split mid-solve, from a warm state
  solver.split({which, ratio, ratio, 0.0});
  REQUIRE(solver.num_segments() == 9);
  const CadmmResult split = solver.solve();
  REQUIRE(split.success);
  CAPTURE(base.trajectory.energy(), split.trajectory.energy());
  CHECK(split.trajectory.energy() <= base.trajectory.energy() * (1 + kSplitEnergySlack));
  CHECK(split.trajectory.total_duration() == Approx(base.trajectory.total_duration()).epsilon(1e-12));
}

TEST_CASE("split keeps the chain consistent and inflation stretches only that segment", "[cadmm][split]") {
  ChainOptions opt;
  opt.segments = 5;
  const Problem pb = make_chain(opt);
  CadmmSolver solver;
  solver.setup(pb);
  solver.step(50);
  const double T2 = solver.segment_metrics()[2].duration;
  const double total = solver.trajectory().total_duration();
  solver.split({2, 0.5, 0.3, 0.2});
  const auto& m = solver.segment_metrics();
  REQUIRE(m.size() == 6);
  CHECK(m[2].duration == Approx(1.2 * T2 * 0.3));
  CHECK(m[3].duration == Approx(1.2 * T2 * 0.7));
  CHECK(solver.trajectory().total_duration() == Approx(total + 0.2 * T2));
  CHECK(solver.corridors()[2] == solver.corridors()[3]);
  CHECK(solver.info().num_splits == 1);
  CHECK_THROWS_WITH(solver.split({6, 0.5, 0.5, 0.0}), Catch::Contains("split.segment"));
  CHECK_THROWS_WITH(solver.split({0, 0.95, 0.5, 0.0}), Catch::Contains("split.spatial_ratio"));
  CHECK_THROWS_WITH(solver.split({0, 0.5, 0.5, 0.5}), Catch::Contains("split.inflation"));
}

TEST_CASE("durations too tight to converge are reported as not successful", "[cadmm][status]") {
  ChainOptions opt;
  opt.segments = 10;
  opt.seed = 1;
  opt.speed = 3.0;  // mean speed equal to v_max: the sampled problem is infeasible
  const Problem pb = make_chain(opt);
  const CadmmResult r = solve_problem(pb, CadmmSettings{});  // default budget: 2000 iterations
  CHECK(r.info.iterations == 2000);
  CHECK(r.info.status == SolverStatus::max_iterations);
  CHECK_FALSE(r.success);
}

TEST_CASE("a solved result's feasibility report is its trajectory's dense check, after a split too", "[cadmm][status]") {
  // result() returns the stop's own dense check instead of sampling again: it must equal an
  // independent check_feasibility of the returned trajectory, field by field, and a split must
  // not leave the old report behind.
  ChainOptions opt;
  opt.segments = 12;
  opt.seed = 3;
  const Problem pb = make_chain(opt);
  CadmmSolver solver{CadmmSettings{}};
  solver.setup(pb);
  const auto same_as_fresh_check = [&](const CadmmResult& r) {
    const FeasibilityReport fresh = check_feasibility(r.trajectory, solver.corridors(), pb.limits, pb.start, pb.goal,
                                                      solver.settings().dense_samples);
    CHECK(r.feasibility.max_continuity_gap == fresh.max_continuity_gap);
    CHECK(r.feasibility.max_corridor_violation == fresh.max_corridor_violation);
    CHECK(r.feasibility.max_velocity_excess == fresh.max_velocity_excess);
    CHECK(r.feasibility.max_acceleration_excess == fresh.max_acceleration_excess);
    CHECK(r.feasibility.samples_per_segment == fresh.samples_per_segment);
  };
  const CadmmResult first = solver.solve();
  REQUIRE(first.info.status == SolverStatus::solved);
  same_as_fresh_check(first);
  // Split with inflation (the trajectory changes): the report must follow, solved or not.
  solver.split({3, 0.5, 0.5, 0.3});
  same_as_fresh_check(solver.result());
  const CadmmResult second = solver.solve();
  REQUIRE(second.info.status == SolverStatus::solved);
  same_as_fresh_check(second);
}

TEST_CASE("results do not depend on the thread count", "[cadmm][threads]") {
  ChainOptions opt;
  opt.segments = 96;  // above 2 x parallel_grain, so the TBB path runs
  opt.seed = 5;
  const Problem pb = make_chain(opt);
  std::vector<Trajectory> trajs;
  std::vector<std::vector<SegmentMetrics>> metrics;
  for (int threads : {1, 2}) {
    CadmmSettings st;
    st.num_threads = threads;
    CadmmSolver solver(st);
    solver.setup(pb);
    solver.step(120);
    solver.split({40, 0.4, 0.6, 0.1});
    solver.step(80);
    trajs.push_back(solver.trajectory());
    metrics.push_back(solver.segment_metrics());
  }
  REQUIRE(trajs[0].num_segments() == trajs[1].num_segments());
  double worst = 0;
  for (int i = 0; i < trajs[0].num_segments(); ++i) {
    worst = std::max(worst, (trajs[0].pieces()[i].coeffs - trajs[1].pieces()[i].coeffs).cwiseAbs().maxCoeff());
    CHECK(metrics[0][i].epsilon == Approx(metrics[1][i].epsilon).margin(kThreadTol));
  }
  CHECK(worst <= kThreadTol);
}

TEST_CASE("step-wise API exposes per-segment metrics that track convergence", "[cadmm][api]") {
  ChainOptions opt;
  opt.segments = 6;
  const Problem pb = make_chain(opt);
  CadmmSettings st;
  st.history_length = 5;
  st.max_iterations = 20000;
  st.stop.refine_interval = 0;  // the ADMM's own convergence is what the metrics track
  CadmmSolver solver(st);
  solver.setup(pb);
  CHECK(solver.step(10) == SolverStatus::unsolved);
  CHECK(solver.info().iterations == 10);
  const auto early = solver.segment_metrics();
  REQUIRE(early.size() == 6);
  for (const auto& m : early) {
    CHECK(m.log_epsilon_history.size() == 5);
    CHECK(m.epsilon == Approx(m.primal_residual * m.primal_residual + m.dual_residual * m.dual_residual));
    CHECK(m.left_residual * m.left_residual + m.right_residual * m.right_residual ==
          Approx(m.primal_residual * m.primal_residual));
    CHECK(m.energy > 0);
    for (double h : m.log_epsilon_history) CHECK(std::isfinite(h));
  }
  const CadmmResult r = solver.solve();
  REQUIRE(r.info.status == SolverStatus::solved);
  // Every segment's consensus residual falls by two orders of magnitude, and so does the largest
  // eps_i. (The dual residual is in units of rho, which adaptive rho raises on this chain, so
  // eps_i falls less than the primal residual does.)
  double early_max = 0, late_max = 0;
  for (int i = 0; i < 6; ++i) {
    const SegmentMetrics& late = solver.segment_metrics()[i];
    CHECK(late.primal_residual < 1e-2 * early[i].primal_residual);
    early_max = std::max(early_max, early[i].epsilon);
    late_max = std::max(late_max, late.epsilon);
  }
  CHECK(late_max < 1e-2 * early_max);
  // Per-segment energies (of the ADMM iterate, what the policy reads) sum to the iterate's energy.
  double J = 0;
  for (const auto& m : solver.segment_metrics()) J += m.energy;
  CHECK(J == Approx(solver.iterate_trajectory().energy()).epsilon(1e-9));
  // Further steps after termination do nothing.
  CHECK(solver.step(5) == SolverStatus::solved);
  CHECK(solver.info().iterations == r.info.iterations);
}

TEST_CASE("constraint multipliers in the metrics vanish where nothing binds (complementary slackness)", "[cadmm][api]") {
  const std::uint64_t seed = GENERATE(1, 2);
  CAPTURE(seed);
  ChainOptions opt;
  opt.segments = 6;
  opt.seed = seed;
  Problem pb = make_unconstrained_chain(opt);
  CadmmSettings st = tight_settings();
  st.stop.polish = false;
  st.stop.refine_interval = 0;  // the ADMM's own multipliers, converged
  auto run = [&](const Problem& p) {
    auto solver = std::make_unique<CadmmSolver>(st);
    solver->setup(p);
    solver->step(20000);
    return solver;
  };
  auto max_speed = [](const Trajectory& t, int i) {
    double v = 0;
    for (int k = 0; k <= 200; ++k) v = std::max(v, t.evaluate_piece(i, t.pieces()[i].duration * k / 200.0, 1).norm());
    return v;
  };
  // Nothing can bind: every multiplier is exactly zero.
  const auto free = run(pb);
  const Trajectory tf = free->iterate_trajectory();
  double vmax_free = 0;
  for (int i = 0; i < pb.num_segments(); ++i) {
    const SegmentMetrics& m = free->segment_metrics()[i];
    CHECK(m.corridor_multiplier == 0.0);
    CHECK(m.velocity_multiplier == 0.0);
    CHECK(m.acceleration_multiplier == 0.0);
    vmax_free = std::max(vmax_free, max_speed(tf, i));
  }
  // A speed limit below the free optimum's peak binds somewhere: a positive multiplier there, and
  // only on segments whose speed reaches the limit.
  pb.limits.v_max = 0.85 * vmax_free;
  const auto bound = run(pb);
  REQUIRE(bound->info().status == SolverStatus::solved);
  const Trajectory tb = bound->iterate_trajectory();
  double largest = 0;
  for (const SegmentMetrics& m : bound->segment_metrics()) largest = std::max(largest, m.velocity_multiplier);
  REQUIRE(largest > 0);
  // At the certified stop the ADMM's multipliers are converged to ~1e-6 of their scale, not exactly:
  // "binding" is above 1e-3 of the largest.
  for (int i = 0; i < pb.num_segments(); ++i) {
    const SegmentMetrics& m = bound->segment_metrics()[i];
    const double v = max_speed(tb, i);
    CAPTURE(i, v, pb.limits.v_max, m.velocity_multiplier / largest);
    CHECK(m.corridor_multiplier == 0.0);
    CHECK(m.acceleration_multiplier == 0.0);
    if (m.velocity_multiplier > 1e-3 * largest) CHECK(v > 0.99 * pb.limits.v_max);
    if (v < 0.95 * pb.limits.v_max) CHECK(m.velocity_multiplier < 1e-3 * largest);
  }
}

TEST_CASE("peak and mean speed ratios in the metrics are the iterate's at its samples", "[cadmm][api]") {
  const int iterations = GENERATE(0, 7, 60);
  ChainOptions opt;
  opt.segments = 5;
  const Problem pb = make_chain(opt);
  CadmmSettings st = CadmmSettings::admm_only();
  CadmmSolver solver(st);
  solver.setup(pb);
  solver.step(iterations);
  CAPTURE(iterations);
  // Oracle: the iterate's polynomials evaluated at the K sample times t_k = k T_i / (K - 1).
  const Trajectory t = solver.iterate_trajectory();
  const int K = st.samples_per_segment;
  for (int i = 0; i < pb.num_segments(); ++i) {
    const double T = t.pieces()[i].duration;
    double v = 0, a = 0;
    for (int k = 0; k < K; ++k) {
      const double tk = T * k / (K - 1);
      v = std::max(v, t.evaluate_piece(i, tk, 1).norm());
      a = std::max(a, t.evaluate_piece(i, tk, 2).norm());
    }
    // The mean speed is the consensus knots': the trajectory rebuilt from them has them as ends.
    const Trajectory knots = solver.trajectory();
    const double T_knots = knots.pieces()[i].duration;
    const double length = (knots.evaluate_piece(i, T_knots, 0) - knots.evaluate_piece(i, 0.0, 0)).norm();
    const SegmentMetrics& m = solver.segment_metrics()[i];
    CAPTURE(i, v, a, length);
    CHECK(m.peak_speed_ratio == Approx(v / pb.limits.v_max).epsilon(1e-9));
    CHECK(m.peak_acceleration_ratio == Approx(a / pb.limits.a_max).epsilon(1e-9));
    CHECK(m.mean_speed_ratio == Approx(length / T_knots / pb.limits.v_max).epsilon(1e-9));
    CHECK(m.speed_up_time == Approx(pb.limits.v_max / pb.limits.a_max).epsilon(1e-12));
  }
}

TEST_CASE("invalid problems are rejected with the bad field named", "[cadmm][errors]") {
  ChainOptions opt;
  opt.segments = 4;
  const Problem good = make_chain(opt);
  auto expect = [&](auto mutate, const std::string& field) {
    Problem pb = good;
    mutate(pb);
    CAPTURE(field);
    CHECK_THROWS_WITH(validate(pb), Catch::Contains(field));
    CadmmSolver solver;
    CHECK_THROWS_AS(solver.setup(pb), ProblemError);
    CHECK_THROWS_WITH(solve_problem(pb), Catch::Contains(field));  // an error, not a status
  };
  expect([](Problem& p) { p.segments[2].duration = 0.0; }, "segments[2].duration");
  expect([](Problem& p) { p.segments[1].duration = -1.0; }, "segments[1].duration");
  expect([](Problem& p) { p.segments[3].duration = std::nan(""); }, "segments[3].duration");
  expect([](Problem& p) { p.segments[1].corridor = Polytope{}; }, "segments[1].corridor");
  expect([](Problem& p) { p.segments[2].corridor.b.array() -= 100.0; }, "segments[2].corridor");
  expect([](Problem& p) { p.start.p.x() += 50.0; }, "start.p");
  expect([](Problem& p) { p.goal.p.y() += 50.0; }, "goal.p");
  expect([](Problem& p) { p.start.v.z() = std::numeric_limits<double>::infinity(); }, "start.v");
  expect([](Problem& p) { p.knots.pop_back(); }, "knots");
  expect([](Problem& p) { p.limits.v_max = 0.0; }, "limits.v_max");
  expect([](Problem& p) { p.segments.clear(); }, "segments");
  CadmmSettings bad;
  bad.samples_per_segment = 1;
  CHECK_THROWS_WITH(CadmmSolver(bad), Catch::Contains("settings.samples_per_segment"));
  bad = CadmmSettings{};
  bad.rho.corridor = -1;
  CHECK_THROWS_WITH(bad.validate(), Catch::Contains("settings.rho.corridor"));
  for (double tol : {0.0, -1e-6, 0.1, std::nan("")}) {
    bad = CadmmSettings{};
    bad.stop.refine_tolerance = tol;
    CHECK_THROWS_WITH(bad.validate(), Catch::Contains("settings.stop.refine_tolerance"));
  }
  CHECK_THROWS_AS(CadmmSolver().step(), std::logic_error);
}

TEST_CASE("setup on two threads reports the first bad segment, as validate() does", "[cadmm][errors]") {
  // setup() checks the segments in parallel (long enough chains): with several bad ones its
  // error must still name the first, word for word validate()'s.
  ChainOptions opt;
  opt.segments = 64;  // above 2 x parallel_grain: the parallel path
  const Problem good = make_chain(opt);
  CadmmSettings two;
  two.num_threads = 2;
  const auto message = [](auto&& f) {
    try {
      f();
    } catch (const ProblemError& e) {
      return std::string(e.what());
    }
    return std::string();
  };
  for (const int first : {5, 40, 62}) {
    Problem pb = good;
    pb.segments[first].duration = -1.0;                                 // a duration ...
    pb.segments[std::min(first + 1, 63)].corridor.b.array() -= 100.0;  // ... then corridors
    pb.segments[63].corridor = Polytope{};
    const std::string serial = message([&] { validate(pb); });
    CAPTURE(first, serial);
    REQUIRE_THAT(serial, Catch::Contains("segments[" + std::to_string(first) + "]"));
    CadmmSolver solver(two);
    CHECK(message([&] { solver.setup(pb); }) == serial);
  }
  CadmmSolver solver(two);
  CHECK_NOTHROW(solver.setup(good));
}

TEST_CASE("a trajectory-preserving split of a converged chain stays near its fixed point", "[cadmm][split][warmstart]") {
  const std::uint64_t seed = GENERATE(1, 2, 3, 4);
  CAPTURE(seed);
  ChainOptions opt;
  opt.segments = 8;
  opt.seed = seed;
  const Problem pb = make_chain(opt);
  CadmmSettings st;
  st.max_iterations = 20000;
  st.stop.refine_interval = 0;  // the warm start of the ADMM iterate is under test
  st.stop.gap_rel = 1e-4;  // both solves certified to 1e-4 (of the sampled problem, feasible to
  st.dense_samples = st.samples_per_segment;  // 1e-5), so their energies compare to 1e-3
  st.feasibility = {1e-6, 1e-5, 1e-5, 1e-5};
  CadmmSolver solver(st);
  solver.setup(pb);
  REQUIRE(solver.solve().success);
  const int first = solver.info().iterations;
  const Trajectory before = solver.trajectory();
  const int seg = 4;
  const double tau = solver.split_time_fraction(seg, 0.5);
  CHECK(tau > 0.05);
  CHECK(tau < 0.95);
  solver.split({seg, 0.5, tau, 0.0});
  // Same durations, same polynomial pieces: the trajectory is unchanged (up to the solver's
  // continuity tolerance at the copies it starts the children from).
  CHECK(max_position_gap(before, solver.trajectory()) < 2e-3);
  // With the children's duals warm-started from the parent's forces the chain re-converges in
  // fewer iterations than the first solve (the certificate's bound restarts with the new chain).
  while (solver.info().status == SolverStatus::unsolved && solver.info().iterations < 20000) solver.step(1);
  const int again = solver.info().iterations - first;
  CAPTURE(first, again);
  CHECK(solver.result().success);
  CHECK(again < first);
  CHECK(solver.trajectory().energy() <= before.energy() * (1 + 1e-3));
}
