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

// Interior-point tolerance of the cutting-plane rounds before the closing one (measured on Map A
// medium chains at the speed limit: 1e-3 saves a quarter of the refinement time and changes no
// stop; 1e-2 changes some).
constexpr double kRoundTolerance = 1e-3;
// With polishing the QP's solution is a candidate trajectory: every round is solved to at most
// this (on the 1500 held-out polished runs, loose rounds moved 3 stops and a 1e-6 tolerance 1
// more; StoppingCriteria::refine_tolerance).
constexpr double kPolishTolerance = 1e-9;

enum class RowKind { corridor, velocity, acceleration };

struct DualRow {
  int segment = 0, sample = 0, index = 0;  // index: corridor row, or tangent plane number of a ball
  RowKind kind = RowKind::corridor;
  Eigen::Vector3d direction = Eigen::Vector3d::Zero();  // a_r, or the ball's tangent-plane normal
  double beta = 0;                                      // bound, fixed knots moved to this side
  double warm = 0;                                      // multiplier it starts from
  int group = 0;                                        // its (segment, sample, kind) in DualCache::groups
};

// The rows of one (segment, sample, kind) share the sample's basis weights: left = wl d', right =
// wr d' with d the row's direction, so vec(left) = kron(d, wl) and the Newton matrix's share of
// the group is kron(sum_r w_r d_r d_r', wl wl') (and wr wr', wl wr'): one 9 x 9 update per group,
// not per row.
struct RowGroup {
  int segment = 0;
  Eigen::Vector3d wl = Eigen::Vector3d::Zero(), wr = Eigen::Vector3d::Zero();  // zero on a fixed knot
};

using Vec9 = Eigen::Matrix<double, 9, 1>;
using Mat9 = Eigen::Matrix<double, 9, 9>;

inline Eigen::Map<const Vec9> vec(const Mat33& m) { return Eigen::Map<const Vec9>(m.data()); }
inline Eigen::Map<Vec9> vec(Mat33& m) { return Eigen::Map<Vec9>(m.data()); }
inline Eigen::Map<const Mat33> knot(const Vec9& v) { return Eigen::Map<const Mat33>(v.data()); }
inline Eigen::Map<Mat33> knot(Vec9& v) { return Eigen::Map<Mat33>(v.data()); }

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

// Key of row `index` (corridor face, or tangent plane of a ball) at sample k of segment i.
inline long long row_key(int K, int i, int k, RowKind kind, int index) {
  return ((static_cast<long long>(i) * K + k) * 3 + static_cast<int>(kind)) * (kMaxCorridorRows + 1) + index;
}

// out += kron(M, a b'): block (p, q) of 3 x 3 is M(p, q) a b' (the column-major vec of a knot's
// Mat33 has the axes as the outer index).
inline void add_kron(const Mat33& M, const Eigen::Vector3d& a, const Eigen::Vector3d& b, Mat9& out) {
  const Mat33 ab = a * b.transpose();
  for (int q = 0; q < 3; ++q)
    for (int p = 0; p < 3; ++p) out.block<3, 3>(3 * p, 3 * q) += M(p, q) * ab;
}

}  // namespace

/// The refinement's rows, kept between checks: they depend only on the chain's durations, so a
/// later refinement starts from the last one's set (grown by its cutting planes) and multipliers.
/// Dropped on setup; on a split only the split segment's rows go (split_dual_cache).
struct DualCache {
  std::vector<DualRow> rows;
  std::unordered_map<long long, int> index;  // row key -> position
  std::unordered_map<long long, int> planes; // (segment, sample, ball) -> tangent planes so far
  std::vector<RowGroup> groups;
  std::unordered_map<long long, int> group_index;  // (segment, sample, kind) -> position in groups
  Eigen::VectorXd lambda;                    // last multipliers, per row
  Eigen::VectorXd slack;                     // last slacks, per row of the last solve (resume)
  std::vector<Mat33> z0;                     // unconstrained chain optimum (fixed ends included)
  std::vector<Mat9> P_diag, P_up;            // the energy Hessian P = 2 K, per interior knot
  bool chain_stale = true;                   // z0, P_diag, P_up to be (re)computed
};

