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
// primal-dual interior-point step (Mehrotra predictor-corrector) costs O(N + |S|). A speed or
// acceleration ball ||u|| <= r at a sample is a second-order cone (r, -u) in Q^4, handled exactly
// with Nesterov-Todd scaling (Vandenberghe, "The CVXOPT linear and quadratic cone program
// solvers", 2010): its share of the Newton matrix is the 3 x 3 block of W^-2 on u. S starts as
// the rows the rebuilt trajectory nearly touches and the rows with a positive ADMM multiplier,
// and grows by cutting planes: the corridor rows and balls the QP's solution violates, until none
// is. The multipliers are only a candidate: their bound is evaluated by the same exact
// lagrangian_bound() as the ADMM's own, over every row, so an inexact interior-point solve can
// only give a weaker bound, never an invalid one.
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

// A corridor face at one sample: a_r' x <= beta.
struct DualRow {
  int segment = 0, sample = 0, index = 0;  // index: the corridor's row
  Eigen::Vector3d direction = Eigen::Vector3d::Zero();  // a_r
  double beta = 0;                                      // bound, fixed knots moved to this side
  double warm = 0;                                      // multiplier it starts from
  int group = 0;                                        // its (segment, sample, kind) in DualCache::groups
};

// A speed or acceleration ball at one sample: ||u|| <= radius with u = u_x + fixed, u_x the
// group's linear map of the interior knots. As a cone constraint h - G x in Q^4 with
// G = [0; U], h = (radius, -fixed); its multiplier z = (z0, y) in Q^4 enters the Lagrangian as
// y' u - z0 radius, and the bound as y' u - radius ||y|| (the ball's support function).
struct DualCone {
  int segment = 0, sample = 0;
  RowKind kind = RowKind::velocity;
  double radius = 0;
  Eigen::Vector3d fixed = Eigen::Vector3d::Zero();  // the fixed knots' share of u
  Eigen::Vector3d warm = Eigen::Vector3d::Zero();   // multiplier y it starts from
  int group = 0;
};

// The rows of one (segment, sample, kind) share the sample's basis weights: left = wl d', right =
// wr d' with d the row's direction, so vec(left) = kron(d, wl) and the Newton matrix's share of
// the group is kron(sum_r w_r d_r d_r', wl wl') (and wr wr', wl wr'): one 9 x 9 update per group,
// not per row. A ball's group is its u = V_i' wl + V_{i+1}' wr, its share kron(W^-2_uu, wl wl').
struct RowGroup {
  int segment = 0;
  Eigen::Vector3d wl = Eigen::Vector3d::Zero(), wr = Eigen::Vector3d::Zero();  // zero on a fixed knot
};

using Vec9 = Eigen::Matrix<double, 9, 1>;
using Mat9 = Eigen::Matrix<double, 9, 9>;
using Vec4 = Eigen::Vector4d;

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

// Key of row `index` (corridor face; 0 for a ball) at sample k of segment i.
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

