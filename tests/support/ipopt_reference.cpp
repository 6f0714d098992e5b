// Independent Ipopt reference for the sampled corridor problem (see ipopt_reference.hpp).
//
// Decision variables are the normalized coefficients cbar_{i,d,k} = c_{i,d,k} T_i^k of segment i,
// axis d, power k (x[18 i + 6 d + k]), i.e. p_i(t) = o_i + sum_k cbar_k (t / T_i)^k with a fixed
// per-segment origin o_i (midpoint of the segment's two knots). This is the same polynomial as
// the physical form, only better scaled; the result is converted back to physical coefficients.
// The origin shift makes the corridor bounds b - A o_i of the order of the corridor size instead
// of the map coordinates, so Ipopt's relative bound relaxation (bound_relax_factor, 1e-8) stays
// at the 1e-8 m level anywhere in the map. The basis, the jerk Gram matrix and the warm start
// are computed here and share no code with the solver's polynomial helpers.
//
// The v/a ball constraints at the first sample of segments i > 0 are omitted: by the p/v/a
// continuity equalities they are the same constraints as those at the last sample of segment
// i-1, so the feasible set and the optimum are unchanged while the Jacobian avoids duplicated
// rows. Corridor rows are kept at every sample (adjacent corridors differ).

#include "support/ipopt_reference.hpp"

#include <array>
#include <chrono>
#include <cmath>
#include <stdexcept>
#include <utility>
#include <vector>

#include <Eigen/Core>
#include <coin/IpIpoptApplication.hpp>
#include <coin/IpSolveStatistics.hpp>
#include <coin/IpTNLP.hpp>

namespace atrs::testing {
namespace {

using Ipopt::Index;
using Ipopt::Number;

constexpr int kC = 6;                 // coefficients per axis
constexpr int kVarsPerSegment = 18;   // 3 axes x 6
constexpr int kHessPerBlock = 21;     // lower triangle of a 6x6 block
constexpr double kInf = 2e19;

using Row6 = std::array<double, kC>;

/// d^r/dtau^r of [1, tau, ..., tau^5], evaluated independently of the solver's basis code.
Row6 basis(double tau, int r) {
  Row6 phi{};
  for (int k = 0; k < kC; ++k) {
    if (k < r) {
      phi[k] = 0.0;
      continue;
    }
    double f = 1.0;
    for (int j = 0; j < r; ++j) f *= static_cast<double>(k - j);
    phi[k] = f * std::pow(tau, k - r);
  }
  return phi;
}

/// G_kl = int_0^1 (d^3/dtau^3 tau^k)(d^3/dtau^3 tau^l) dtau.
std::array<std::array<double, kC>, kC> jerk_gram() {
  std::array<std::array<double, kC>, kC> g{};
  for (int k = 3; k < kC; ++k)
    for (int l = 3; l < kC; ++l) {
      const double fk = k * (k - 1) * (k - 2), fl = l * (l - 1) * (l - 2);
      g[k][l] = fk * fl / static_cast<double>(k + l - 5);
    }
  return g;
}

int var(int seg, int axis, int k) { return kVarsPerSegment * seg + kC * axis + k; }

struct LinearRow {
  std::vector<std::pair<int, double>> terms;  // (variable, coefficient)
  double lo = 0.0, hi = 0.0;
};

struct BallRow {
  int seg = 0;
  Row6 b{};  // physical-time derivative basis: v_d = sum_k b_k cbar_{seg,d,k}
  double hi = 0.0;
};

const char* status_name(Ipopt::ApplicationReturnStatus s) {
  using namespace Ipopt;
  switch (s) {
    case Solve_Succeeded: return "Solve_Succeeded";
    case Solved_To_Acceptable_Level: return "Solved_To_Acceptable_Level";
    case Infeasible_Problem_Detected: return "Infeasible_Problem_Detected";
    case Search_Direction_Becomes_Too_Small: return "Search_Direction_Becomes_Too_Small";
    case Diverging_Iterates: return "Diverging_Iterates";
    case User_Requested_Stop: return "User_Requested_Stop";
    case Feasible_Point_Found: return "Feasible_Point_Found";
    case Maximum_Iterations_Exceeded: return "Maximum_Iterations_Exceeded";
    case Restoration_Failed: return "Restoration_Failed";
    case Error_In_Step_Computation: return "Error_In_Step_Computation";
    case Maximum_CpuTime_Exceeded: return "Maximum_CpuTime_Exceeded";
    case Not_Enough_Degrees_Of_Freedom: return "Not_Enough_Degrees_Of_Freedom";
    case Invalid_Problem_Definition: return "Invalid_Problem_Definition";
    case Invalid_Option: return "Invalid_Option";
    case Invalid_Number_Detected: return "Invalid_Number_Detected";
    case Unrecoverable_Exception: return "Unrecoverable_Exception";
    case NonIpopt_Exception_Thrown: return "NonIpopt_Exception_Thrown";
    case Insufficient_Memory: return "Insufficient_Memory";
    case Internal_Error: return "Internal_Error";
  }
  return "Unknown_Status";
}

class TrajectoryNlp : public Ipopt::TNLP {
 public:
  TrajectoryNlp(const Problem& problem, int K) : problem_(problem), N_(problem.num_segments()) {
    gram_ = jerk_gram();
    for (int i = 0; i < N_; ++i) origin_.push_back(0.5 * (problem.knots[i] + problem.knots[i + 1]));
    build_linear_rows();
    build_ball_rows(K);
    nnz_jac_ = 0;
    for (const LinearRow& row : lin_) nnz_jac_ += static_cast<int>(row.terms.size());
    for (const BallRow& row : ball_) nnz_jac_ += 3 * nonzero_count(row.b);
    solution_.assign(static_cast<size_t>(kVarsPerSegment * N_), 0.0);
  }