namespace {

// Primal-dual interior point (Mehrotra) on the knot QP of the rows in dc; z (interior knots)
// starts from `z` and returns the solution, lambda from dc.lambda (>= 0 on return). Stops when
// the complementarity gap and the dual residual are below `tolerance` of the energy scale and the
// primal residual below `tolerance`, or after max_iterations.
void solve_knot_qp(DualCache& dc, int n, std::vector<Mat33>& z, int max_iterations, double tolerance, double energy_scale,
                   bool resume = false) {
  const int m = static_cast<int>(dc.rows.size());
  const int ng = static_cast<int>(dc.groups.size());
  std::vector<Eigen::Vector3d> gv(ng);
  // out = A v. Row r of group g: a_r' v = d_r' (V_i' wl + V_{i+1}' wr), V_j knot j's 3 x 3.
  auto rows_times = [&](const std::vector<Vec9>& v, Eigen::VectorXd& out) {
    for (int g = 0; g < ng; ++g) {
      const RowGroup& grp = dc.groups[g];
      gv[g].setZero();
      if (grp.segment >= 1) gv[g].noalias() += knot(v[grp.segment]).transpose() * grp.wl;
      if (grp.segment + 1 <= n - 1) gv[g].noalias() += knot(v[grp.segment + 1]).transpose() * grp.wr;
    }
    for (int r = 0; r < m; ++r) out(r) = gv[dc.rows[r].group].dot(dc.rows[r].direction);
  };
  // out += A' w: V_i += wl (sum_r w_r d_r)', V_{i+1} += wr (...)' per group.
  auto add_At = [&](const Eigen::VectorXd& w, std::vector<Vec9>& out) {
    std::fill(gv.begin(), gv.end(), Eigen::Vector3d::Zero());
    for (int r = 0; r < m; ++r) gv[dc.rows[r].group] += w(r) * dc.rows[r].direction;
    for (int g = 0; g < ng; ++g) {
      const RowGroup& grp = dc.groups[g];
      if (grp.segment >= 1) knot(out[grp.segment]).noalias() += grp.wl * gv[g].transpose();
      if (grp.segment + 1 <= n - 1) knot(out[grp.segment + 1]).noalias() += grp.wr * gv[g].transpose();
    }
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
  Eigen::VectorXd s(m), lam(m), ax(m), w_rhs(m), adx(m);
  const double mu0 = 1e-3 * std::max(energy_scale, 1e-12) / std::max(m, 1);
  rows_times(x, ax);
  if (resume && dc.slack.size() == m && dc.lambda.size() == m) {  // continue the last solve's iterate
    s = dc.slack;
    lam = dc.lambda.cwiseMax(1e-300);
  } else {
    for (int r = 0; r < m; ++r) {
      s(r) = std::max(std::abs(dc.rows[r].beta - ax(r)), 1e-3);
      lam(r) = std::max(r < dc.lambda.size() ? dc.lambda(r) : dc.rows[r].warm, mu0 / s(r));
    }
  }
  std::vector<Vec9> rd(n + 1), dx(n + 1), rhs(n + 1), tmp(n + 1);
  Eigen::VectorXd rp(m), ds(m), dl(m), dsa(m), dla(m), rc(m);
  BlockTridiagonal Nm(n);
  std::vector<Mat33> M(ng);
  for (int it = 0; it < max_iterations; ++it) {
    // Residuals: r_d = P (x - x0) + A' lambda, r_p = A x + s - beta.
    for (int j = 1; j < n; ++j) tmp[j] = x[j] - x0[j];
    P_times(tmp, rd);
    add_At(lam, rd);
    double pinf = 0;
    for (int r = 0; r < m; ++r) {
      rp(r) = ax(r) + s(r) - dc.rows[r].beta;
      pinf = std::max(pinf, std::abs(rp(r)));
    }
    const double mu = m ? s.dot(lam) / m : 0.0;
    double dinf = 0;
    for (int j = 1; j < n; ++j) dinf = std::max(dinf, rd[j].lpNorm<Eigen::Infinity>());
    if (m == 0 || (mu * m <= tolerance * energy_scale && pinf <= tolerance && dinf <= tolerance * std::max(1.0, energy_scale)))
      break;
    // Newton matrix P + A' diag(lambda / s) A, by groups (RowGroup).
    for (int j = 1; j < n; ++j) Nm.D[j] = dc.P_diag[j], Nm.E[j] = dc.P_up[j];
    std::fill(M.begin(), M.end(), Mat33::Zero());
    for (int r = 0; r < m; ++r) {
      const DualRow& row = dc.rows[r];
      M[row.group].noalias() += (lam(r) / s(r)) * row.direction * row.direction.transpose();
    }
    for (int g = 0; g < ng; ++g) {
      const RowGroup& grp = dc.groups[g];
      const int i = grp.segment;
      const bool l = i >= 1, rr = i + 1 <= n - 1;
      if (l) add_kron(M[g], grp.wl, grp.wl, Nm.D[i]);
      if (rr) add_kron(M[g], grp.wr, grp.wr, Nm.D[i + 1]);
      if (l && rr) add_kron(M[g], grp.wl, grp.wr, Nm.E[i]);
    }
    if (!Nm.factor()) break;
    // One Newton direction for complementarity target r_c (S Lambda e - target):
    //   N dx = -r_d + A' S^{-1} (r_c - Lambda r_p),  ds = -r_p - A dx,  dl = S^{-1} (-r_c - Lambda ds).
    auto direction = [&](const Eigen::VectorXd& rcv, Eigen::VectorXd& ds_out, Eigen::VectorXd& dl_out) {
      for (int j = 1; j < n; ++j) rhs[j] = -rd[j];
      w_rhs = (rcv - lam.cwiseProduct(rp)).cwiseQuotient(s);
      add_At(w_rhs, rhs);
      Nm.solve(rhs);
      dx = rhs;
      rows_times(dx, adx);
      for (int r = 0; r < m; ++r) {
        ds_out(r) = -rp(r) - adx(r);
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
    rows_times(x, ax);
  }
  dc.lambda = lam.cwiseMax(0.0);
  dc.slack = s;
  for (int j = 1; j < n; ++j) vec(z[j]) = x[j];
}

}  // namespace

std::shared_ptr<DualCache> CadmmSolver::Impl::copy_dual_cache(const std::shared_ptr<DualCache>& c) {
  return c ? std::make_shared<DualCache>(*c) : nullptr;
}

void CadmmSolver::Impl::split_dual_cache(int segment) {
  if (!dual_cache) return;
  DualCache& dc = *dual_cache;
  const int K = st.samples_per_segment;
  DualCache out;
  std::vector<int> group_map(dc.groups.size(), -1);
  std::vector<double> lambda;
  for (std::size_t r = 0; r < dc.rows.size(); ++r) {
    DualRow row = dc.rows[r];
    if (row.segment == segment) continue;
    if (row.segment > segment) ++row.segment;
    int& g = group_map[static_cast<std::size_t>(row.group)];
    if (g < 0) {
      g = static_cast<int>(out.groups.size());
      RowGroup grp = dc.groups[static_cast<std::size_t>(row.group)];
      grp.segment = row.segment;
      out.groups.push_back(grp);
      out.group_index[row_key(K, row.segment, row.sample, row.kind, 0)] = g;
    }
    row.group = g;
    out.index[row_key(K, row.segment, row.sample, row.kind, row.index)] = static_cast<int>(out.rows.size());
    if (row.kind != RowKind::corridor) {
      int& planes = out.planes[row_key(K, row.segment, row.sample, row.kind, 0)];
      planes = std::max(planes, row.index + 1);
    }
    if (static_cast<Eigen::Index>(r) < dc.lambda.size()) lambda.push_back(dc.lambda(static_cast<Eigen::Index>(r)));
    out.rows.push_back(row);
  }
  // Multipliers exist for a prefix of the rows (those of the last solve); the kept rows keep
  // their order, so they stay a prefix.
  out.lambda = Eigen::Map<const Eigen::VectorXd>(lambda.data(), static_cast<Eigen::Index>(lambda.size()));
  out.chain_stale = true;
  dc = std::move(out);
}

bool CadmmSolver::Impl::refine_multipliers(const Candidate& rebuilt, Candidate& primal, Multipliers& lam) {
  const int n = N();
  if (n < 2) return false;
  const int K = st.samples_per_segment;
  const double v_posed = Tc * problem.limits.v_max, a_posed = Tc * Tc * problem.limits.a_max;
  if (!dual_cache) dual_cache = std::make_shared<DualCache>();
  if (dual_cache->chain_stale) {
    DualCache& dc = *dual_cache;
    dc.chain_stale = false;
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
  const auto key = [K](int i, int k, RowKind kind, int index) { return row_key(K, i, k, kind, index); };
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
    // a_r on knot i and knot i+1 (rows p, v, a; columns axes): wl d', wr d' (RowGroup).
    const Eigen::Vector3d wl = w.head<3>().transpose(), wr = w.tail<3>().transpose();
    r.beta = beta;
    // Fixed knots (the chain's ends) move to the bound's side.
    if (i == 0) r.beta -= (wl * dir.transpose()).cwiseProduct(z_start.topRows<3>()).sum();
    if (i == n - 1) r.beta -= (wr * dir.transpose()).cwiseProduct(z_goal.topRows<3>()).sum();
    r.warm = std::max(0.0, lambda0);
    const auto [g, fresh] = dc.group_index.emplace(key(i, k, kind, 0), static_cast<int>(dc.groups.size()));
    if (fresh) {
      RowGroup grp;
      grp.segment = i;
      if (i > 0) grp.wl = wl;
      if (i < n - 1) grp.wr = wr;
      dc.groups.push_back(grp);
    }
    r.group = g->second;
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
  // A round that is not the last only needs the QP's solution, to find the violated rows: it
  // stops at `loose`, and the closing round's iterate is continued to `tol`.
  const double tol = st.stop.polish ? std::min(st.stop.refine_tolerance, kPolishTolerance) : st.stop.refine_tolerance;
  const double loose = st.stop.polish ? tol : std::max(tol, kRoundTolerance);
  for (int round = 0; round < st.stop.refine_rounds; ++round) {
    const int m = static_cast<int>(dc.rows.size());
    if (m > st.stop.refine_max_rows) {
      dual_cache.reset();
      return false;
    }
    const bool last = round + 1 == st.stop.refine_rounds;
    solve_knot_qp(dc, n, knots, st.stop.refine_iterations, last ? tol : loose, std::abs(rebuilt.energy));
    collect(knots, false);
    if (static_cast<int>(dc.rows.size()) == m) {  // nothing violated: the QP's solution is feasible
      if (!last && loose > tol) solve_knot_qp(dc, n, knots, st.stop.refine_iterations, tol, std::abs(rebuilt.energy), true);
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
