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
  s.eps_abs = 1e-7;
  s.eps_rel = 1e-7;
  s.max_iterations = 60000;
  return s;
}

}  // namespace atrs::testing