  // --- results -----------------------------------------------------------------------------
  const std::vector<double>& solution() const { return solution_; }
  /// Fixed origin o_i added to the constant coefficient of segment i.
  const Eigen::Vector3d& origin(int i) const { return origin_[i]; }
  double objective() const { return objective_; }
  bool finalized() const { return finalized_; }

  // --- TNLP interface ----------------------------------------------------------------------
  bool get_nlp_info(Index& n, Index& m, Index& nnz_jac_g, Index& nnz_h_lag,
                    IndexStyleEnum& index_style) override {
    n = kVarsPerSegment * N_;
    m = static_cast<Index>(lin_.size() + ball_.size());
    nnz_jac_g = nnz_jac_;
    nnz_h_lag = 3 * N_ * kHessPerBlock;
    index_style = C_STYLE;
    return true;
  }

  bool get_bounds_info(Index n, Number* x_l, Number* x_u, Index m, Number* g_l,
                       Number* g_u) override {
    for (Index j = 0; j < n; ++j) {
      x_l[j] = -kInf;
      x_u[j] = kInf;
    }
    Index c = 0;
    for (const LinearRow& row : lin_) {
      g_l[c] = row.lo;
      g_u[c] = row.hi;
      ++c;
    }
    for (const BallRow& row : ball_) {
      g_l[c] = -kInf;
      g_u[c] = row.hi;
      ++c;
    }
    return c == m;
  }

  bool get_constraints_linearity(Index m, LinearityType* types) override {
    Index c = 0;
    for (size_t r = 0; r < lin_.size(); ++r) types[c++] = LINEAR;
    for (size_t r = 0; r < ball_.size(); ++r) types[c++] = NON_LINEAR;
    return c == m;
  }

  bool get_starting_point(Index n, bool init_x, Number* x, bool init_z, Number*, Number*, Index,
                          bool init_lambda, Number*) override {
    if (init_z || init_lambda) return false;
    if (!init_x) return true;
    // Per-segment min-jerk quintic between consecutive knots (rest at interior knots).
    for (int i = 0; i < N_; ++i) {
      const double T = problem_.segments[i].duration;
      const Eigen::Vector3d p0 = problem_.knots[i], p1 = problem_.knots[i + 1];
      const Eigen::Vector3d v0 = i == 0 ? problem_.start.v : Eigen::Vector3d::Zero();
      const Eigen::Vector3d a0 = i == 0 ? problem_.start.a : Eigen::Vector3d::Zero();
      const Eigen::Vector3d v1 = i == N_ - 1 ? problem_.goal.v : Eigen::Vector3d::Zero();
      const Eigen::Vector3d a1 = i == N_ - 1 ? problem_.goal.a : Eigen::Vector3d::Zero();
      for (int d = 0; d < 3; ++d) {
        const double c0 = p0(d) - origin_[i](d), c1 = v0(d) * T, c2 = 0.5 * a0(d) * T * T;
        const double P = p1(d) - origin_[i](d) - (c0 + c1 + c2);
        const double V = v1(d) * T - (c1 + 2.0 * c2);
        const double A = a1(d) * T * T - 2.0 * c2;
        const double c[kC] = {c0, c1, c2, 10.0 * P - 4.0 * V + 0.5 * A,
                              -15.0 * P + 7.0 * V - A, 6.0 * P - 3.0 * V + 0.5 * A};
        for (int k = 0; k < kC; ++k) x[var(i, d, k)] = c[k];
      }
    }
    (void)n;
    return true;
  }

