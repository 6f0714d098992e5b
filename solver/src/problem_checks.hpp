#pragma once
// Internal to atrs_solver (not installed): validate() with its per-segment checks run by the
// caller's parallel loop (CadmmSolver::setup runs them in the solver's arena).

#include <functional>

#include "atrs/solver/problem.hpp"

namespace atrs::detail {

/// validate(pb), the per-segment checks run by for_each(N, check) (each check(i) on its own
/// segment, in any order and at once): throws the same first error as validate().
void validate_with(const Problem& pb, const std::function<void(int, const std::function<void(int)>&)>& for_each);

}  // namespace atrs::detail
