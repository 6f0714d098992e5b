#pragma once
// Independent reference for small convex QCQPs, solved by Ipopt (dense, exact Hessian):
//   min  1/2 (x - x0)' P (x - x0)
//   s.t. A x <= b,   ||U_c x + f_c||^2 <= r_c^2   (c = 1..C)
// Used by the knot-QP tests (tests/test_knot_qp.cpp); shares no code with the solver.

#include <string>
#include <vector>

#include <Eigen/Core>

namespace atrs::testing {

struct QcqpBall {
  Eigen::MatrixXd U;  ///< 3 x n
  Eigen::Vector3d f = Eigen::Vector3d::Zero();
  double radius = 1;
};

struct Qcqp {
  Eigen::MatrixXd P;  ///< n x n, symmetric positive definite
  Eigen::VectorXd x0;
  Eigen::MatrixXd A;  ///< m x n
  Eigen::VectorXd b;
  std::vector<QcqpBall> balls;
};

struct QcqpResult {
  bool ok = false;      ///< Solve_Succeeded
  std::string status;
  Eigen::VectorXd x;
  double objective = 0;
  Eigen::VectorXd row_multipliers;   ///< >= 0, per row of A
  Eigen::VectorXd ball_multipliers;  ///< mu_c >= 0 of the squared constraint; the cone form's y = 2 mu (U x + f)
};

QcqpResult solve_qcqp_with_ipopt(const Qcqp& problem, double tol = 1e-10);

}  // namespace atrs::testing