  bool eval_f(Index, const Number* x, bool, Number& f) override {
    double total = 0.0;
    for (int i = 0; i < N_; ++i) {
      const double inv_T5 = 1.0 / std::pow(problem_.segments[i].duration, 5);
      for (int d = 0; d < 3; ++d) {
        const Number* c = x + var(i, d, 0);
        double q = 0.0;
        for (int k = 3; k < kC; ++k)
          for (int l = 3; l < kC; ++l) q += c[k] * gram_[k][l] * c[l];
        total += q * inv_T5;
      }
    }
    f = total;
    return true;
  }

  bool eval_grad_f(Index n, const Number* x, bool, Number* grad) override {
    for (Index j = 0; j < n; ++j) grad[j] = 0.0;
    for (int i = 0; i < N_; ++i) {
      const double inv_T5 = 1.0 / std::pow(problem_.segments[i].duration, 5);
      for (int d = 0; d < 3; ++d) {
        const Number* c = x + var(i, d, 0);
        Number* g = grad + var(i, d, 0);
        for (int k = 3; k < kC; ++k) {
          double s = 0.0;
          for (int l = 3; l < kC; ++l) s += gram_[k][l] * c[l];
          g[k] = 2.0 * s * inv_T5;
        }
      }
    }
    return true;
  }

  bool eval_g(Index, const Number* x, bool, Index m, Number* g) override {
    Index c = 0;
    for (const LinearRow& row : lin_) {
      double s = 0.0;
      for (const auto& [j, a] : row.terms) s += a * x[j];
      g[c++] = s;
    }
    for (const BallRow& row : ball_) {
      double s = 0.0;
      for (int d = 0; d < 3; ++d) {
        const double v = axis_value(row, x, d);
        s += v * v;
      }
      g[c++] = s;
    }
    return c == m;
  }

  bool eval_jac_g(Index, const Number* x, bool, Index m, Index nele, Index* iRow, Index* jCol,
                  Number* values) override {
    Index e = 0;
    Index c = 0;
    if (values == nullptr) {
      for (const LinearRow& row : lin_) {
        for (const auto& term : row.terms) {
          iRow[e] = c;
          jCol[e] = term.first;
          ++e;
        }
        ++c;
      }
      for (const BallRow& row : ball_) {
        for (int d = 0; d < 3; ++d)
          for (int k = 0; k < kC; ++k) {
            if (row.b[k] == 0.0) continue;
            iRow[e] = c;
            jCol[e] = var(row.seg, d, k);
            ++e;
          }
        ++c;
      }
    } else {
      for (const LinearRow& row : lin_) {
        for (const auto& term : row.terms) values[e++] = term.second;
        ++c;
      }
      for (const BallRow& row : ball_) {
        for (int d = 0; d < 3; ++d) {
          const double v = axis_value(row, x, d);
          for (int k = 0; k < kC; ++k) {
            if (row.b[k] == 0.0) continue;
            values[e++] = 2.0 * v * row.b[k];
          }
        }
        ++c;
      }
    }
    return e == nele && c == m;
  }

  bool eval_h(Index, const Number*, bool, Number obj_factor, Index, const Number* lambda, bool,
              Index nele, Index* iRow, Index* jCol, Number* values) override {
    if (values == nullptr) {
      Index e = 0;
      for (int i = 0; i < N_; ++i)
        for (int d = 0; d < 3; ++d)
          for (int k = 0; k < kC; ++k)
            for (int l = 0; l <= k; ++l) {
              iRow[e] = var(i, d, k);
              jCol[e] = var(i, d, l);
              ++e;
            }
      return e == nele;
    }
    // The Hessian block is the same for the three axes of a segment: build it once per segment.
    std::vector<std::array<double, kHessPerBlock>> blocks(static_cast<size_t>(N_));
    for (int i = 0; i < N_; ++i) {
      const double s = obj_factor * 2.0 / std::pow(problem_.segments[i].duration, 5);
      int e = 0;
      for (int k = 0; k < kC; ++k)
        for (int l = 0; l <= k; ++l) blocks[i][e++] = s * gram_[k][l];
    }
    const Index first_ball = static_cast<Index>(lin_.size());
    for (size_t r = 0; r < ball_.size(); ++r) {
      const BallRow& row = ball_[r];
      const double w = 2.0 * lambda[first_ball + static_cast<Index>(r)];
      int e = 0;
      for (int k = 0; k < kC; ++k)
        for (int l = 0; l <= k; ++l) blocks[row.seg][e++] += w * row.b[k] * row.b[l];
    }
    Index e = 0;
    for (int i = 0; i < N_; ++i)
      for (int d = 0; d < 3; ++d)
        for (int q = 0; q < kHessPerBlock; ++q) values[e++] = blocks[i][q];
    return e == nele;
  }

