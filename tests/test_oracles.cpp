// Oracle 2: with active corridor and dynamic constraints the CADMM optimum equals a centralized
// Ipopt solve of the same sampled problem (independent formulation, tests/support/ipopt_reference).
#include <catch2/catch.hpp>

#include "atrs/solver/cadmm.hpp"
#include "support/ipopt_reference.hpp"
#include "support/synthetic.hpp"
#include "support/test_config.hpp"

using namespace atrs;
using namespace atrs::testing;

TEST_CASE("oracle 2: CADMM matches Ipopt on instances with active constraints", "[cadmm][oracle][ipopt]") {
  const std::uint64_t seed = GENERATE(11, 12, 13, 14, 15, 16);
  const double speed = GENERATE(1.6, 2.0);  // mean speed (m/s) against v_max = 3
  CAPTURE(seed, speed);
  ChainOptions opt;
  opt.segments = 8;
  opt.seed = seed;
  opt.speed = speed;
  const Problem pb = make_chain(opt);
  const CadmmSettings st = tight_settings();

  const IpoptReferenceResult ref = solve_with_ipopt(pb, st.samples_per_segment);
  REQUIRE(ref.ok);
  // The constraints must be active: the unconstrained optimum over the same durations is cheaper.
  const Problem free_pb = make_unconstrained_chain(opt);
  const IpoptReferenceResult free_ref = solve_with_ipopt(free_pb, st.samples_per_segment);
  REQUIRE(free_ref.ok);
  CAPTURE(ref.energy, free_ref.energy);
  REQUIRE(ref.energy > 1.02 * free_ref.energy);

  const CadmmResult r = solve_problem(pb, st);
  CAPTURE(r.info.iterations, r.feasibility.to_string());
  REQUIRE(r.success);
  CHECK(r.trajectory.energy() == Approx(ref.energy).epsilon(kIpoptEnergyRel));
  double gap = 0;
  const double T = ref.trajectory.total_duration();
  for (int k = 0; k <= 2000; ++k)
    gap = std::max(gap, (r.trajectory.position(T * k / 2000) - ref.trajectory.position(T * k / 2000)).norm());
  CHECK(gap < kIpoptPositionTol);

  // The default stopping test lands at most 1 % above the reference optimum (with a larger
  // iteration cap: some of these tight chains need more than the default 2000). Below it is
  // allowed: within the success tolerances (2 cm, 1 % of v_max, 2 % of a_max) a trajectory can
  // undercut the exact optimum.
  CadmmSettings defaults;
  defaults.max_iterations = 20000;
  const CadmmResult def = solve_problem(pb, defaults);
  CAPTURE(def.info.iterations, def.feasibility.to_string(), def.trajectory.energy(), ref.energy);
  CHECK(def.success);
  CHECK(def.trajectory.energy() <= 1.01 * ref.energy);
}

TEST_CASE("adaptive rho rebalances badly chosen penalties and keeps the Ipopt optimum", "[cadmm][oracle][ipopt][adaptive]") {
  const std::uint64_t seed = GENERATE(21, 22, 23);
  CAPTURE(seed);
  ChainOptions opt;
  opt.segments = 6;
  opt.seed = seed;
  opt.speed = 2.0;
  const Problem pb = make_chain(opt);
  const IpoptReferenceResult ref = solve_with_ipopt(pb, CadmmSettings{}.samples_per_segment);
  REQUIRE(ref.ok);
  CadmmSettings st = tight_settings();
  st.stop.gap_rel = 1e-6;
  st.rho = Penalties{300.0, 300.0, 300.0, 300.0};  // 10x too stiff for these chains
  st.adaptive_rho = false;
  st.stop.refine_interval = 0;  // the ADMM's own convergence is under test
  CadmmSettings adaptive = st;
  adaptive.adaptive_rho = true;
  // Balance scales as tight as the solve, so that the rule sees the stiff penalties' imbalance.
  adaptive.adaptive_rho_primal_scale = 1e-6;
  adaptive.adaptive_rho_dual_rel = 1e-6;
  const CadmmResult fixed = solve_problem(pb, st);
  const CadmmResult r = solve_problem(pb, adaptive);
  CAPTURE(fixed.info.iterations, r.info.iterations, r.info.rho.consensus);
  REQUIRE(r.success);
  CHECK(r.info.rho.consensus != 300.0);  // the rule fired
  CHECK(r.info.iterations < fixed.info.iterations);
  CHECK(r.trajectory.energy() == Approx(ref.energy).epsilon(kIpoptEnergyRel));
}
