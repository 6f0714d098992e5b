// The certified stopping test (issue 13), one test per claim, each against an independent oracle:
//  - the returned trajectory is continuous by construction (dense re-check, any iteration);
//  - the certificate's lower bound never exceeds Ipopt's optimum and closes on it;
//  - no false success on the referenced instances of data/ (Ipopt / certified references);
//  - splitting short segments does not loosen the test (Ipopt on the split problem);
//  - a split after refinements (which keeps the other segments' working rows) neither;
//  - a chain that is infeasible beyond the tolerances never reports success.
#include <catch2/catch.hpp>

#include <fstream>
#include <nlohmann/json.hpp>

#include "atrs/solver/cadmm.hpp"
#include "atrs/solver/json_io.hpp"
#include "support/ipopt_reference.hpp"
#include "support/synthetic.hpp"
#include "support/test_config.hpp"

using namespace atrs;
using namespace atrs::testing;

namespace {

/// The split problem as the solver now holds it: one segment per current piece, each with its
/// corridor and current duration, knots at the current trajectory's knots.
Problem current_problem(const CadmmSolver& s, const Problem& original) {
  Problem p = original;
  const Trajectory tr = s.trajectory();
  const auto corridors = s.corridors();
  p.segments.clear();
  p.knots.clear();
  for (int i = 0; i < tr.num_segments(); ++i) {
    p.segments.push_back(Segment{tr.pieces()[i].duration, *corridors[i]});
    p.knots.push_back(tr.evaluate_piece(i, 0.0, 0));
  }
  p.knots.back() = original.knots.front();
  p.knots.front() = original.knots.front();
  p.knots.push_back(original.knots.back());
  return p;
}

/// Independent dense re-check of a solve of `pb` (no splits): 300 samples per segment, against the
/// corridors and limits as posed.
FeasibilityReport dense_recheck(const CadmmResult& r, const Problem& pb) {
  std::vector<const Polytope*> corridors;
  for (const Segment& seg : pb.segments) corridors.push_back(&seg.corridor);
  return check_feasibility(r.trajectory, corridors, pb.limits, pb.start, pb.goal, 300);
}

/// A bundled problem set and its reference optima (data/references, atrs-references/1).
struct ReferencedSet {
  std::vector<Problem> problems;
  nlohmann::json refs;
};
ReferencedSet load_referenced(const std::string& set) {
  ReferencedSet r{load_problem_set(ATRS_SOURCE_DIR "/data/problems/" + set + ".json"), {}};
  std::ifstream(ATRS_SOURCE_DIR "/data/references/" + set + ".json") >> r.refs;
  return r;
}

/// Steps `s` by `interval` until its first dual refinement has run (or it has stopped).
void step_to_first_refinement(CadmmSolver& s, int interval) {
  while (s.info().refinements == 0 && s.info().status == SolverStatus::unsolved) s.step(interval);
}

/// An 8-segment synthetic chain at mean speed `speed` (m/s, v_max = 3).
Problem eight_segment_chain(std::uint64_t seed, double speed) {
  ChainOptions opt;
  opt.segments = 8;
  opt.seed = seed;
  opt.speed = speed;
  return make_chain(opt);
}

}  // namespace

TEST_CASE("the returned trajectory is continuous by construction at every iteration", "[cadmm][stopping]") {
  const std::uint64_t seed = GENERATE(1, 2, 3);
  CAPTURE(seed);
  ChainOptions opt;
  opt.segments = 12;
  opt.seed = seed;
  const Problem pb = make_chain(opt);
  CadmmSolver s;
  s.setup(pb);
  double iterate_gap = 0;
  for (int it : {1, 5, 20, 80}) {
    s.step(it);
    const FeasibilityReport rebuilt = check_feasibility(s.trajectory(), s.corridors(), pb.limits, pb.start, pb.goal);
    const FeasibilityReport iterate =
        check_feasibility(s.iterate_trajectory(), s.corridors(), pb.limits, pb.start, pb.goal);
    CAPTURE(s.info().iterations, rebuilt.max_continuity_gap, iterate.max_continuity_gap);
    CHECK(rebuilt.max_continuity_gap < 1e-9);
    iterate_gap = std::max(iterate_gap, iterate.max_continuity_gap);
  }
  // The ADMM's own iterate is not continuous early on, so the check above is not vacuous.
  CHECK(iterate_gap > 1e-4);
  s.split({5, 0.4, 0.4, 0.2});
  CHECK(check_feasibility(s.trajectory(), s.corridors(), pb.limits, pb.start, pb.goal).max_continuity_gap < 1e-9);
}

