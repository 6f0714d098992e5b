// The knot QP's interior point (math and stopping rule in knot_qp.hpp).
#include "knot_qp.hpp"

#include <algorithm>
#include <cmath>

namespace atrs::detail {

namespace {

using Vec4 = Eigen::Vector4d;
using Mat33 = Eigen::Matrix3d;

inline Eigen::Map<const Mat33> knot(const Vec9& v) { return Eigen::Map<const Mat33>(v.data()); }
inline Eigen::Map<Mat33> knot(Vec9& v) { return Eigen::Map<Mat33>(v.data()); }

// out += kron(M, a b'): block (p, q) of 3 x 3 is M(p, q) a b' (the column-major vec of a knot's
// Mat33 has the axes as the outer index). `lower`: only the blocks p >= q (a diagonal block of
// the Newton matrix, whose Cholesky reads its lower triangle only).
inline void add_kron(const Mat33& M, const Mat33& ab, Mat9& out, bool lower) {
  for (int q = 0; q < 3; ++q)
    for (int p = lower ? q : 0; p < 3; ++p) out.block<3, 3>(3 * p, 3 * q) += M(p, q) * ab;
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
// coneprog notes, section 4.3; tests/test_knot_qp.cpp checks the solution against Ipopt), applied as rank-one updates:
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

KnotQpInfo solve_knot_qp(const KnotQp& qp, const KnotQpSettings& settings, std::vector<Vec9>& x, KnotQpIterate& iterate) {
  const int n = qp.n;
  const int max_iterations = settings.max_iterations;
  const double tolerance = settings.tolerance, energy_scale = settings.energy_scale;
  KnotQpInfo info;
  const int m = static_cast<int>(qp.rows.size());
  const int nc = static_cast<int>(qp.cones.size());
  const int ng = static_cast<int>(qp.groups.size());
  const int degree = m + nc;
  std::vector<Eigen::Vector3d> gv(ng);
  // out = A v for the rows, cu = U v for the cones. Group g: u_g = V_i' wl + V_{i+1}' wr, V_j
  // knot j's 3 x 3; row r of group g: a_r' v = d_r' u_g.
  auto rows_times = [&](const std::vector<Vec9>& v, Eigen::VectorXd& out, std::vector<Eigen::Vector3d>& cu) {
    for (int g = 0; g < ng; ++g) {
      const KnotQpGroup& grp = qp.groups[g];
      gv[g].setZero();
      if (grp.segment >= 1) gv[g].noalias() += knot(v[grp.segment]).transpose() * grp.wl;
      if (grp.segment + 1 <= n - 1) gv[g].noalias() += knot(v[grp.segment + 1]).transpose() * grp.wr;
    }
    for (int r = 0; r < m; ++r) out(r) = gv[qp.rows[r].group].dot(qp.rows[r].direction);
    for (int c = 0; c < nc; ++c) cu[c] = gv[qp.cones[c].group];
  };
  // out += A' w + U' y: V_i += wl (sum w_r d_r + y)', V_{i+1} += wr (...)' per group.
  auto add_At = [&](const Eigen::VectorXd& w, const std::vector<Eigen::Vector3d>& y, std::vector<Vec9>& out) {
    std::fill(gv.begin(), gv.end(), Eigen::Vector3d::Zero());
    for (int r = 0; r < m; ++r) gv[qp.rows[r].group] += w(r) * qp.rows[r].direction;
    for (int c = 0; c < nc; ++c) gv[qp.cones[c].group] += y[c];
    for (int g = 0; g < ng; ++g) {
      const KnotQpGroup& grp = qp.groups[g];
      if (grp.segment >= 1) knot(out[grp.segment]).noalias() += grp.wl * gv[g].transpose();
      if (grp.segment + 1 <= n - 1) knot(out[grp.segment + 1]).noalias() += grp.wr * gv[g].transpose();
    }
  };
  auto P_times = [&](const std::vector<Vec9>& v, std::vector<Vec9>& out) {
    for (int j = 1; j < n; ++j) {
      out[j].noalias() = qp.P_diag[j] * v[j];
      if (j + 1 < n) out[j].noalias() += qp.P_up[j] * v[j + 1];
      if (j > 1) out[j].noalias() += qp.P_up[j - 1].transpose() * v[j - 1];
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
  // Resume: the last solve's iterate for the rows and cones it had (a prefix), the cold start
  // below for those added since.
  const int m_old = settings.resume ? static_cast<int>(std::min(iterate.slack.size(), iterate.lambda.size())) : 0;
  const int nc_old = settings.resume ? static_cast<int>(std::min(iterate.cone_s.size(), iterate.cone_z.size())) : 0;
  for (int r = 0; r < m; ++r) {
    if (r < m_old) {
      s(r) = iterate.slack(r);
      lam(r) = std::max(iterate.lambda(r), 1e-300);
      continue;
    }
    s(r) = std::max(std::abs(qp.rows[r].beta - ax(r)), 1e-3);
    lam(r) = std::max(r < iterate.lambda.size() ? iterate.lambda(r) : qp.rows[r].warm, mu0 / s(r));
  }
  for (int c = 0; c < nc; ++c) {
    if (c < nc_old) {
      cs[c] = iterate.cone_s[c];
      cz[c] = iterate.cone_z[c];
      continue;
    }
    const KnotQpCone& cone = qp.cones[c];
    const Eigen::Vector3d u = cx[c] + cone.fixed;
    const double nu = u.norm();
    cs[c] << nu + std::max(std::abs(cone.radius - nu), 1e-3), -u;
    Vec4 zc;
    if (c < static_cast<int>(iterate.cone_z.size())) zc = iterate.cone_z[c];
    else zc << cone.warm.norm(), cone.warm;
    zc(0) = std::max(zc(0), zc.tail<3>().norm() + mu0 / (cs[c](0) - nu));
    cz[c] = zc;
  }
  std::vector<Vec9> rd(n + 1), dx(n + 1), rhs(n + 1), tmp(n + 1);
  Eigen::VectorXd rp(m), ds(m), dl(m), dsa(m), dla(m), rc(m);
  BlockTridiagonal<9> Nm(n);
  // The groups' weight products, fixed over the iterations.
  std::vector<Mat33> wll(ng), wrr(ng), wlr(ng);
  for (int g = 0; g < ng; ++g) {
    const KnotQpGroup& grp = qp.groups[g];
    wll[g] = grp.wl * grp.wl.transpose();
    wrr[g] = grp.wr * grp.wr.transpose();
    wlr[g] = grp.wl * grp.wr.transpose();
  }
  std::vector<Mat33> M(ng);
  info.status = KnotQpStatus::max_iterations;
  for (int it = 0; it < max_iterations; ++it) {
    // Residuals: r_d = P (x - x0) + A' lambda + U' y, r_p = A x + s - beta (rows) and
    // G x + s - h (cones).
    for (int j = 1; j < n; ++j) tmp[j] = x[j] - qp.x0[j];
    P_times(tmp, rd);
    for (int c = 0; c < nc; ++c) ylam[c] = cz[c].tail<3>();
    add_At(lam, ylam, rd);
    double pinf = 0, gap = s.dot(lam);
    for (int r = 0; r < m; ++r) {
      rp(r) = ax(r) + s(r) - qp.rows[r].beta;
      pinf = std::max(pinf, std::abs(rp(r)));
    }
    for (int c = 0; c < nc; ++c) {
      crz[c](0) = cs[c](0) - qp.cones[c].radius;
      crz[c].tail<3>() = cx[c] + qp.cones[c].fixed + cs[c].tail<3>();
      pinf = std::max(pinf, crz[c].lpNorm<Eigen::Infinity>());
      gap += cs[c].dot(cz[c]);
    }
    const double mu = degree ? gap / degree : 0.0;
    double dinf = 0;
    for (int j = 1; j < n; ++j) dinf = std::max(dinf, rd[j].lpNorm<Eigen::Infinity>());
    info.gap = gap;
    info.primal_residual = pinf;
    info.dual_residual = dinf;
    if (gap <= tolerance * energy_scale && pinf <= tolerance && dinf <= tolerance * std::max(1.0, energy_scale)) {
      info.status = KnotQpStatus::solved;
      break;
    }
    // Newton matrix P + A' diag(lambda / s) A + U' W^-2_uu U, by groups: the rows of a group share
    // its weights, so its share is kron(sum_r w_r d_r d_r' (+ W^-2_uu for a ball), w w').
    bool scaled = true;
    for (int c = 0; c < nc && scaled; ++c) scaled = scal[c].compute(cs[c], cz[c]);
    if (!scaled) {
      info.status = KnotQpStatus::scaling_failed;
      break;
    }
    for (int j = 1; j < n; ++j) Nm.D[j] = qp.P_diag[j], Nm.E[j] = qp.P_up[j];
    std::fill(M.begin(), M.end(), Mat33::Zero());
    for (int r = 0; r < m; ++r) {
      const KnotQpRow& row = qp.rows[r];
      M[row.group].noalias() += (lam(r) / s(r)) * row.direction * row.direction.transpose();
    }
    for (int c = 0; c < nc; ++c) M[qp.cones[c].group] += scal[c].Winv2_uu();
    for (int g = 0; g < ng; ++g) {
      const KnotQpGroup& grp = qp.groups[g];
      const int i = grp.segment;
      const bool l = i >= 1, rr = i + 1 <= n - 1;
      if (l) add_kron(M[g], wll[g], Nm.D[i], true);
      if (rr) add_kron(M[g], wrr[g], Nm.D[i + 1], true);
      if (l && rr) add_kron(M[g], wlr[g], Nm.E[i], false);
    }
    if (!Nm.factor()) {
      info.status = KnotQpStatus::factorization_failed;
      break;
    }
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
    // The full Newton step where nothing limits it (no rows: x = x0 in one step).
    const double a = degree ? std::min(1.0, 0.99 * std::min(max_step(s, ds, cs, cds), max_step(lam, dl, cz, cdz))) : 1.0;
    for (int j = 1; j < n; ++j) x[j] += a * dx[j];
    s += a * ds;
    lam += a * dl;
    for (int c = 0; c < nc; ++c) cs[c] += a * cds[c], cz[c] += a * cdz[c];
    rows_times(x, ax, cx);
    ++info.iterations;
  }
  iterate.lambda = lam.cwiseMax(0.0);
  iterate.slack = s;
  iterate.cone_s = cs;
  iterate.cone_z = cz;
  return info;
}

}  // namespace atrs::detail
