#include "atrs/solver/polynomial.hpp"

#include <cmath>

#include <Eigen/LU>

namespace atrs {

Basis basis_derivative(double tau, int r) {
  Basis phi = Basis::Zero();
  for (int k = r; k < kNumCoeffs; ++k) {
    double falling = 1.0;  // k! / (k - r)!
    for (int j = 0; j < r; ++j) falling *= static_cast<double>(k - j);
    double power = 1.0;
    for (int j = 0; j < k - r; ++j) power *= tau;
    phi(k) = falling * power;
  }
  return phi;
}

const Eigen::Matrix<double, kNumCoeffs, kNumCoeffs>& jerk_gram_normalized() {
  static const Eigen::Matrix<double, kNumCoeffs, kNumCoeffs> H = [] {
    Eigen::Matrix<double, kNumCoeffs, kNumCoeffs> h = Eigen::Matrix<double, kNumCoeffs, kNumCoeffs>::Zero();
    for (int k = 3; k < kNumCoeffs; ++k)
      for (int l = 3; l < kNumCoeffs; ++l) {
        const double fk = k * (k - 1) * (k - 2), fl = l * (l - 1) * (l - 2);
        h(k, l) = fk * fl / static_cast<double>(k + l - 5);
      }
    return h;
  }();
  return H;
}

Coeffs normalized_to_physical(const Coeffs& cbar, double T) {
  Coeffs c = cbar;
  double s = 1.0;
  for (int k = 0; k < kNumCoeffs; ++k, s /= T) c.row(k) *= s;
  return c;
}

Coeffs physical_to_normalized(const Coeffs& c, double T) {
  Coeffs cbar = c;
  double s = 1.0;
  for (int k = 0; k < kNumCoeffs; ++k, s *= T) cbar.row(k) *= s;
  return cbar;
}

Coeffs min_jerk_quintic(const Vec3& p0, const Vec3& v0, const Vec3& a0, const Vec3& p1,
                        const Vec3& v1, const Vec3& a1, double T) {
  Eigen::Matrix<double, 6, 6> B;
  Eigen::Matrix<double, 6, 3> rhs;
  for (int r = 0; r < 3; ++r) {
    const double scale = 1.0 / std::pow(T, r);
    B.row(r) = basis_derivative(0.0, r) * scale;
    B.row(3 + r) = basis_derivative(1.0, r) * scale;
  }
  rhs.row(0) = p0.transpose();
  rhs.row(1) = v0.transpose();
  rhs.row(2) = a0.transpose();
  rhs.row(3) = p1.transpose();
  rhs.row(4) = v1.transpose();
  rhs.row(5) = a1.transpose();
  const Coeffs cbar = B.fullPivLu().solve(rhs);
  return normalized_to_physical(cbar, T);
}

}  // namespace atrs