TEST_CASE("the certificate's lower bound never exceeds Ipopt's optimum and closes on it", "[cadmm][stopping][ipopt]") {
  const std::uint64_t seed = GENERATE(31, 32, 33);
  const double speed = GENERATE(1.6, 2.2);
  CAPTURE(seed, speed);
  const Problem pb = eight_segment_chain(seed, speed);
  const IpoptReferenceResult ref = solve_with_ipopt(pb, CadmmSettings{}.samples_per_segment);
  REQUIRE(ref.ok);
  CadmmSettings st = tight_settings();
  CadmmSolver s(st);
  s.setup(pb);
  double worst = -1e300;
  while (s.info().status == SolverStatus::unsolved) {
    s.step(st.check_interval);
    worst = std::max(worst, s.info().lower_bound / ref.energy - 1.0);
  }
  CAPTURE(s.info().iterations, ref.energy, s.info().lower_bound, s.info().energy);
  REQUIRE(s.info().status == SolverStatus::solved);
  CHECK(worst <= 1e-7);  // weak duality, up to Ipopt's own tolerance
  CHECK(s.info().lower_bound == Approx(ref.energy).epsilon(1e-5));
  CHECK(s.info().energy == Approx(ref.energy).epsilon(1e-5));
}

TEST_CASE("at the speed limit one refinement's bound closes on Ipopt's optimum", "[cadmm][stopping][ipopt]") {
  // Mean speed near v_max (3 m/s): the speed balls are active at many samples. The refinement
  // treats each ball as a second-order cone, so the first refinement's bound is the working-set
  // QP's optimum, not a tangent-plane relaxation's: within 1e-5 of Ipopt's optimum of the sampled
  // problem, and never above it.
  const std::uint64_t seed = GENERATE(31, 32, 34);
  const double speed = GENERATE(2.4, 2.5);
  CAPTURE(seed, speed);
  const Problem pb = eight_segment_chain(seed, speed);
  const CadmmSettings st;
  const IpoptReferenceResult ref = solve_with_ipopt(pb, st.samples_per_segment);
  REQUIRE(ref.ok);
  CadmmSolver s(st);
  s.setup(pb);
  step_to_first_refinement(s, st.check_interval);
  CAPTURE(s.info().iterations, s.info().lower_bound, s.info().energy, ref.energy);
  REQUIRE(s.info().refinements == 1);
  CHECK(s.info().lower_bound <= ref.energy * (1 + 1e-6));  // weak duality, up to Ipopt's own tolerance
  CHECK(s.info().lower_bound >= ref.energy * (1 - 1e-5));
  // The limit is active: the optimum runs at the speed limit somewhere.
  const CadmmResult r = s.solve();
  REQUIRE(r.success);
  double top = 0;
  for (int k = 0; k <= 2000; ++k) top = std::max(top, r.trajectory.velocity(r.trajectory.total_duration() * k / 2000).norm());
  CHECK(top >= 0.99 * pb.limits.v_max);
}

TEST_CASE("no false success on the referenced instances in data/", "[cadmm][stopping][references]") {
  const std::string set = GENERATE(as<std::string>{}, "perlin_0.2_short", "perlin_0.2_short_tight", "forest_short",
                                   "maze_short", "perlin_0.2_medium", "forest_medium", "maze_medium",
                                   "perlin_0.2_long", "forest_long", "maze_long");
  CAPTURE(set);
  const auto [problems, refs] = load_referenced(set);
  REQUIRE(refs.at("entries").size() == problems.size());
  int checked = 0, solved = 0, unreferenced = 0;
  for (const auto& e : refs.at("entries")) {
    const int k = e.at("index");
    if (e.at("reference").is_null()) {  // neither Ipopt nor the certified run finished (FORMATS.md)
      ++unreferenced;
      continue;
    }
    const double optimum = e.at("reference");
    const CadmmResult r = solve_problem(problems[k], CadmmSettings{});
    ++checked;
    CAPTURE(k, r.info.iterations, to_string(r.info.status), r.trajectory.energy(), optimum);
    if (!r.success) continue;
    ++solved;
    // Independent re-check: three times the solver's dense samples, against the problem as posed.
    const FeasibilityReport rep = dense_recheck(r, problems[k]);
    CAPTURE(rep.to_string());
    CHECK(rep.within(CadmmSettings{}.feasibility));
    CHECK(r.trajectory.energy() <= 1.01 * optimum);
  }
  CAPTURE(checked, solved, unreferenced);
  CHECK(checked + unreferenced == static_cast<int>(problems.size()));
  CHECK(checked >= 3 * unreferenced);
  // No false failure to speak of either: measured 18/20 on forest medium, 9/10 on forest long,
  // every instance elsewhere (docs/BENCHMARKS.md).
  CHECK(solved * 10 >= checked * 8);
}