// Second-order cone Q^4 = {(t, x): t >= ||x||}: its Jordan algebra and Nesterov-Todd scaling.
inline double soc_det(const Vec4& v) {  // t^2 - ||x||^2, factored against cancellation near the boundary
  const double nx = v.tail<3>().norm();
  return (v(0) - nx) * (v(0) + nx);
}
inline Vec4 soc_product(const Vec4& u, const Vec4& v) {  // u o v = (u'v, u0 v1 + v0 u1)
  Vec4 out;
  out(0) = u.dot(v);
  out.tail<3>() = u(0) * v.tail<3>() + v(0) * u.tail<3>();
  return out;
}
inline Vec4 soc_divide(const Vec4& l, const Vec4& r) {  // u with l o u = r (l in the interior)
  Vec4 u;
  u(0) = (l(0) * r(0) - l.tail<3>().dot(r.tail<3>())) / soc_det(l);
  u.tail<3>() = (r.tail<3>() - u(0) * l.tail<3>()) / l(0);
  return u;
}
// Largest a in [0, 1] with v + a dv in the cone's closure (v interior): the first root of
// det(v + a dv), a quadratic.
inline double soc_step(const Vec4& v, const Vec4& dv) {
  const double a = soc_det(dv), b = 2.0 * (v(0) * dv(0) - v.tail<3>().dot(dv.tail<3>())), c = soc_det(v);
  double best = 1.0;
  const auto take = [&](double root) {
    if (root > 0 && root < best) best = root;
  };
  if (std::abs(a) <= 1e-14 * (std::abs(b) + std::abs(c))) {
    if (b < 0) take(-c / b);
  } else {
    const double disc = b * b - 4.0 * a * c;
    if (disc >= 0) {
      const double q = -0.5 * (b + std::copysign(std::sqrt(disc), b));
      take(q / a);
      if (q != 0) take(c / q);
    }
  }
  if (v(0) + best * dv(0) < 0) best = std::min(best, -v(0) / dv(0));  // round-off guard
  return best;
}
// NT scaling of (s, z), both interior: W = eta (2 v v' - J), W z = W^-1 s = lambda (CVXOPT's
// coneprog notes, section 4.3; checked numerically), applied as rank-one updates:
// W x = eta (2 v (v'x) - J x), W^-1 x = (2 Jv ((Jv)'x) - J x) / eta. The Newton matrix needs the
// u-block of W^-2 = (2 J wb wb' J - J) / eta^2, which is (2 wb_u wb_u' + I) / eta^2.
struct SocScaling {
  Vec4 v = Vec4::Zero(), Jv = Vec4::Zero(), lambda = Vec4::Zero();
  Eigen::Vector3d wbu = Eigen::Vector3d::Zero();
  double eta = 1;
  static Vec4 J(Vec4 x) {
    x.tail<3>() = -x.tail<3>();
    return x;
  }
  Vec4 W(const Vec4& x) const { return eta * (2.0 * v.dot(x) * v - J(x)); }
  Vec4 Winv(const Vec4& x) const { return (2.0 * Jv.dot(x) * Jv - J(x)) / eta; }
  Mat33 Winv2_uu() const { return (2.0 * wbu * wbu.transpose() + Mat33::Identity()) / (eta * eta); }
  bool compute(const Vec4& s, const Vec4& z) {
    const double ds = soc_det(s), dz = soc_det(z);
    if (!(ds > 0 && dz > 0 && s(0) > 0 && z(0) > 0)) return false;
    const double ns = std::sqrt(ds), nz = std::sqrt(dz);
    const Vec4 sb = s / ns, zb = z / nz;
    const double gamma = std::sqrt(0.5 * (1.0 + sb.dot(zb)));
    const Vec4 wb = (sb + J(zb)) / (2.0 * gamma);
    wbu = wb.tail<3>();
    v = wb;  // v = (wb + e) / sqrt(2 (wb_0 + 1))
    v(0) += 1.0;
    v /= std::sqrt(2.0 * (wb(0) + 1.0));
    Jv = J(v);
    eta = std::sqrt(ns / nz);
    lambda = W(z);
    return true;
  }
};

}  // namespace

/// The refinement's rows, kept between checks: they depend only on the chain's durations, so a
/// later refinement starts from the last one's set (grown by its cutting planes) and multipliers.
/// Dropped on setup; on a split only the split segment's rows go (split_dual_cache).
struct DualCache {
  std::vector<DualRow> rows;
  std::vector<DualCone> cones;
  std::unordered_map<long long, int> index;  // row or cone key -> position in rows or cones
  std::vector<RowGroup> groups;
  std::unordered_map<long long, int> group_index;  // (segment, sample, kind) -> position in groups
  Eigen::VectorXd lambda;                    // last multipliers, per row (a prefix of the rows)
  Eigen::VectorXd slack;                     // last slacks, per row of the last solve (resume)
  std::vector<Vec4> cone_z, cone_s;          // the same per cone (a prefix of the cones)
  std::vector<Mat33> z0;                     // unconstrained chain optimum (fixed ends included)
  std::vector<Mat9> P_diag, P_up;            // the energy Hessian P = 2 K, per interior knot
  bool chain_stale = true;                   // z0, P_diag, P_up to be (re)computed
};

