#pragma once
// Tolerances of the test suite in one place. The solver always runs tighter than the test checks.

#include "atrs/solver/cadmm.hpp"

namespace atrs::testing {

// Oracle 1: no active constraint -> one closed-form quintic.
constexpr double kClosedFormEnergyRel = 1e-4;
constexpr double kClosedFormPositionTol = 1e-4;  // m
// Oracle 2: centralized Ipopt solve of the same sampled problem.
constexpr double kIpoptEnergyRel = 5e-3;
constexpr double kIpoptPositionTol = 0.05;  // m, max over dense samples
// Oracle 3: splitting never raises the optimum (relative slack for the solver's own accuracy).
constexpr double kSplitEnergySlack = 1e-3;
// Thread invariance: bit-identical is the design; allow only rounding.
constexpr double kThreadTol = 1e-12;

/// Settings for an accurate solve (tighter than every tolerance above). The penalties are the
/// ones that converge fastest on the synthetic chains (docs/BENCHMARKS.md); the defaults are
/// tuned on generated map instances and are exercised separately.
inline CadmmSettings tight_settings() {
  CadmmSettings s;
  s.rho = Penalties{30.0, 30.0, 30.0, 30.0};
  s.stop.gap_rel = 1e-9;
  s.stop.gap_abs = 1e-14;
  // Certify the optimum of the sampled problem itself (as Ipopt solves it): feasibility at the K
  // constraint samples, to 1e-6 (m, and relative for v and a). Looser, the rebuilt trajectory can
  // undercut the optimum by trading energy for violations within the tolerance, and positions in
  // the chain's flat, low-frequency modes stay cm away from the optimum's.
  s.dense_samples = s.samples_per_segment;
  s.feasibility = {1e-6, 1e-6, 1e-6, 1e-6};
  s.max_iterations = 60000;
  return s;
}

}  // namespace atrs::testing
