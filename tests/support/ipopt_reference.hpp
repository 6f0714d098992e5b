#pragma once
// Independent reference: the same sampled problem as CadmmSolver solves, written as one
// centralized NLP over all 18 N physical polynomial coefficients and solved by Ipopt.
//   min  sum_i int_0^{T_i} ||p_i'''||^2 dt
//   s.t. p, v, a of segment 0 at t = 0 equal start; of segment N-1 at T equal goal;
//        p, v, a continuous at every interior knot (equalities);
//        A_i p_i(t_k) <= b_i,  ||v_i(t_k)||^2 <= v_max^2,  ||a_i(t_k)||^2 <= a_max^2
//        at t_k = T_i k / (K - 1), k = 0..K-1.
// Used only by tests and benchmarks; shares no code with the CADMM solver beyond the Problem and
// Trajectory types.

#include <string>

#include "atrs/solver/problem.hpp"
#include "atrs/solver/trajectory.hpp"

namespace atrs::testing {

struct IpoptReferenceResult {
  bool ok = false;        ///< Ipopt reported Solve_Succeeded (or Solved_To_Acceptable_Level)
  std::string status;     ///< Ipopt's return status as text
  double energy = 0.0;    ///< objective at the solution
  int iterations = 0;
  double solve_time = 0.0;  ///< s, wall time of the Ipopt call
  Trajectory trajectory;
};

/// samples_per_segment = K as in CadmmSettings; tol = Ipopt's "tol".
IpoptReferenceResult solve_with_ipopt(const Problem& problem, int samples_per_segment, double tol = 1e-9,
                                      bool verbose = false);

}  // namespace atrs::testing