namespace {

// Primal-dual interior point (Mehrotra) on the knot QP of the rows and cones in dc; z (interior
// knots) starts from `z` and returns the solution, the multipliers from dc.lambda / dc.cone_z
// (in the cones on return). Stops when the complementarity gap and the dual residual are below
// `tolerance` of the energy scale and the primal residual below `tolerance` (returns true), or
// after max_iterations or a failed factorization or scaling (returns false).
bool solve_knot_qp(DualCache& dc, int n, std::vector<Mat33>& z, int max_iterations, double tolerance, double energy_scale,
                   bool resume = false) {
  const int m = static_cast<int>(dc.rows.size());
  const int nc = static_cast<int>(dc.cones.size());
  const int ng = static_cast<int>(dc.groups.size());
  const int degree = m + nc;
  std::vector<Eigen::Vector3d> gv(ng);
  // out = A v for the rows, cu = U v for the cones. Group g: u_g = V_i' wl + V_{i+1}' wr, V_j
  // knot j's 3 x 3; row r of group g: a_r' v = d_r' u_g.
  auto rows_times = [&](const std::vector<Vec9>& v, Eigen::VectorXd& out, std::vector<Eigen::Vector3d>& cu) {
    for (int g = 0; g < ng; ++g) {
      const RowGroup& grp = dc.groups[g];
      gv[g].setZero();
      if (grp.segment >= 1) gv[g].noalias() += knot(v[grp.segment]).transpose() * grp.wl;
      if (grp.segment + 1 <= n - 1) gv[g].noalias() += knot(v[grp.segment + 1]).transpose() * grp.wr;
    }
    for (int r = 0; r < m; ++r) out(r) = gv[dc.rows[r].group].dot(dc.rows[r].direction);
    for (int c = 0; c < nc; ++c) cu[c] = gv[dc.cones[c].group];
  };
  // out += A' w + U' y: V_i += wl (sum w_r d_r + y)', V_{i+1} += wr (...)' per group.
  auto add_At = [&](const Eigen::VectorXd& w, const std::vector<Eigen::Vector3d>& y, std::vector<Vec9>& out) {
    std::fill(gv.begin(), gv.end(), Eigen::Vector3d::Zero());
    for (int r = 0; r < m; ++r) gv[dc.rows[r].group] += w(r) * dc.rows[r].direction;
    for (int c = 0; c < nc; ++c) gv[dc.cones[c].group] += y[c];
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
  std::vector<Eigen::Vector3d> cx(nc), cdx(nc), y_rhs(nc), ylam(nc);
  std::vector<Vec4> cs(nc), cz(nc), crz(nc), cds(nc), cdz(nc), cdsa(nc), cdza(nc), ct(nc), crc(nc);  // ct: lambda \ r_c per cone
  std::vector<SocScaling> scal(nc);
  const double mu0 = 1e-3 * std::max(energy_scale, 1e-12) / std::max(degree, 1);
  rows_times(x, ax, cx);
  const bool resumed = resume && dc.slack.size() == m && dc.lambda.size() == m && static_cast<int>(dc.cone_s.size()) == nc &&
                       static_cast<int>(dc.cone_z.size()) == nc;
  if (resumed) {  // continue the last solve's iterate
    s = dc.slack;
    lam = dc.lambda.cwiseMax(1e-300);
    cs = dc.cone_s;
    cz = dc.cone_z;
  } else {
    for (int r = 0; r < m; ++r) {
      s(r) = std::max(std::abs(dc.rows[r].beta - ax(r)), 1e-3);
      lam(r) = std::max(r < dc.lambda.size() ? dc.lambda(r) : dc.rows[r].warm, mu0 / s(r));
    }
    for (int c = 0; c < nc; ++c) {
      const DualCone& cone = dc.cones[c];
      const Eigen::Vector3d u = cx[c] + cone.fixed;
      const double nu = u.norm();
      cs[c] << nu + std::max(std::abs(cone.radius - nu), 1e-3), -u;
      Vec4 zc;
      if (c < static_cast<int>(dc.cone_z.size())) zc = dc.cone_z[c];
      else zc << cone.warm.norm(), cone.warm;
      zc(0) = std::max(zc(0), zc.tail<3>().norm() + mu0 / (cs[c](0) - nu));
      cz[c] = zc;
    }
  }
  std::vector<Vec9> rd(n + 1), dx(n + 1), rhs(n + 1), tmp(n + 1);
  Eigen::VectorXd rp(m), ds(m), dl(m), dsa(m), dla(m), rc(m);
  BlockTridiagonal Nm(n);
  std::vector<Mat33> M(ng);
  bool converged = false;
  for (int it = 0; it < max_iterations; ++it) {
    // Residuals: r_d = P (x - x0) + A' lambda + U' y, r_p = A x + s - beta (rows) and
    // G x + s - h (cones).
    for (int j = 1; j < n; ++j) tmp[j] = x[j] - x0[j];
    P_times(tmp, rd);
    for (int c = 0; c < nc; ++c) ylam[c] = cz[c].tail<3>();
    add_At(lam, ylam, rd);
    double pinf = 0, gap = s.dot(lam);
    for (int r = 0; r < m; ++r) {
      rp(r) = ax(r) + s(r) - dc.rows[r].beta;
      pinf = std::max(pinf, std::abs(rp(r)));
    }
    for (int c = 0; c < nc; ++c) {
      crz[c](0) = cs[c](0) - dc.cones[c].radius;
      crz[c].tail<3>() = cx[c] + dc.cones[c].fixed + cs[c].tail<3>();
      pinf = std::max(pinf, crz[c].lpNorm<Eigen::Infinity>());
      gap += cs[c].dot(cz[c]);
    }
    const double mu = degree ? gap / degree : 0.0;
    double dinf = 0;
    for (int j = 1; j < n; ++j) dinf = std::max(dinf, rd[j].lpNorm<Eigen::Infinity>());
    if (degree == 0 || (gap <= tolerance * energy_scale && pinf <= tolerance && dinf <= tolerance * std::max(1.0, energy_scale))) {
      converged = true;
      break;
    }
    // Newton matrix P + A' diag(lambda / s) A + U' W^-2_uu U, by groups (RowGroup).
    bool scaled = true;
    for (int c = 0; c < nc && scaled; ++c) scaled = scal[c].compute(cs[c], cz[c]);
    if (!scaled) break;
    for (int j = 1; j < n; ++j) Nm.D[j] = dc.P_diag[j], Nm.E[j] = dc.P_up[j];
    std::fill(M.begin(), M.end(), Mat33::Zero());
    for (int r = 0; r < m; ++r) {
      const DualRow& row = dc.rows[r];
      M[row.group].noalias() += (lam(r) / s(r)) * row.direction * row.direction.transpose();
    }
    for (int c = 0; c < nc; ++c) M[dc.cones[c].group] += scal[c].Winv2_uu();
    for (int g = 0; g < ng; ++g) {
      const RowGroup& grp = dc.groups[g];
      const int i = grp.segment;
      const bool l = i >= 1, rr = i + 1 <= n - 1;
      if (l) add_kron(M[g], grp.wl, grp.wl, Nm.D[i]);
      if (rr) add_kron(M[g], grp.wr, grp.wr, Nm.D[i + 1]);
      if (l && rr) add_kron(M[g], grp.wl, grp.wr, Nm.E[i]);
    }
    if (!Nm.factor()) break;
    // One Newton direction for the complementarity targets. Rows (r_c = S Lambda e - target):
    //   ds = -r_p - A dx,  dl = S^{-1} (-r_c - Lambda ds).
    // Cones (lambda o (W dz + W^-1 ds) = r_c, scaled; t = lambda \ r_c):
    //   ds = -r_p - G dx,  dz = W^-2 (G dx + W t + r_p).
    // dx from N dx = -r_d + A' S^{-1} (r_c - Lambda r_p) - G' W^-2 (r_p + W t).
    auto direction = [&](const Eigen::VectorXd& rcv, const std::vector<Vec4>& crcv, Eigen::VectorXd& ds_out,
                         Eigen::VectorXd& dl_out, std::vector<Vec4>& cds_out, std::vector<Vec4>& cdz_out) {
      for (int j = 1; j < n; ++j) rhs[j] = -rd[j];
      w_rhs = (rcv - lam.cwiseProduct(rp)).cwiseQuotient(s);
      // W^-2 (r_p + W t) = W^-1 (W^-1 r_p + t): applied so, not through W (ill-conditioned near
      // the cone's boundary).
      for (int c = 0; c < nc; ++c) {
        ct[c] = soc_divide(scal[c].lambda, crcv[c]);  // t
        y_rhs[c] = -scal[c].Winv(scal[c].Winv(crz[c]) + ct[c]).tail<3>();
      }
      add_At(w_rhs, y_rhs, rhs);
      Nm.solve(rhs);
      dx = rhs;
      rows_times(dx, adx, cdx);
      for (int r = 0; r < m; ++r) {
        ds_out(r) = -rp(r) - adx(r);
        dl_out(r) = (-rcv(r) - lam(r) * ds_out(r)) / s(r);
      }
      for (int c = 0; c < nc; ++c) {
        Vec4 gdx;
        gdx << 0.0, cdx[c];
        cds_out[c] = -crz[c] - gdx;
        cdz_out[c] = scal[c].Winv(scal[c].Winv(gdx + crz[c]) + ct[c]);
      }
    };
    auto max_step = [&](const Eigen::VectorXd& v, const Eigen::VectorXd& dv, const std::vector<Vec4>& cv,
                        const std::vector<Vec4>& cdv) {
      double a = 1.0;
      for (Eigen::Index r = 0; r < v.size(); ++r)
        if (dv(r) < 0) a = std::min(a, -v(r) / dv(r));
      for (int c = 0; c < nc; ++c) a = std::min(a, soc_step(cv[c], cdv[c]));
      return a;
    };
    rc = s.cwiseProduct(lam);
    for (int c = 0; c < nc; ++c) crc[c] = -soc_product(scal[c].lambda, scal[c].lambda);
    direction(rc, crc, dsa, dla, cdsa, cdza);
    const double aa = std::min(max_step(s, dsa, cs, cdsa), max_step(lam, dla, cz, cdza));
    double gap_aff = (s + aa * dsa).dot(lam + aa * dla);
    for (int c = 0; c < nc; ++c) gap_aff += (cs[c] + aa * cdsa[c]).dot(cz[c] + aa * cdza[c]);
    const double sigma = std::pow(std::clamp(gap_aff / std::max(gap, 1e-300), 0.0, 1.0), 3);
    rc = s.cwiseProduct(lam) + dsa.cwiseProduct(dla) - Eigen::VectorXd::Constant(m, sigma * mu);
    for (int c = 0; c < nc; ++c) {
      // Mehrotra's corrector in the scaled space: (W^-1 ds_a) o (W dz_a).
      crc[c] = -soc_product(scal[c].lambda, scal[c].lambda) - soc_product(scal[c].Winv(cdsa[c]), scal[c].W(cdza[c]));
      crc[c](0) += sigma * mu;
    }
    direction(rc, crc, ds, dl, cds, cdz);
    const double a = std::min(1.0, 0.99 * std::min(max_step(s, ds, cs, cds), max_step(lam, dl, cz, cdz)));
    for (int j = 1; j < n; ++j) x[j] += a * dx[j];
    s += a * ds;
    lam += a * dl;
    for (int c = 0; c < nc; ++c) cs[c] += a * cds[c], cz[c] += a * cdz[c];
    rows_times(x, ax, cx);
  }
  dc.lambda = lam.cwiseMax(0.0);
  dc.slack = s;
  dc.cone_s = cs;
  dc.cone_z = cz;
  for (int j = 1; j < n; ++j) vec(z[j]) = x[j];
  return converged;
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
  // The kept group of `g`, now at segment `seg`.
  const auto regroup = [&](int g, int seg, int sample, RowKind kind) {
    int& to = group_map[static_cast<std::size_t>(g)];
    if (to < 0) {
      to = static_cast<int>(out.groups.size());
      RowGroup grp = dc.groups[static_cast<std::size_t>(g)];
      grp.segment = seg;
      out.groups.push_back(grp);
      out.group_index[row_key(K, seg, sample, kind, 0)] = to;
    }
    return to;
  };
  // Multipliers exist for a prefix of the rows and of the cones (those of the last solve); the
  // kept ones keep their order, so they stay a prefix.
  std::vector<double> lambda;
  for (std::size_t r = 0; r < dc.rows.size(); ++r) {
    DualRow row = dc.rows[r];
    if (row.segment == segment) continue;
    if (row.segment > segment) ++row.segment;
    row.group = regroup(row.group, row.segment, row.sample, RowKind::corridor);
    out.index[row_key(K, row.segment, row.sample, RowKind::corridor, row.index)] = static_cast<int>(out.rows.size());
    if (static_cast<Eigen::Index>(r) < dc.lambda.size()) lambda.push_back(dc.lambda(static_cast<Eigen::Index>(r)));
    out.rows.push_back(row);
  }
  for (std::size_t c = 0; c < dc.cones.size(); ++c) {
    DualCone cone = dc.cones[c];
    if (cone.segment == segment) continue;
    if (cone.segment > segment) ++cone.segment;
    cone.group = regroup(cone.group, cone.segment, cone.sample, cone.kind);
    out.index[row_key(K, cone.segment, cone.sample, cone.kind, 0)] = static_cast<int>(out.cones.size());
    if (c < dc.cone_z.size()) out.cone_z.push_back(dc.cone_z[c]);
    out.cones.push_back(cone);
  }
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
  // The (segment, sample, kind) group of a new row or cone: its basis weights on the two knots
  // (a_r on knot i and knot i+1 is wl d', wr d'; rows p, v, a; columns axes), and wl, wr with the
  // fixed knots' entries kept, for their share of the bound.
  struct Weights {
    Eigen::Vector3d wl, wr;
    int group;
  };
  auto group_of = [&](int i, int k, RowKind kind) {
    const SegmentModel& m = models[i];
    const auto& P = kind == RowKind::corridor ? m.Pp : kind == RowKind::velocity ? m.Pv : m.Pa;
    const Basis w = P.row(k) * m.Bminv;
    Weights out{w.head<3>().transpose(), w.tail<3>().transpose(), 0};
    const auto [g, fresh] = dc.group_index.emplace(key(i, k, kind, 0), static_cast<int>(dc.groups.size()));
    if (fresh) {
      RowGroup grp;
      grp.segment = i;
      if (i > 0) grp.wl = out.wl;
      if (i < n - 1) grp.wr = out.wr;
      dc.groups.push_back(grp);
    }
    out.group = g->second;
    return out;
  };
  // The fixed knots' (the chain's ends) share of the group's u.
  auto fixed_part = [&](int i, const Weights& w) {
    Eigen::Vector3d u = Eigen::Vector3d::Zero();
    if (i == 0) u += z_start.topRows<3>().transpose() * w.wl;
    if (i == n - 1) u += z_goal.topRows<3>().transpose() * w.wr;
    return u;
  };
  auto add_row = [&](int i, int k, int index, const Eigen::Vector3d& dir, double beta, double lambda0) {
    const long long id = key(i, k, RowKind::corridor, index);
    if (dc.index.count(id)) return;
    dc.index[id] = static_cast<int>(dc.rows.size());
    const Weights w = group_of(i, k, RowKind::corridor);
    DualRow r;
    r.segment = i;
    r.sample = k;
    r.index = index;
    r.direction = dir;
    r.beta = beta - dir.dot(fixed_part(i, w));  // fixed knots move to the bound's side
    r.warm = std::max(0.0, lambda0);
    r.group = w.group;
    dc.rows.push_back(r);
  };
  auto add_cone = [&](int i, int k, RowKind kind, double radius, const Eigen::Vector3d& y0) {
    const long long id = key(i, k, kind, 0);
    if (dc.index.count(id)) return;
    dc.index[id] = static_cast<int>(dc.cones.size());
    const Weights w = group_of(i, k, kind);
    DualCone c;
    c.segment = i;
    c.sample = k;
    c.kind = kind;
    c.radius = radius;
    c.fixed = fixed_part(i, w);
    c.warm = y0;
    c.group = w.group;
    dc.cones.push_back(c);
  };
  // Rows and balls of the trajectory through `knots`: in the first pass those within (near_c,
  // near_b) of their bound or with a positive ADMM multiplier; in the cutting-plane passes the
  // violated ones.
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
            add_row(i, k, static_cast<int>(r), nc.A.row(r).transpose(), nc.b_posed(r), lambda0);
        }
        if (k == 0 && i > 0) continue;  // v, a there are those at the last sample of segment i - 1
        auto ball = [&](RowKind kind, const Eigen::RowVector3d& x, const Eigen::RowVector3d& w, double rho, double radius) {
          const double s = x.norm();
          if (!(s > 0)) return;
          const bool active = first && w.dot(x) > 0;  // a positive ADMM multiplier along the trajectory
          if (active || s > (1.0 - near_b) * radius) add_cone(i, k, kind, radius, first ? Eigen::Vector3d(rho * w.transpose()) : Eigen::Vector3d::Zero());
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
  // stops at `loose`. Once that violates nothing, it is continued to `tol`, relative to its own
  // energy (the working set's optimum; the rebuilt trajectory's energy, the rounds' scale, can be
  // tens of times larger at an early refinement), and checked again: a loose interior iterate can
  // satisfy rows that the working set's optimum violates, and only a set whose optimum violates
  // nothing is closed (its bound the sampled problem's optimum, so none later can raise it).
  const double tol = st.stop.polish ? std::min(st.stop.refine_tolerance, kPolishTolerance) : st.stop.refine_tolerance;
  const double loose = st.stop.polish ? tol : std::max(tol, kRoundTolerance);
  const double scale = std::abs(rebuilt.energy);
  for (int round = 0; round < st.stop.refine_rounds; ++round) {
    const std::size_t size = dc.rows.size() + dc.cones.size();
    if (static_cast<int>(size) > st.stop.refine_max_rows) {
      dual_cache.reset();
      return false;
    }
    const bool last = round + 1 == st.stop.refine_rounds;
    bool converged = solve_knot_qp(dc, n, knots, st.stop.refine_iterations, last ? tol : loose, scale);
    collect(knots, false);
    if (dc.rows.size() + dc.cones.size() != size) continue;  // rows violated: the next round adds them
    Candidate qp;
    qp.knots = knots;
    evaluate_candidate(qp);
    const double optimum = std::isfinite(qp.energy) ? std::min(scale, std::abs(qp.energy)) : scale;
    if (loose > tol || optimum < scale) {
      converged = solve_knot_qp(dc, n, knots, st.stop.refine_iterations, tol, optimum, true);
      collect(knots, false);
      if (dc.rows.size() + dc.cones.size() != size) continue;
    }
    refine_closed = true;
    refine_exact = converged;
    break;
  }
  // Outputs: multipliers in the solver's layout, and the Lagrangian minimizer's knots.
  lam.corridor.resize(n);
  lam.velocity.resize(n);
  lam.acceleration.resize(n);
  for (int i = 0; i < n; ++i) {
    lam.corridor[i].setZero(K, data[i].wc.cols());
    lam.velocity[i].setZero(K, 3);
    lam.acceleration[i].setZero(K, 3);
  }
  primal.knots = knots;
  for (Eigen::Index r = 0; r < dc.lambda.size(); ++r) {
    const DualRow& row = dc.rows[static_cast<std::size_t>(r)];
    lam.corridor[row.segment](row.sample, row.index) += dc.lambda(r);
  }
  for (std::size_t c = 0; c < dc.cone_z.size(); ++c) {
    const DualCone& cone = dc.cones[c];
    auto& out = cone.kind == RowKind::velocity ? lam.velocity : lam.acceleration;
    out[cone.segment].row(cone.sample) += dc.cone_z[c].tail<3>().transpose();
  }
  ++info.refinements;
  return true;
}

}  // namespace atrs
