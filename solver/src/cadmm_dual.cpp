// Dual refinement of the certificate's multipliers (cadmm.hpp, "Stopping test").
//
// The ADMM's constraint multipliers converge more slowly than its primal, and the Lagrangian
// bound built from them lags the rebuilt trajectory's energy by far more than the trajectory lags
// the optimum. Any lambda >= 0 gives a valid bound, so the bound can be improved by maximizing it
// over lambda, restricted to a set S of candidate rows (rows the rebuilt trajectory nearly
// touches, and rows with a positive ADMM multiplier; a ball is represented by its tangent plane at
// the rebuilt trajectory's direction, which is a relaxation of it):
//   max_{lambda >= 0}  L_S(lambda) = c - 1/2 (q + A' lambda)' P^{-1} (q + A' lambda) - beta' lambda,
// the dual of  min_z 1/2 z' P z + q' z  s.t.  A z <= beta  over the interior knots z (P = 2K, the
// chain's energy Hessian, block tridiagonal). With X = P^{-1} A' (one O(N) chain solve per row)
// and M = A X, projected Gauss-Seidel on lambda costs O(|S|^2) per sweep. Rows outside S keep a
// zero multiplier, so S may be generous; if it holds the rows active at the optimum, the maximum is
// the optimum of the (tangent-plane) problem. The result is only a candidate: its bound is
// evaluated by the same exact lagrangian_bound() as the ADMM's own, and its primal z(lambda) by
// the same sampled and dense checks as the rebuilt trajectory.
#include <algorithm>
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

double dot(const DualRow& a, const std::vector<Mat33>& x) {
  return a.left.cwiseProduct(x[a.segment]).sum() + a.right.cwiseProduct(x[a.segment + 1]).sum();
}

}  // namespace

/// The refinement's rows, their X = P^{-1} a_r, M = A X and multipliers, kept between checks:
/// they depend only on the chain's durations (rows and K), so a later refinement starts from the
/// last one's set and multipliers and pays only for new rows. Dropped on setup and split.
struct DualCache {
  explicit DualCache(const std::vector<SegmentModel>& models) : chain(models) {}
  ChainFactor chain;
  std::vector<DualRow> rows;
  std::unordered_map<long long, int> index;  // row key -> position
  std::unordered_map<long long, int> planes; // (segment, sample, ball) -> tangent planes so far
  std::vector<std::vector<Mat33>> X;
  Eigen::MatrixXd M;
  Eigen::VectorXd g0, lambda;
  std::vector<Mat33> z0;
};