TEST_CASE("the ADMM alone and polishing keep the certificate's guarantees", "[cadmm][stopping][references]") {
  const auto [problems, refs] = load_referenced("perlin_0.2_medium");
  const bool polish = GENERATE(false, true);
  CAPTURE(polish);
  CadmmSettings st;
  st.stop.polish = polish;
  int refined = 0;
  for (int k = 0; k < 6; ++k) {
    const double optimum = refs.at("entries")[k].at("reference");
    const CadmmResult r = solve_problem(problems[k], st);
    CAPTURE(k, r.info.iterations, r.info.lower_bound, r.info.energy, optimum);
    REQUIRE(r.success);
    refined += r.info.refined;
    CHECK(r.info.lower_bound <= optimum * (1 + 1e-6));
    CHECK(r.trajectory.energy() <= 1.01 * optimum);
    const FeasibilityReport rep = dense_recheck(r, problems[k]);
    CAPTURE(rep.to_string());
    CHECK(rep.within(st.feasibility));
    CHECK(rep.max_continuity_gap <= 1e-9);
  }
  if (polish) CHECK(refined > 0);  // the QP solution is returned on some of them
}

TEST_CASE("splitting short segments does not loosen the stopping test", "[cadmm][stopping][split][ipopt]") {
  const std::uint64_t seed = GENERATE(41, 42);
  CAPTURE(seed);
  ChainOptions opt;
  opt.segments = 6;
  opt.seed = seed;
  opt.speed = 2.0;
  const Problem pb = make_chain(opt);
  CadmmSettings st;
  st.max_iterations = 20000;
  CadmmSolver s(st);
  s.setup(pb);
  s.step(20);
  // Cut segment 2 twice at 0.2: a child of 4 % of its parent's duration, ~10^7 times stiffer.
  s.split({2, 0.2, 0.2, 0.0});
  s.split({2, 0.2, 0.2, 0.0});
  REQUIRE(s.num_segments() == 8);
  REQUIRE(s.trajectory().pieces()[2].duration < 0.05 * pb.segments[2].duration);
  const CadmmResult r = s.solve();
  const IpoptReferenceResult ref = solve_with_ipopt(current_problem(s, pb), s.settings().samples_per_segment);
  REQUIRE(ref.ok);
  CAPTURE(r.info.iterations, to_string(r.info.status), r.trajectory.energy(), ref.energy, r.feasibility.to_string());
  // The same test holds after the split: solved means certified within gap_rel of the split
  // problem's optimum (Ipopt) and densely feasible.
  REQUIRE(r.success);
  CHECK(r.info.relative_gap <= st.stop.gap_rel);
  CHECK(r.trajectory.energy() <= 1.01 * ref.energy);
  std::vector<const Polytope*> corridors = s.corridors();
  CHECK(check_feasibility(r.trajectory, corridors, pb.limits, pb.start, pb.goal, 300).within(st.feasibility));
}

TEST_CASE("a chain infeasible beyond the tolerances never reports success", "[cadmm][stopping][status]") {
  const std::uint64_t seed = GENERATE(1, 2);
  CAPTURE(seed);
  ChainOptions opt;
  opt.segments = 8;
  opt.seed = seed;
  opt.speed = 3.3;  // mean speed 10 % above v_max: no trajectory of these durations is feasible
  const Problem pb = make_chain(opt);
  CadmmSettings st;
  st.max_iterations = 10000;
  CadmmSolver s(st);
  s.setup(pb);
  while (s.info().status == SolverStatus::unsolved) {
    s.step(st.check_interval);
    REQUIRE(s.info().status != SolverStatus::solved);
  }
  const CadmmResult r = s.result();
  CHECK(r.info.status == SolverStatus::max_iterations);
  CHECK_FALSE(r.success);
  // The returned trajectory is continuous, so what fails is a real limit, in physical units.
  CHECK(r.feasibility.max_continuity_gap < 1e-9);
  CHECK(r.feasibility.max_velocity_excess > 0.01 * pb.limits.v_max);
}

TEST_CASE("the dual refinement certifies a medium chain the ADMM's own multipliers cannot", "[cadmm][stopping][references]") {
  // perlin_0.2_medium #2 (N = 37): without the refinement the ADMM's own bound stays far below the
  // optimum at iteration 2000 while the trajectory is within 1 % of it (docs/BENCHMARKS.md).
  const auto [problems, refs] = load_referenced("perlin_0.2_medium");
  const Problem& pb = problems[2];
  const double optimum = refs.at("entries")[2].at("reference");
  CadmmSettings plain;
  plain.stop.refine_interval = 0;
  const CadmmResult without = solve_problem(pb, plain);
  CAPTURE(without.info.iterations, without.info.lower_bound, optimum);
  CHECK_FALSE(without.success);
  CHECK(without.info.lower_bound < 0.99 * optimum);
  const CadmmResult with = solve_problem(pb, CadmmSettings{});
  CAPTURE(with.info.iterations, with.info.lower_bound, with.info.energy, with.info.refinements);
  REQUIRE(with.success);
  CHECK(with.info.refinements > 0);
  CHECK(with.info.lower_bound <= optimum * (1 + 1e-6));  // still a lower bound (Ipopt's optimum)
  CHECK(with.info.lower_bound >= 0.99 * optimum);
  CHECK(with.trajectory.energy() <= 1.01 * optimum);
  const FeasibilityReport rep = dense_recheck(with, pb);
  CAPTURE(rep.to_string());
  CHECK(rep.within(CadmmSettings{}.feasibility));
}

