#pragma once
// Quintic polynomial basis used throughout ATRS.
//
// A segment of duration T is p(t) = sum_{k=0..5} c_k t^k (physical coefficients, increasing
// powers). Inside the solver the same polynomial is written in normalized time tau = t / T,
// p = sum_k cbar_k tau^k with cbar_k = c_k T^k, which keeps the small dense systems well
// conditioned for any T. Coefficient matrices are 6 x 3: row k = power k, column = axis (x, y, z).

#include <Eigen/Core>

namespace atrs {

constexpr int kNumCoeffs = 6;  ///< quintic: 6 coefficients per axis
using Coeffs = Eigen::Matrix<double, kNumCoeffs, 3>;
using Basis = Eigen::Matrix<double, 1, kNumCoeffs>;
using Vec3 = Eigen::Vector3d;

/// Row vector of d^r/dtau^r [1, tau, ..., tau^5] at tau (r = 0..5).
Basis basis_derivative(double tau, int r);

/// Gram matrix of the jerk of a normalized quintic: H_kl = int_0^1 phi_k'''(tau) phi_l'''(tau) dtau.
/// The jerk energy of an axis over a segment of duration T is cbar^T H cbar / T^5.
const Eigen::Matrix<double, kNumCoeffs, kNumCoeffs>& jerk_gram_normalized();

/// Convert normalized coefficients (tau = t/T) to physical ones (powers of t), and back.
Coeffs normalized_to_physical(const Coeffs& cbar, double T);
Coeffs physical_to_normalized(const Coeffs& c, double T);

/// Closed-form minimum-jerk quintic over [0, T] from (p0, v0, a0) to (p1, v1, a1), physical
/// coefficients. This is the unconstrained optimum of int ||jerk||^2 with both ends fixed.
Coeffs min_jerk_quintic(const Vec3& p0, const Vec3& v0, const Vec3& a0, const Vec3& p1,
                        const Vec3& v1, const Vec3& a1, double T);

}  // namespace atrs