  void finalize_solution(Ipopt::SolverReturn, Index n, const Number* x, const Number*,
                         const Number*, Index, const Number*, const Number*, Number obj_value,
                         const Ipopt::IpoptData*, Ipopt::IpoptCalculatedQuantities*) override {
    solution_.assign(x, x + n);
    objective_ = obj_value;
    finalized_ = true;
  }

 private:
  static int nonzero_count(const Row6& b) {
    int c = 0;
    for (double v : b) c += v != 0.0;
    return c;
  }

  static double axis_value(const BallRow& row, const Number* x, int d) {
    const Number* c = x + var(row.seg, d, 0);
    double v = 0.0;
    for (int k = 0; k < kC; ++k) v += row.b[k] * c[k];
    return v;
  }

  /// Physical derivative r at tau of segment seg, axis d, as a linear row over cbar.
  std::vector<std::pair<int, double>> derivative_terms(int seg, int d, double tau, int r,
                                                       double sign) const {
    const double scale = sign / std::pow(problem_.segments[seg].duration, r);
    const Row6 phi = basis(tau, r);
    std::vector<std::pair<int, double>> terms;
    for (int k = 0; k < kC; ++k)
      if (phi[k] != 0.0) terms.emplace_back(var(seg, d, k), scale * phi[k]);
    return terms;
  }

  void build_linear_rows() {
    const Eigen::Vector3d* start[3] = {&problem_.start.p, &problem_.start.v, &problem_.start.a};
    const Eigen::Vector3d* goal[3] = {&problem_.goal.p, &problem_.goal.v, &problem_.goal.a};
    // Boundary conditions.
    for (int r = 0; r < 3; ++r)
      for (int d = 0; d < 3; ++d) {
        LinearRow row;
        row.terms = derivative_terms(0, d, 0.0, r, 1.0);
        row.lo = row.hi = (*start[r])(d) - (r == 0 ? origin_[0](d) : 0.0);
        lin_.push_back(std::move(row));
      }
    for (int r = 0; r < 3; ++r)
      for (int d = 0; d < 3; ++d) {
        LinearRow row;
        row.terms = derivative_terms(N_ - 1, d, 1.0, r, 1.0);
        row.lo = row.hi = (*goal[r])(d) - (r == 0 ? origin_[N_ - 1](d) : 0.0);
        lin_.push_back(std::move(row));
      }
    // Continuity of p, v, a at interior knots.
    for (int i = 0; i + 1 < N_; ++i)
      for (int r = 0; r < 3; ++r)
        for (int d = 0; d < 3; ++d) {
          LinearRow row;
          row.terms = derivative_terms(i, d, 1.0, r, 1.0);
          const auto next = derivative_terms(i + 1, d, 0.0, r, -1.0);
          row.terms.insert(row.terms.end(), next.begin(), next.end());
          // q_i(1) + o_i = q_{i+1}(0) + o_{i+1}
          row.lo = row.hi = r == 0 ? origin_[i + 1](d) - origin_[i](d) : 0.0;
          lin_.push_back(std::move(row));
        }
  }

