// Polynomial basis, closed-form minimum-jerk quintic and trajectory evaluation, checked against
// finite differences, numerical quadrature and the textbook rest-to-rest energy 720 L^2 / T^5.
#include <catch2/catch.hpp>

#include "atrs/solver/polynomial.hpp"
#include "atrs/solver/trajectory.hpp"

using namespace atrs;

TEST_CASE("basis derivatives match central finite differences", "[polynomial]") {
  const double tau = GENERATE(0.0, 0.3, 0.77, 1.0);
  CAPTURE(tau);
  const double h = 1e-5;
  for (int r = 1; r <= 4; ++r) {
    const Basis fd = (basis_derivative(tau + h, r - 1) - basis_derivative(tau - h, r - 1)) / (2 * h);
    CHECK((fd - basis_derivative(tau, r)).cwiseAbs().maxCoeff() < 1e-5 * (1 + basis_derivative(tau, r).norm()));
  }
}

TEST_CASE("jerk Gram matrix matches Simpson quadrature", "[polynomial]") {
  const int n = 2000;  // Simpson is exact for the degree-4 integrands here
  Eigen::Matrix<double, 6, 6> H = Eigen::Matrix<double, 6, 6>::Zero();
  for (int k = 0; k <= n; ++k) {
    const double tau = static_cast<double>(k) / n;
    const double w = (k == 0 || k == n) ? 1 : (k % 2 ? 4 : 2);
    const Basis j = basis_derivative(tau, 3);
    H += w / (3.0 * n) * j.transpose() * j;
  }
  CHECK((H - jerk_gram_normalized()).cwiseAbs().maxCoeff() < 1e-9);
}

TEST_CASE("min-jerk quintic meets its boundary states and the closed-form energy", "[polynomial]") {
  const double T = GENERATE(0.5, 2.0, 7.0);
  const double L = 3.0;
  CAPTURE(T);
  const Coeffs c = min_jerk_quintic(Vec3::Zero(), Vec3::Zero(), Vec3::Zero(), Vec3(L, 0, 0), Vec3::Zero(),
                                    Vec3::Zero(), T);
  const Trajectory traj({TrajectoryPiece{T, c}});
  CHECK(traj.position(T).isApprox(Vec3(L, 0, 0), 1e-12));
  CHECK(traj.velocity(T).norm() < 1e-10);
  CHECK(traj.acceleration(T).norm() < 1e-9);
  CHECK(traj.energy() == Approx(720.0 * L * L / std::pow(T, 5)).epsilon(1e-10));
  // The textbook profile: p(t) = L (10 s^3 - 15 s^4 + 6 s^5), s = t / T.
  const double s = 0.37;
  CHECK(traj.position(s * T).x() == Approx(L * (10 * s * s * s - 15 * std::pow(s, 4) + 6 * std::pow(s, 5))));
}

TEST_CASE("trajectory evaluation crosses knots and energy equals quadrature of |jerk|^2", "[trajectory]") {
  Coeffs a, b;
  a << 1, 2, 3, 0.5, -0.2, 0.05, 0, 1, 0, 0.1, 0.3, -0.04, 2, 0, 1, -0.3, 0.02, 0.01;
  b = a * 0.5;
  const Trajectory traj({TrajectoryPiece{1.5, a}, TrajectoryPiece{2.0, b}});
  CHECK(traj.total_duration() == Approx(3.5));
  CHECK(traj.position(1.5 + 0.25).isApprox(traj.evaluate_piece(1, 0.25, 0)));
  CHECK(traj.position(-1.0).isApprox(traj.evaluate_piece(0, 0.0, 0)));
  CHECK(traj.position(99.0).isApprox(traj.evaluate_piece(1, 2.0, 0)));
  double J = 0;
  const int n = 4000;
  for (int i = 0; i < 2; ++i) {
    const double T = traj.pieces()[i].duration;
    for (int k = 0; k <= n; ++k) {
      const double w = (k == 0 || k == n) ? 1 : (k % 2 ? 4 : 2);
      J += w * T / (3.0 * n) * traj.evaluate_piece(i, T * k / n, 3).squaredNorm();
    }
  }
  CHECK(traj.energy() == Approx(J).epsilon(1e-9));
}

TEST_CASE("normalized and physical coefficients convert both ways", "[polynomial]") {
  Coeffs c = Coeffs::Random();
  CHECK(physical_to_normalized(normalized_to_physical(c, 2.7), 2.7).isApprox(c, 1e-13));
}