TEST_CASE("an exact bound ends the refinements until a split, and the stop waits only for the ADMM", "[cadmm][stopping][split][references]") {
  // Once a refinement's cuts close and its interior point meets the tolerance, its bound is the
  // sampled problem's optimum (the reference's, within 1e-6): no later refinement can raise it,
  // so none runs until the structure changes. ADMM alone, so that the stop waits for the iterate
  // after the first refinement. perlin_0.2_medium #2 (N = 37), whose ADMM multipliers alone
  // certify nothing (the test above).
  const auto [problems, refs] = load_referenced("perlin_0.2_medium");
  const Problem& pb = problems[2];
  const double optimum = refs.at("entries")[2].at("reference");
  CadmmSettings st = CadmmSettings::admm_only();
  st.max_iterations = 20000;
  CadmmSolver s(st);
  s.setup(pb);
  step_to_first_refinement(s, st.check_interval);
  REQUIRE(s.info().refinements == 1);
  REQUIRE(s.info().status == SolverStatus::unsolved);
  const int first = s.info().iterations;
  const double bound = s.info().lower_bound;
  CAPTURE(first, bound, optimum);
  CHECK(bound >= optimum * (1 - 1e-6));  // the bound is already exact
  CHECK(bound <= optimum * (1 + 1e-6));
  CadmmSolver t = s;  // the same state, to be split below
  const CadmmResult r = s.solve();
  CAPTURE(r.info.iterations, r.info.refinements, r.info.energy);
  REQUIRE(r.success);
  // The run went on for several refinement intervals, and none of them refined again.
  CHECK(r.info.iterations - first > 4 * st.stop.refine_interval);
  CHECK(r.info.refinements == 1);
  CHECK(r.info.lower_bound == bound);
  CHECK(r.info.relative_gap <= st.stop.gap_rel);
  // A split poses a new problem: the refinements resume on it.
  t.split({5, 0.5, 0.5, 0.1});
  const CadmmResult after = t.solve();
  CAPTURE(after.info.iterations, after.info.refinements);
  REQUIRE(after.success);
  CHECK(after.info.refinements >= 2);
}

TEST_CASE("a split after refinements keeps the certificate exact and closing", "[cadmm][stopping][split][ipopt]") {
  // The refinement's working rows of the segments a split leaves alone are kept (renumbered past
  // the split); the split segment's are dropped. At the first, a middle and the last segment
  // (whose rows carry the fixed start or goal), the bound stays below Ipopt's optimum of the split
  // problem at every check, and the solve still ends certified within gap_rel.
  // perlin_0.2_short #5 (N = 10): certified after three refinements.
  const std::vector<Problem> problems = load_problem_set(ATRS_SOURCE_DIR "/data/problems/perlin_0.2_short.json");
  const Problem& pb = problems[5];
  const int last = static_cast<int>(pb.segments.size()) - 1;
  const int where = GENERATE_COPY(0, last / 2, last);
  CAPTURE(where);
  CadmmSettings st = CadmmSettings::admm_only();
  st.max_iterations = 20000;
  CadmmSolver s(st);
  s.setup(pb);
  step_to_first_refinement(s, st.check_interval);
  const int before = s.info().refinements;
  REQUIRE(before > 0);
  s.split({where, 0.5, 0.5, 0.1});  // a solved chain becomes unsolved: a new problem
  REQUIRE(s.info().status == SolverStatus::unsolved);
  const IpoptReferenceResult ref = solve_with_ipopt(current_problem(s, pb), st.samples_per_segment);
  REQUIRE(ref.ok);
  double worst = -1e300;
  while (s.info().status == SolverStatus::unsolved) {
    s.step(st.check_interval);
    worst = std::max(worst, s.info().lower_bound / ref.energy - 1.0);
  }
  const CadmmResult r = s.result();
  CAPTURE(r.info.iterations, r.info.refinements, r.info.lower_bound, r.info.energy, ref.energy);
  REQUIRE(r.success);
  CHECK(r.info.refinements > before);
  CHECK(worst <= 1e-6);  // weak duality, up to Ipopt's own tolerance
  CHECK(r.info.relative_gap <= st.stop.gap_rel);
  CHECK(r.trajectory.energy() <= 1.01 * ref.energy);
  CHECK(r.info.refine_time > 0);
  CHECK(r.info.refine_time <= r.info.solve_time);
}