  void build_ball_rows(int K) {
    // Corridor rows (linear) and ball constraints, sample by sample.
    for (int i = 0; i < N_; ++i) {
      const Segment& seg = problem_.segments[i];
      const double T = seg.duration;
      for (int s = 0; s < K; ++s) {
        const double tau = static_cast<double>(s) / static_cast<double>(K - 1);
        const Row6 phi = basis(tau, 0);
        for (int r = 0; r < seg.corridor.rows(); ++r) {
          const Eigen::Vector3d a = seg.corridor.A.row(r).transpose();
          const double norm = a.norm();
          if (!(norm > 0.0)) continue;  // validate() rejects zero normals; be safe anyway
          LinearRow row;
          for (int d = 0; d < 3; ++d) {
            if (a(d) == 0.0) continue;
            for (int k = 0; k < kC; ++k)
              if (phi[k] != 0.0) row.terms.emplace_back(var(i, d, k), a(d) / norm * phi[k]);
          }
          row.lo = -kInf;
          row.hi = (seg.corridor.b(r) - a.dot(origin_[i])) / norm;
          lin_.push_back(std::move(row));
        }
        if (i > 0 && s == 0) continue;  // same as the last sample of segment i-1 (see top)
        for (int deriv = 1; deriv <= 2; ++deriv) {
          BallRow row;
          row.seg = i;
          const Row6 b = basis(tau, deriv);
          const double scale = 1.0 / std::pow(T, deriv);
          for (int k = 0; k < kC; ++k) row.b[k] = b[k] * scale;
          const double lim = deriv == 1 ? problem_.limits.v_max : problem_.limits.a_max;
          row.hi = lim * lim;
          ball_.push_back(row);
        }
      }
    }
  }

  const Problem& problem_;
  const int N_;
  std::array<std::array<double, kC>, kC> gram_{};
  std::vector<LinearRow> lin_;
  std::vector<BallRow> ball_;
  std::vector<Eigen::Vector3d> origin_;
  int nnz_jac_ = 0;

  std::vector<double> solution_;
  double objective_ = 0.0;
  bool finalized_ = false;
};

}  // namespace

IpoptReferenceResult solve_with_ipopt(const Problem& problem, int samples_per_segment, double tol,
                                      bool verbose) {
  const int N = problem.num_segments();
  if (N == 0) throw std::invalid_argument("solve_with_ipopt: problem has no segments");
  if (samples_per_segment < 2)
    throw std::invalid_argument("solve_with_ipopt: samples_per_segment must be >= 2");
  if (static_cast<int>(problem.knots.size()) != N + 1)
    throw std::invalid_argument("solve_with_ipopt: knots must hold N+1 positions");
  for (int i = 0; i < N; ++i)
    if (!(problem.segments[i].duration > 0.0))
      throw std::invalid_argument("solve_with_ipopt: non-positive segment duration");

  TrajectoryNlp* raw = new TrajectoryNlp(problem, samples_per_segment);
  Ipopt::SmartPtr<Ipopt::TNLP> nlp = raw;  // owns raw from here on

  Ipopt::SmartPtr<Ipopt::IpoptApplication> app = IpoptApplicationFactory();
  app->Options()->SetNumericValue("tol", tol);
  app->Options()->SetNumericValue("acceptable_tol", 1e-7);
  app->Options()->SetIntegerValue("print_level", verbose ? 5 : 0);
  app->Options()->SetStringValue("sb", "yes");
  app->Options()->SetIntegerValue("max_iter", 3000);
  app->Options()->SetStringValue("mu_strategy", "adaptive");
  app->Options()->SetStringValue("hessian_constant", "no");

  IpoptReferenceResult result;
  // "" = do not read an ipopt.opt from the working directory: the reference stays deterministic.
  Ipopt::ApplicationReturnStatus status = app->Initialize("");
  if (status != Ipopt::Solve_Succeeded) {
    result.status = std::string("Initialize failed: ") + status_name(status);
    return result;
  }

  const auto t0 = std::chrono::steady_clock::now();
  status = app->OptimizeTNLP(nlp);
  const auto t1 = std::chrono::steady_clock::now();

  result.solve_time = std::chrono::duration<double>(t1 - t0).count();
  result.status = status_name(status);
  result.ok = status == Ipopt::Solve_Succeeded || status == Ipopt::Solved_To_Acceptable_Level;
  Ipopt::SmartPtr<Ipopt::SolveStatistics> stats = app->Statistics();
  if (Ipopt::IsValid(stats)) result.iterations = stats->IterationCount();

  if (raw->finalized()) {
    result.energy = raw->objective();
    const std::vector<double>& x = raw->solution();
    std::vector<TrajectoryPiece> pieces(static_cast<size_t>(N));
    for (int i = 0; i < N; ++i) {
      const double T = problem.segments[i].duration;
      pieces[i].duration = T;
      for (int d = 0; d < 3; ++d) {
        double scale = 1.0;  // 1 / T^k
        for (int k = 0; k < kC; ++k, scale /= T) pieces[i].coeffs(k, d) = x[var(i, d, k)] * scale;
        pieces[i].coeffs(0, d) += raw->origin(i)(d);
      }
    }
    result.trajectory = Trajectory(std::move(pieces));
  } else {
    result.ok = false;
  }
  return result;
}

}  // namespace atrs::testing