bool CadmmSolver::Impl::refine_multipliers(const Candidate& rebuilt, Candidate& primal, Multipliers& lam) {
  const int n = N();
  if (n < 2) return false;
  const int K = st.samples_per_segment;
  const double v_posed = Tc * problem.limits.v_max, a_posed = Tc * Tc * problem.limits.a_max;
  if (!dual_cache) {
    dual_cache = std::make_shared<DualCache>(models);
    DualCache& dc = *dual_cache;
    // z0: the unconstrained chain optimum (its end entries are the fixed knots; the dot products
    // below see only interior knots, as the rows' fixed-knot parts are on their bound's side).
    dc.z0 = chain_minimizer(std::vector<Mat33>(n + 1, Mat33::Zero()), dc.chain);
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
  std::vector<Mat33> knots;
  // Cutting planes on the dual: maximize over the set, then add the rows the Lagrangian minimizer
  // violates (the chain's low modes let it move metres for little energy where no row holds it)
  // and maximize again from there. Each round can only raise the bound.
  for (int round = 0; round < st.stop.refine_rounds; ++round) {
    const int m = static_cast<int>(dc.rows.size());
    if (m > st.stop.refine_max_rows) {
      dual_cache.reset();
      return false;
    }
    const int m_old = static_cast<int>(dc.X.size());
    for (int r = m_old; r < m; ++r) {
      const DualRow& row = dc.rows[r];
      dc.X.emplace_back(n + 1, Mat33::Zero());
      if (row.segment > 0) dc.X[r][row.segment] = 0.5 * row.left;  // X_r = P^{-1} a_r = K^{-1} a_r / 2
      if (row.segment + 1 < n) dc.X[r][row.segment + 1] += 0.5 * row.right;
      dc.chain.solve(dc.X[r]);
      dc.X[r][0].setZero();
      dc.X[r][n].setZero();
    }
    dc.M.conservativeResize(m, m);
    dc.g0.conservativeResize(m);
    dc.lambda.conservativeResize(m);
    for (int r = m_old; r < m; ++r) {
      for (int s = 0; s <= r; ++s) dc.M(r, s) = dc.M(s, r) = dot(dc.rows[r], dc.X[s]);
      dc.g0(r) = dot(dc.rows[r], dc.z0) - dc.rows[r].beta;  // the gradient of L_S at lambda = 0
      dc.lambda(r) = dc.rows[r].warm;
    }
    const Eigen::MatrixXd& M = dc.M;
    const Eigen::VectorXd& g0 = dc.g0;
    Eigen::VectorXd& lam_v = dc.lambda;
    // Projected Gauss-Seidel from the warm start; grad = g0 - M lambda. Stops when a sweep raises
    // L_S by less than 1e-9 of the energy scale (the bound is needed to ~1e-3).
    Eigen::VectorXd grad = g0 - M * lam_v;
    const double scale = std::max(std::abs(rebuilt.energy), 1e-300);
    for (int sweep = 0; sweep < st.stop.refine_sweeps; ++sweep) {
      double gain = 0;
      for (int r = 0; r < m; ++r) {
        if (!(M(r, r) > 0)) continue;
        const double next = std::max(0.0, lam_v(r) + grad(r) / M(r, r));
        const double step = next - lam_v(r);
        if (step == 0) continue;
        gain += step * grad(r) - 0.5 * M(r, r) * step * step;
        lam_v(r) = next;
        grad.noalias() -= M.col(r) * step;
      }
      if (gain < 1e-9 * scale) break;
    }
    // Newton on the rows the sweeps left positive (M_FF lambda_F = g0_F, the others at zero);
    // rows that come out negative leave, a few rounds; kept if it raises L_S.
    double best_val = -0.5 * lam_v.dot(M * lam_v) + g0.dot(lam_v);
    std::vector<int> free;
    for (int r = 0; r < m; ++r)
      if (lam_v(r) > 0) free.push_back(r);
    for (int newton = 0; newton < 4 && !free.empty(); ++newton) {
      const int f = static_cast<int>(free.size());
      Eigen::MatrixXd Mf(f, f);
      Eigen::VectorXd gf(f);
      for (int a = 0; a < f; ++a) {
        gf(a) = g0(free[a]);
        for (int b = 0; b < f; ++b) Mf(a, b) = M(free[a], free[b]);
      }
      const Eigen::VectorXd lf = Mf.ldlt().solve(gf);
      if (!lf.allFinite()) break;
      Eigen::VectorXd cand = Eigen::VectorXd::Zero(m);
      std::vector<int> keep;
      for (int a = 0; a < f; ++a) {
        cand(free[a]) = std::max(0.0, lf(a));
        if (lf(a) > 0) keep.push_back(free[a]);
      }
      const double val = -0.5 * cand.dot(M * cand) + g0.dot(cand);
      if (val > best_val) {
        best_val = val;
        lam_v = cand;
      }
      if (static_cast<int>(keep.size()) == f) break;
      free = std::move(keep);
    }
    // The Lagrangian minimizer z(lambda) = z0 - X lambda.
    knots = dc.z0;
    for (int r = 0; r < m; ++r)
      if (lam_v(r) != 0)
        for (int j = 1; j < n; ++j) knots[j] -= lam_v(r) * dc.X[r][j];
    collect(knots, false);
    if (static_cast<int>(dc.rows.size()) == m) break;  // nothing violated: z(lambda) solves the problem
  }
  // Outputs: multipliers in the solver's layout, and the Lagrangian minimizer's knots.
  const int m = static_cast<int>(dc.X.size());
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
