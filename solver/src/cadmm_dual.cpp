// Dual refinement of the certificate's multipliers (cadmm.hpp, "Stopping test").
//
// The ADMM's constraint multipliers converge more slowly than its primal, and the Lagrangian
// bound built from them lags the rebuilt trajectory's energy by far more than the trajectory lags
// the optimum. Any lambda >= 0 gives a valid bound, so the bound is improved by solving, on a
// working set S of rows, the knot QP
//   min_z 1/2 (z - z0)' P (z - z0)   s.t.  A_S z <= beta_S
// over the interior knots z (9 numbers per knot: p, v, a times the axes), whose multipliers
// maximize the bound restricted to S. P = 2 K is the chain's energy Hessian (block tridiagonal)
// and z0 the unconstrained chain optimum with the fixed ends. Every row of A touches the two knots
// of its segment only, so P + A' W A is block tridiagonal too (9 x 9 blocks) and one
// primal-dual interior-point step (Mehrotra predictor-corrector) costs O(N + |S|). S starts as
// the rows the rebuilt trajectory nearly touches and the rows with a positive ADMM multiplier (a
// ball is represented by its tangent plane at the trajectory's direction, a relaxation of it), and
// grows by cutting planes: the rows the QP's solution violates, until none is. The multipliers
// are only a candidate: their bound is evaluated by the same exact lagrangian_bound() as the
// ADMM's own, over every row, so an inexact interior-point solve can only give a weaker bound,
// never an invalid one.
#include <algorithm>
#include <cmath>
#include <unordered_map>

#include "cadmm_impl.hpp"

