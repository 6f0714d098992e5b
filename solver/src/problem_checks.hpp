#pragma once
// Internal to atrs_solver (not installed): validate() with its per-segment checks run by the
// caller's parallel loop (CadmmSolver::setup runs them in the solver's arena).

#include <functional>

#include <Eigen/Core>

#include "atrs/solver/problem.hpp"

namespace atrs::detail {

/// validate(pb), the per-segment checks run by for_each(N, check) (each check(i) on its own
/// segment, in any order and at once): throws the same first error as validate().
void validate_with(const Problem& pb, const std::function<void(int, const std::function<void(int)>&)>& for_each);

/// is_bounded()'s parts, on the unit normals A (m x 3, spanning R^3). A direction d receding
/// means A d <= kBoundedTolerance row by row.
constexpr double kBoundedTolerance = 1e-9;
/// The exhaustive test: no receding extreme ray d = +-(a_i x a_j) / |a_i x a_j|. O(m^3).
bool recession_ray_free(const Eigen::Matrix<double, Eigen::Dynamic, 3>& A);
/// A sufficient test in O(m): a positive combination of the rows summing to zero, with margins
/// that prove recession_ray_free(A) (problem.cpp); false when it proves nothing.
bool positive_combination_certifies(const Eigen::Matrix<double, Eigen::Dynamic, 3>& A, const Eigen::Matrix3d& AtA,
                                    double smallest_eigenvalue);

}  // namespace atrs::detail