namespace atrs {

namespace {

enum class RowKind { corridor, velocity, acceleration };

struct DualRow {
  int segment = 0, sample = 0, index = 0;  // index: corridor row, or tangent plane number of a ball
  RowKind kind = RowKind::corridor;
  Eigen::Vector3d direction = Eigen::Vector3d::Zero();  // a_r, or the ball's tangent-plane normal
  Mat33 left = Mat33::Zero(), right = Mat33::Zero();    // a_r on knot i and knot i+1 (rows p, v, a; columns axes)
  double beta = 0;                                      // bound, fixed knots moved to this side
  double warm = 0;                                      // multiplier it starts from
};

using Vec9 = Eigen::Matrix<double, 9, 1>;
using Mat9 = Eigen::Matrix<double, 9, 9>;

inline Eigen::Map<const Vec9> vec(const Mat33& m) { return Eigen::Map<const Vec9>(m.data()); }
inline Eigen::Map<Vec9> vec(Mat33& m) { return Eigen::Map<Vec9>(m.data()); }

// kron(I_3, B): the 3 x 3 per-axis block acting on the column-major vec of a knot's Mat33.
Mat9 per_axis(const Mat33& B) {
  Mat9 out = Mat9::Zero();
  for (int c = 0; c < 3; ++c) out.block<3, 3>(3 * c, 3 * c) = B;
  return out;
}

// Block-tridiagonal SPD system over interior knots 1..n-1 with 9 x 9 blocks: diag D_j, upper
// E_j (knot j with j+1). Block LDL' (Thomas), O(n) per factorization and per solve.
struct BlockTridiagonal {
  int n = 0;
  std::vector<Mat9> D, E;
  std::vector<Eigen::LLT<Mat9>> S;
  std::vector<Mat9> W;  // S_j^{-1} E_j
  explicit BlockTridiagonal(int n_) : n(n_), D(n_ + 1, Mat9::Zero()), E(n_ + 1, Mat9::Zero()), S(n_ + 1), W(n_ + 1) {}
  bool factor() {
    for (int j = 1; j < n; ++j) {
      Mat9 Sj = D[j];
      if (j > 1) Sj.noalias() -= E[j - 1].transpose() * W[j - 1];
      S[j].compute(Sj);
      if (S[j].info() != Eigen::Success) return false;
      if (j + 1 < n) W[j] = S[j].solve(E[j]);
    }
    return true;
  }
  void solve(std::vector<Vec9>& b) const {  // in place; entries 0 and n unused
    for (int j = 2; j < n; ++j) b[j].noalias() -= W[j - 1].transpose() * b[j - 1];
    for (int j = n - 1; j >= 1; --j) {
      if (j + 1 < n) b[j].noalias() -= E[j] * b[j + 1];
      b[j] = S[j].solve(b[j]);
    }
  }
};

}  // namespace

/// The refinement's rows, kept between checks: they depend only on the chain's durations, so a
/// later refinement starts from the last one's set (grown by its cutting planes) and multipliers.
/// Dropped on setup and split.
struct DualCache {
  std::vector<DualRow> rows;
  std::unordered_map<long long, int> index;  // row key -> position
  std::unordered_map<long long, int> planes; // (segment, sample, ball) -> tangent planes so far
  Eigen::VectorXd lambda;                    // last multipliers, per row
  std::vector<Mat33> z0;                     // unconstrained chain optimum (fixed ends included)
  std::vector<Mat9> P_diag, P_up;            // the energy Hessian P = 2 K, per interior knot
};

namespace {

// Primal-dual interior point (Mehrotra) on the knot QP of the rows in dc; z (interior knots)
// starts from `z` and returns the solution, lambda from dc.lambda (>= 0 on return). Stops when
// the complementarity gap is below 1e-9 of the energy scale and both residuals are ~0, or after
// max_iterations.
void solve_knot_qp(DualCache& dc, int n, std::vector<Mat33>& z, int max_iterations, double energy_scale) {
  const int m = static_cast<int>(dc.rows.size());
  auto row_value = [&](const DualRow& r, const std::vector<Vec9>& x) {
    double v = 0;
    if (r.segment >= 1) v += vec(r.left).dot(x[r.segment]);
    if (r.segment + 1 <= n - 1) v += vec(r.right).dot(x[r.segment + 1]);
    return v;
  };
  auto add_At = [&](const DualRow& r, double w, std::vector<Vec9>& out) {  // out += w a_r
    if (r.segment >= 1) out[r.segment] += w * vec(r.left);
    if (r.segment + 1 <= n - 1) out[r.segment + 1] += w * vec(r.right);
  };
  std::vector<Vec9> x(n + 1, Vec9::Zero()), x0(n + 1, Vec9::Zero());
  for (int j = 1; j < n; ++j) x[j] = vec(z[j]), x0[j] = vec(dc.z0[j]);
  auto P_times = [&](const std::vector<Vec9>& v, std::vector<Vec9>& out) {
    for (int j = 1; j < n; ++j) {
      out[j].noalias() = dc.P_diag[j] * v[j];
      if (j + 1 < n) out[j].noalias() += dc.P_up[j] * v[j + 1];
      if (j > 1) out[j].noalias() += dc.P_up[j - 1].transpose() * v[j - 1];
    }
  };
  // Starting point: slacks at least a small positive value, multipliers warm (ADMM or last
  // refinement) and at least mu0 / s, so that the first complementarity is balanced.
  Eigen::VectorXd s(m), lam(m), ax(m);
  const double mu0 = 1e-3 * std::max(energy_scale, 1e-12) / std::max(m, 1);
  for (int r = 0; r < m; ++r) {
    ax(r) = row_value(dc.rows[r], x);
    s(r) = std::max(dc.rows[r].beta - ax(r), 1e-3);
    lam(r) = std::max(r < dc.lambda.size() ? dc.lambda(r) : dc.rows[r].warm, mu0 / s(r));
  }
  std::vector<Vec9> rd(n + 1), px(n + 1), dx(n + 1), rhs(n + 1), tmp(n + 1);
  Eigen::VectorXd rp(m), ds(m), dl(m), dsa(m), dla(m), rc(m);
  BlockTridiagonal Nm(n);
  for (int it = 0; it < max_iterations; ++it) {
    // Residuals: r_d = P (x - x0) + A' lambda, r_p = A x + s - beta.
    for (int j = 1; j < n; ++j) tmp[j] = x[j] - x0[j];
    P_times(tmp, rd);
    for (int r = 0; r < m; ++r) add_At(dc.rows[r], lam(r), rd);
    double pinf = 0;
    for (int r = 0; r < m; ++r) {
      rp(r) = ax(r) + s(r) - dc.rows[r].beta;
      pinf = std::max(pinf, std::abs(rp(r)));
    }
    const double mu = m ? s.dot(lam) / m : 0.0;
    double dinf = 0;
    for (int j = 1; j < n; ++j) dinf = std::max(dinf, rd[j].lpNorm<Eigen::Infinity>());
    if (m == 0 || (mu * m <= 1e-9 * energy_scale && pinf <= 1e-9 && dinf <= 1e-9 * std::max(1.0, energy_scale))) break;
    // Newton matrix P + A' diag(lambda / s) A.
    for (int j = 1; j < n; ++j) Nm.D[j] = dc.P_diag[j], Nm.E[j] = dc.P_up[j];
    for (int r = 0; r < m; ++r) {
      const DualRow& row = dc.rows[r];
      const double w = lam(r) / s(r);
      const bool l = row.segment >= 1, rr = row.segment + 1 <= n - 1;
      if (l) Nm.D[row.segment].noalias() += w * vec(row.left) * vec(row.left).transpose();
      if (rr) Nm.D[row.segment + 1].noalias() += w * vec(row.right) * vec(row.right).transpose();
      if (l && rr) Nm.E[row.segment].noalias() += w * vec(row.left) * vec(row.right).transpose();
    }
    if (!Nm.factor()) break;
    // One Newton direction for complementarity target r_c (S Lambda e - target):
    //   N dx = -r_d + A' S^{-1} (r_c - Lambda r_p),  ds = -r_p - A dx,  dl = S^{-1} (-r_c - Lambda ds).
    auto direction = [&](const Eigen::VectorXd& rcv, Eigen::VectorXd& ds_out, Eigen::VectorXd& dl_out) {
      for (int j = 1; j < n; ++j) rhs[j] = -rd[j];
      for (int r = 0; r < m; ++r) add_At(dc.rows[r], (rcv(r) - lam(r) * rp(r)) / s(r), rhs);
      Nm.solve(rhs);
      dx = rhs;
      for (int r = 0; r < m; ++r) {
        ds_out(r) = -rp(r) - row_value(dc.rows[r], dx);
        dl_out(r) = (-rcv(r) - lam(r) * ds_out(r)) / s(r);
      }
    };
    auto max_step = [](const Eigen::VectorXd& v, const Eigen::VectorXd& dv) {
      double a = 1.0;
      for (Eigen::Index r = 0; r < v.size(); ++r)
        if (dv(r) < 0) a = std::min(a, -v(r) / dv(r));
      return a;
    };
    rc = s.cwiseProduct(lam);
    direction(rc, dsa, dla);
    const double aa = std::min(max_step(s, dsa), max_step(lam, dla));
    const double mu_aff = (s + aa * dsa).dot(lam + aa * dla) / m;
    const double sigma = std::pow(std::clamp(mu_aff / std::max(mu, 1e-300), 0.0, 1.0), 3);
    rc = s.cwiseProduct(lam) + dsa.cwiseProduct(dla) - Eigen::VectorXd::Constant(m, sigma * mu);
    direction(rc, ds, dl);
    const double a = std::min(1.0, 0.99 * std::min(max_step(s, ds), max_step(lam, dl)));
    for (int j = 1; j < n; ++j) x[j] += a * dx[j];
    s += a * ds;
    lam += a * dl;
    for (int r = 0; r < m; ++r) ax(r) = row_value(dc.rows[r], x);
  }
  dc.lambda = lam.cwiseMax(0.0);
  for (int j = 1; j < n; ++j) vec(z[j]) = x[j];
}

}  // namespace

std::shared_ptr<DualCache> CadmmSolver::Impl::copy_dual_cache(const std::shared_ptr<DualCache>& c) {
  return c ? std::make_shared<DualCache>(*c) : nullptr;
}

bool CadmmSolver::Impl::refine_multipliers(const Candidate& rebuilt, Candidate& primal, Multipliers& lam) {
  const int n = N();
  if (n < 2) return false;
  const int K = st.samples_per_segment;
  const double v_posed = Tc * problem.limits.v_max, a_posed = Tc * Tc * problem.limits.a_max;
  if (!dual_cache) {
    dual_cache = std::make_shared<DualCache>();
    DualCache& dc = *dual_cache;
    // z0: the unconstrained chain optimum (its end entries are the fixed knots; the rows see only
    // interior knots, as their fixed-knot parts are on their bound's side).
    dc.z0 = chain_minimizer(std::vector<Mat33>(n + 1, Mat33::Zero()), ChainFactor(models));
    dc.P_diag.assign(n + 1, Mat9::Zero());
    dc.P_up.assign(n + 1, Mat9::Zero());
    for (int j = 1; j < n; ++j) {
      dc.P_diag[j] = per_axis(2.0 * (models[j - 1].H.bottomRightCorner<3, 3>() + models[j].H.topLeftCorner<3, 3>()));
      if (j + 1 < n) dc.P_up[j] = per_axis(2.0 * models[j].H.topRightCorner<3, 3>());
    }
  }
  DualCache& dc = *dual_cache;
  auto key = [&](int i, int k, RowKind kind, int index) {
    return ((static_cast<long long>(i) * K + k) * 3 + static_cast<int>(kind)) * (kMaxCorridorRows + 1) + index;
  };
  auto add = [&](int i, RowKind kind, int k, int index, const Eigen::Vector3d& dir, double beta, double lambda0) {
    const long long id = key(i, k, kind, index);
    if (dc.index.count(id)) return;
    dc.index[id] = static_cast<int>(dc.rows.size());
    const SegmentModel& m = models[i];
    DualRow r;
    r.segment = i;
    r.sample = k;
    r.index = index;
    r.kind = kind;
    r.direction = dir;
    const auto& P = kind == RowKind::corridor ? m.Pp : kind == RowKind::velocity ? m.Pv : m.Pa;
    const Basis w = P.row(k) * m.Bminv;
    for (int q = 0; q < 3; ++q) {
      r.left.row(q) = w(q) * dir.transpose();
      r.right.row(q) = w(q + 3) * dir.transpose();
    }
    r.beta = beta;
    // Fixed knots (the chain's ends) move to the bound's side.
    if (i == 0) r.beta -= r.left.cwiseProduct(z_start.topRows<3>()).sum(), r.left.setZero();
    if (i == n - 1) r.beta -= r.right.cwiseProduct(z_goal.topRows<3>()).sum(), r.right.setZero();
    r.warm = std::max(0.0, lambda0);
    dc.rows.push_back(r);
  };
  // Rows of the trajectory through `knots`: in the first pass those within (near_c, near_b) of
  // their bound or with a positive ADMM multiplier; in the cutting-plane passes the violated ones
  // (a violated ball gets one more tangent plane, at most 8 per sample).
  auto collect = [&](const std::vector<Mat33>& knots, bool first) {
    const double near_c = first ? st.stop.refine_near_corridor : 0.0, near_b = first ? st.stop.refine_near_limit : 0.0;
    for (int i = 0; i < n; ++i) {
      const SegmentModel& m = models[i];
      const NormalizedCorridor& nc = corridors[m.corridor];
      const SegmentData& d = data[i];
      Mat63 Zi;
      Zi << knots[i], knots[i + 1];
      const Mat63 C = m.Bminv * Zi;
      const MatX g = (m.Pp * C) * nc.A.transpose();
      const MatK3 v = m.Pv * C, acc = m.Pa * C;
      for (int k = 0; k < K; ++k) {
        if ((i == 0 && k == 0) || (i == n - 1 && k == K - 1)) continue;  // fixed start and goal
        for (Eigen::Index r = 0; r < g.cols(); ++r) {
          const double lambda0 = first ? info.rho.corridor * d.wc(k, r) : 0.0;
          if (lambda0 > 0 || g(k, r) > nc.b_posed(r) - near_c)
            add(i, RowKind::corridor, k, static_cast<int>(r), nc.A.row(r).transpose(), nc.b_posed(r), lambda0);
        }
        if (k == 0 && i > 0) continue;  // v, a there are those at the last sample of segment i - 1
        auto ball = [&](RowKind kind, const Eigen::RowVector3d& x, const Eigen::RowVector3d& w, double rho, double radius) {
          const double s = x.norm();
          if (!(s > 0)) return;
          const double lambda0 = first ? rho * w.dot(x) / s : 0.0;
          if (!(lambda0 > 0 || s > (1.0 - near_b) * radius)) return;
          int& planes = dc.planes[key(i, k, kind, 0)];
          if (first && planes > 0) return;  // the cached plane serves
          if (planes >= 8) return;
          add(i, kind, k, planes++, x.transpose() / s, radius, lambda0);
        };
        ball(RowKind::velocity, v.row(k), d.wv.row(k), info.rho.velocity, v_posed);
        ball(RowKind::acceleration, acc.row(k), d.wa.row(k), info.rho.acceleration, a_posed);
      }
    }
  };
  collect(rebuilt.knots, true);
  // Cutting planes: solve the QP on the set, add the rows its solution violates (the chain's low
  // modes let it move metres for little energy where no row holds it), solve again from there.
  // Each round can only raise the bound.
  std::vector<Mat33> knots = rebuilt.knots;
  for (int round = 0; round < st.stop.refine_rounds; ++round) {
    const int m = static_cast<int>(dc.rows.size());
    if (m > st.stop.refine_max_rows) {
      dual_cache.reset();
      return false;
    }
    solve_knot_qp(dc, n, knots, st.stop.refine_iterations, std::abs(rebuilt.energy));
    collect(knots, false);
    if (static_cast<int>(dc.rows.size()) == m) {  // nothing violated: the QP's solution is feasible
      refine_closed = true;
      break;
    }
  }
  // Outputs: multipliers in the solver's layout, and the Lagrangian minimizer's knots.
  const int m = static_cast<int>(dc.lambda.size());
  lam.corridor.resize(n);
  lam.velocity.resize(n);
  lam.acceleration.resize(n);
  for (int i = 0; i < n; ++i) {
    lam.corridor[i].setZero(K, data[i].wc.cols());
    lam.velocity[i].setZero(K, 3);
    lam.acceleration[i].setZero(K, 3);
  }
  primal.knots = knots;
  for (int r = 0; r < m; ++r) {
    const DualRow& row = dc.rows[r];
    const double l = dc.lambda(r);
    if (l == 0) continue;
    if (row.kind == RowKind::corridor) lam.corridor[row.segment](row.sample, row.index) += l;
    else if (row.kind == RowKind::velocity) lam.velocity[row.segment].row(row.sample) += l * row.direction.transpose();
    else lam.acceleration[row.segment].row(row.sample) += l * row.direction.transpose();
  }
  ++info.refinements;
  return true;
}

}  // namespace atrs
