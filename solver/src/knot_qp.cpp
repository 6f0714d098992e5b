// The knot QP's interior point (math and stopping rule in knot_qp.hpp).
#include "knot_qp.hpp"

#include <algorithm>
#include <atomic>
#include <cmath>
#include <mutex>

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

// The interior point's state over one solve and its steps. An iteration is 11 loops, each doing
// at once all the work that needs nothing outside its index (a range of groups with their rows
// and cones, or a knot), so that a parallel run meets few joins:
//   refresh():        per range of groups the step to the new iterate, r_p, the scalings and the
//                     groups' shares of q = A' lambda + U' z, of the Newton matrix and of the
//                     affine right side, with x - x0 per knot; then per knot q, r_d, the Newton
//                     blocks and the affine right side (and the gap's serial sums);
//   factor_newton():  the twisted factorization's two halves;
//   direction():      the solve's two parts (newton_solve(): each half's A dx, U dx, and for the
//                     corrector its right side, inside them), then the rows' and cones' steps;
//   corrector_side(): the corrected targets per row and cone.
class InteriorPoint {
 public:
  InteriorPoint(const KnotQp& qp, const KnotQpSettings& settings)
      : qp_(qp), st_(settings), n_(qp.n), m_(static_cast<int>(qp.rows.size())), nc_(static_cast<int>(qp.cones.size())),
        ng_(static_cast<int>(qp.groups.size())), degree_(m_ + nc_), gv_(ng_), gq_(ng_), ga_(ng_), s_(m_), lam_(m_),
        ax_(m_), beta_(m_), rp_(m_), ds_(m_), dl_(m_), dsa_(m_), dla_(m_), rc_(m_), w_(m_), cx_(nc_), y_rhs_(nc_), cs_(nc_),
        cz_(nc_), crz_(nc_), cds_(nc_), cdz_(nc_), cdsa_(nc_), cdza_(nc_), ct_(nc_), crc_(nc_), scal_(nc_),
        cone_value_(static_cast<std::size_t>(nc_)), rd_(n_ + 1), dx_(n_ + 1), tmp_(n_ + 1), q_(n_ + 1, Vec9::Zero()),
        newton_(n_), wll_(ng_), wrr_(ng_), wlr_(ng_), M_(ng_) {
    parallel_ = static_cast<bool>(st_.parallel_for) && knot_qp_parallel(qp);
    for (int j = 1; j < n_; ++j) x0_norm1_ += qp.x0[j].lpNorm<1>();
    for (int r = 0; r < m_; ++r) beta_(r) = qp.rows[r].beta;
    // The groups' weight products, fixed over the iterations.
    run(0, ng_, kGroup, [&](int b, int e) {
      for (int g = b; g < e; ++g) {
        const KnotQpGroup& grp = qp.groups[g];
        wll_[g] = grp.wl * grp.wl.transpose();
        wrr_[g] = grp.wr * grp.wr.transpose();
        wlr_[g] = grp.wl * grp.wr.transpose();
      }
    });
    index_by_group();
  }

  KnotQpInfo solve(std::vector<Vec9>& x, KnotQpIterate& iterate) {
    KnotQpInfo info;
    start(x, iterate);
    info.status = KnotQpStatus::max_iterations;
    for (int it = 0; it < st_.max_iterations; ++it) {
      const double gap = residuals(info);
      if (gap <= st_.tolerance * st_.energy_scale && info.primal_residual <= st_.tolerance &&
          info.dual_residual <= st_.tolerance * std::max(1.0, st_.energy_scale)) {
        info.status = KnotQpStatus::solved;
        break;
      }
      if (farkas_certified()) {
        info.status = KnotQpStatus::infeasible;
        break;
      }
      if (!scaled_) {
        info.status = KnotQpStatus::scaling_failed;
        break;
      }
      if (!factor_newton()) {
        info.status = KnotQpStatus::factorization_failed;
        break;
      }
      predictor_corrector_step(x, gap);
      ++info.iterations;
    }
    iterate.lambda = lam_.cwiseMax(0.0);
    iterate.slack = s_;
    iterate.cone_s = cs_;
    iterate.cone_z = cz_;
    return info;
  }

 private:
  // A loop's rough cost per index in ns (one core of the machine in docs/BENCHMARKS.md): an
  // elementwise update, a row's step or target, a group's gather, a cone's, a group's refresh
  // (with ~5 rows and a cone), a knot's right side, a knot's refresh (9 x 9 products and Newton
  // blocks). A loop is handed to parallel_for only when it costs kForkNs or more: a job costs
  // ~0.25 us to start and join (spin_team.hpp), so a shorter loop runs faster here (and the team
  // itself runs alone the loops sharing has not paid for).
  static constexpr double kElement = 2, kRow = 10, kGroup = 15, kCone = 100, kGroupRefresh = 170, kKnotSide = 60, kKnotRefresh = 450;
  static constexpr double kForkNs = 1500;
  // body(begin, end) over [first, last), about ns_per_index each: on the settings' parallel_for
  // for a large QP (knot_qp_parallel) and a long enough loop, else here. Every loop handed to it
  // writes only the entries of its own indices.
  template <typename F>
  void run(int first, int last, double ns_per_index, F&& body) const {
    if (last <= first) return;
    if (!parallel_ || (last - first) * ns_per_index < kForkNs) {
      body(first, last);
      return;
    }
    st_.parallel_for(last - first, [&](int b, int e) { body(first + b, first + e); });
  }
  // Two independent loops as one job: a(b, e) over [0, na) and k(b, e) over [first, last), one
  // index space (a's first).
  template <typename A, typename K>
  void run_two(int na, double ns_a, A&& a, int first, int last, double ns_k, K&& k) const {
    const int nk = std::max(last - first, 0);
    if (na + nk == 0) return;
    run(0, na + nk, (na * ns_a + nk * ns_k) / (na + nk), [&](int b, int e) {
      if (b < na) a(b, std::min(e, na));
      if (e > na) k(first + std::max(b, na) - na, first + e - na);
    });
  }
  // A loop over the rows and one over the cones as one job.
  template <typename R, typename C>
  void run_rows_cones(double ns_row, R&& rows, double ns_cone, C&& cones) const {
    run_two(m_, ns_row, rows, 0, nc_, ns_cone, cones);
  }
  // The largest (smallest: `meet_min`) of the parts each chunk of a parallel loop found: exact in
  // any order, so the partition does not change it.
  struct Meet {
    std::mutex lock;
    void max(double& out, double part) {
      std::lock_guard<std::mutex> guard(lock);
      out = std::max(out, part);
    }
    void min(double& out, double part) {
      std::lock_guard<std::mutex> guard(lock);
      out = std::min(out, part);
    }
  };

  // Large QPs factor the Newton matrix from both ends (BlockTridiagonal::factor_twisted): the
  // choice depends on the size only, so the result does not depend on the thread count.
  bool twisted() const { return knot_qp_twisted(qp_); }
  // Runs the two halves of a twisted factorization or solve, at once on the settings' parallel_for.
  auto both_halves() const {
    return [this](const auto& top, const auto& bottom) {
      if (!parallel_) {
        top();
        bottom();
        return;
      }
      st_.parallel_for(2, [&](int b, int e) {
        for (int k = b; k < e; ++k) k == 0 ? top() : bottom();
      });
    };
  }
  // Factorizes the Newton matrix refresh() assembled; false if it is not positive definite.
  bool factor_newton() { return twisted() ? newton_.factor_twisted(n_ / 2, both_halves()) : newton_.factor(); }

  // Rows and cones by group, and each knot's group terms (the group's left weights if it acts on
  // the knot as its segment's start, else its right ones), all in increasing index: the order of
  // the serial sums, so that every sum is the same whatever the partition.
  void index_by_group() {
    auto bucket = [](int buckets, int items, auto key, std::vector<int>& start, std::vector<int>& idx) {
      start.assign(static_cast<size_t>(buckets + 1), 0);
      for (int i = 0; i < items; ++i) ++start[static_cast<size_t>(key(i)) + 1];
      for (int b = 0; b < buckets; ++b) start[b + 1] += start[b];
      idx.resize(static_cast<size_t>(items));
      std::vector<int> at(start.begin(), start.end() - 1);
      for (int i = 0; i < items; ++i) idx[static_cast<size_t>(at[static_cast<size_t>(key(i))]++)] = i;
    };
    bucket(ng_, m_, [&](int r) { return qp_.rows[r].group; }, row_start_, row_idx_);
    bucket(ng_, nc_, [&](int c) { return qp_.cones[c].group; }, cone_start_, cone_idx_);
    // Term t = 2 g + side (0: the knot is the group's segment, weights wl; 1: the next one, wr).
    std::vector<int> terms;
    for (int g = 0; g < ng_; ++g) {
      const int i = qp_.groups[g].segment;
      if (i >= 1) terms.push_back(2 * g);
      if (i + 1 <= n_ - 1) terms.push_back(2 * g + 1);
    }
    std::vector<int> order;
    bucket(n_ + 1, static_cast<int>(terms.size()),
           [&](int k) { return qp_.groups[terms[static_cast<size_t>(k)] / 2].segment + terms[static_cast<size_t>(k)] % 2; },
           term_start_, order);
    term_.resize(order.size());
    for (size_t k = 0; k < order.size(); ++k) term_[k] = terms[static_cast<size_t>(order[k])];
    // The twisted solve's halves (newton_solve()): groups on knots <= m (segment < m) and >= m.
    if (twisted())
      for (int g = 0; g < ng_; ++g) half_groups_[qp_.groups[g].segment < n_ / 2 ? 0 : 1].push_back(g);
  }

  // u_g of v for group g (V_i' wl + V_{i+1}' wr).
  Eigen::Vector3d group_value(const std::vector<Vec9>& v, int g) const {
    const KnotQpGroup& grp = qp_.groups[g];
    Eigen::Vector3d u = Eigen::Vector3d::Zero();
    if (grp.segment >= 1) u.noalias() += knot(v[grp.segment]).transpose() * grp.wl;
    if (grp.segment + 1 <= n_ - 1) u.noalias() += knot(v[grp.segment + 1]).transpose() * grp.wr;
    return u;
  }
  // out[j] += the sum over knot j's group terms of (weights) gs[g]' (A' w + U' y with gs the
  // groups' sums of w_r d_r + y_c).
  void add_terms(int j, const std::vector<Eigen::Vector3d>& gs, Vec9& out) const {
    for (int k = term_start_[j]; k < term_start_[j + 1]; ++k) {
      const int g = term_[k] / 2;
      const Eigen::Vector3d& wt = term_[k] % 2 ? qp_.groups[g].wr : qp_.groups[g].wl;
      knot(out).noalias() += wt * gs[g].transpose();
    }
  }

  // Starting point: slacks at least a small positive value, multipliers warm (ADMM or last
  // refinement) and at least mu0 / s, so that the first complementarity is balanced. Resume: the
  // last solve's iterate for the rows and cones it had (a prefix), the cold start for the rest.
  void start(std::vector<Vec9>& x, const KnotQpIterate& iterate) {
    const double mu0 = 1e-3 * std::max(st_.energy_scale, 1e-12) / std::max(degree_, 1);
    run(0, ng_, kGroup, [&](int b, int e) {
      for (int g = b; g < e; ++g) gv_[g] = group_value(x, g);
    });
    const int m_old = st_.resume ? static_cast<int>(std::min(iterate.slack.size(), iterate.lambda.size())) : 0;
    const int nc_old = st_.resume ? static_cast<int>(std::min(iterate.cone_s.size(), iterate.cone_z.size())) : 0;
    for (int r = 0; r < m_; ++r) {
      ax_(r) = gv_[qp_.rows[r].group].dot(qp_.rows[r].direction);
      if (r < m_old) {
        s_(r) = iterate.slack(r);
        lam_(r) = std::max(iterate.lambda(r), 1e-300);
        continue;
      }
      s_(r) = std::max(std::abs(qp_.rows[r].beta - ax_(r)), 1e-3);
      lam_(r) = std::max(r < iterate.lambda.size() ? iterate.lambda(r) : qp_.rows[r].warm, mu0 / s_(r));
    }
    for (int c = 0; c < nc_; ++c) {
      cx_[c] = gv_[qp_.cones[c].group];
      if (c < nc_old) {
        cs_[c] = iterate.cone_s[c];
        cz_[c] = iterate.cone_z[c];
        continue;
      }
      const KnotQpCone& cone = qp_.cones[c];
      const Eigen::Vector3d u = cx_[c] + cone.fixed;
      const double nu = u.norm();
      cs_[c] << nu + std::max(std::abs(cone.radius - nu), 1e-3), -u;
      Vec4 zc;
      if (c < static_cast<int>(iterate.cone_z.size())) zc = iterate.cone_z[c];
      else zc << cone.warm.norm(), cone.warm;
      zc(0) = std::max(zc(0), zc.tail<3>().norm() + mu0 / (cs_[c](0) - nu));
      cz_[c] = zc;
    }
    xn_ = x;  // the fixed ends, for refresh()'s swap
    refresh(x, 0.0, false);
  }

  // The iterate after a step of a along (dx_, ds_, dl_, cds_, cdz_) (`step`; else x as it is),
  // and at it: A x and U x; r_p = A x + s - beta (rows) and G x + s - h (cones) with their
  // maximum; the cones' scalings; q = A' lambda + U' z and r_d = P (x - x0) + q with the maxima
  // of both; the Newton matrix P + A' diag(lambda / s) A + U' W^-2_uu U (by groups: the rows of a
  // group share its weights, so its share is kron(sum_r w_r d_r d_r' (+ W^-2_uu for a ball),
  // w w')); and the affine direction's right side in dx_ (direction()).
  void refresh(std::vector<Vec9>& x, double a, bool step) {
    Meet meet;
    double pinf = 0;
    std::atomic<bool> scaled{true};
    // One loop: per range of groups, their u_g, their rows' and cones' updates and their sums
    // (each group's rows and cones are its own); per knot, the next iterate and x - x0.
    run_two(
        ng_, kGroupRefresh,
        [&](int g0, int g1) {
          if (step) refresh_values(x, a, g0, g1);
          double part = refresh_rows(a, step, row_start_[g0], row_start_[g1]);
          part = std::max(part, refresh_cones(a, step, cone_start_[g0], cone_start_[g1], scaled));
          meet.max(pinf, part);
          refresh_sums(g0, g1);
        },
        1, n_, kElement,
        [&](int b, int e) {
          for (int j = b; j < e; ++j) {
            if (step) xn_[j] = x[j] + a * dx_[j];
            tmp_[j] = (step ? xn_[j] : x[j]) - qp_.x0[j];
          }
        });
    if (step) x.swap(xn_);
    // The knots' loop, with one more index: the gap's and the Farkas test's sums, in index order
    // (serial sums, run by whichever thread takes that index).
    double dinf = 0, qinf = 0;
    run_two(
        n_ - 1, kKnotRefresh, [&](int b, int e) { refresh_knots(1 + b, 1 + e, meet, dinf, qinf); }, 0, 1,
        kElement * (2 * m_ + 8 * nc_), [&](int, int) {
          gap_ = s_.dot(lam_);
          for (int c = 0; c < nc_; ++c) gap_ += cs_[c].dot(cz_[c]);
          farkas_c_ = -beta_.dot(lam_);
          for (int k = 0; k < nc_; ++k) farkas_c_ -= qp_.cones[k].radius * cz_[k](0) - qp_.cones[k].fixed.dot(cz_[k].tail<3>());
        });
    pinf_ = pinf, dinf_ = dinf, qinf_ = qinf;
    scaled_ = scaled;
  }
  // refresh()'s parts. u_g of groups [g0, g1) at the knots' new values x + a dx (computed as the
  // knots' loop computes them).
  void refresh_values(const std::vector<Vec9>& x, double a, int g0, int g1) {
    for (int g = g0; g < g1; ++g) {
      const KnotQpGroup& grp = qp_.groups[g];
      gv_[g].setZero();
      if (grp.segment >= 1) {
        const Vec9 xi = x[grp.segment] + a * dx_[grp.segment];
        gv_[g].noalias() += knot(xi).transpose() * grp.wl;
      }
      if (grp.segment + 1 <= n_ - 1) {
        const Vec9 xi = x[grp.segment + 1] + a * dx_[grp.segment + 1];
        gv_[g].noalias() += knot(xi).transpose() * grp.wr;
      }
    }
  }
  // The rows row_idx_[k0..k1): the step (`step`), r_p, the affine target and the right side's
  // weight; returns max |r_p|.
  double refresh_rows(double a, bool step, int k0, int k1) {
    double part = 0;
    for (int k = k0; k < k1; ++k) {
      const int r = row_idx_[k];
      const KnotQpRow& row = qp_.rows[r];
      if (step) {
        s_(r) += a * ds_(r);
        lam_(r) += a * dl_(r);
        ax_(r) = gv_[row.group].dot(row.direction);
      }
      rp_(r) = ax_(r) + s_(r) - row.beta;
      part = std::max(part, std::abs(rp_(r)));
      rc_(r) = s_(r) * lam_(r);  // the affine target
      w_(r) = (rc_(r) - lam_(r) * rp_(r)) / s_(r);
    }
    return part;
  }
  // The cones cone_idx_[k0..k1): the step, the residual, the scaling (`scaled` false where it
  // fails), the affine target and right side; returns the residual's largest entry.
  double refresh_cones(double a, bool step, int k0, int k1, std::atomic<bool>& scaled) {
    double part = 0;
    for (int k = k0; k < k1; ++k) {
      const int c = cone_idx_[k];
      const KnotQpCone& cone = qp_.cones[c];
      if (step) {
        cs_[c] += a * cds_[c], cz_[c] += a * cdz_[c];
        cx_[c] = gv_[cone.group];
      }
      crz_[c](0) = cs_[c](0) - cone.radius;
      crz_[c].tail<3>() = cx_[c] + cone.fixed + cs_[c].tail<3>();
      part = std::max(part, crz_[c].lpNorm<Eigen::Infinity>());
      if (!scal_[c].compute(cs_[c], cz_[c])) scaled = false;
      crc_[c] = -soc_product(scal_[c].lambda, scal_[c].lambda);  // the affine target
      cone_side(c);
    }
    return part;
  }
  // Groups [g0, g1): their shares of q, of the Newton matrix and of the right side.
  void refresh_sums(int g0, int g1) {
    for (int g = g0; g < g1; ++g) {
      Eigen::Vector3d q = Eigen::Vector3d::Zero(), side = Eigen::Vector3d::Zero();
      Mat33 M = Mat33::Zero();
      for (int k = row_start_[g]; k < row_start_[g + 1]; ++k) {
        const int r = row_idx_[k];
        const Eigen::Vector3d& d = qp_.rows[r].direction;
        q += lam_(r) * d;
        M.noalias() += (lam_(r) / s_(r)) * d * d.transpose();
        side += w_(r) * d;
      }
      for (int k = cone_start_[g]; k < cone_start_[g + 1]; ++k) {
        const int c = cone_idx_[k];
        q += Eigen::Vector3d(cz_[c].tail<3>());
        M += scal_[c].Winv2_uu();
        side += y_rhs_[c];
      }
      gq_[g] = q;
      M_[g] = M;
      ga_[g] = side;
    }
  }
  // refresh()'s work on knots [b, e): q = A' lambda + U' z, r_d = P (x - x0) + q with their
  // maxima, the Newton blocks and the affine right side.
  void refresh_knots(int b, int e, Meet& meet, double& dinf, double& qinf) {
    double dpart = 0, qpart = 0;
    for (int j = b; j < e; ++j) {
      q_[j].setZero();
      add_terms(j, gq_, q_[j]);
      rd_[j].noalias() = qp_.P_diag[j] * tmp_[j];
      if (j + 1 < n_) rd_[j].noalias() += qp_.P_up[j] * tmp_[j + 1];
      if (j > 1) rd_[j].noalias() += qp_.P_up[j - 1].transpose() * tmp_[j - 1];
      rd_[j] += q_[j];
      dpart = std::max(dpart, rd_[j].lpNorm<Eigen::Infinity>());
      qpart = std::max(qpart, q_[j].lpNorm<Eigen::Infinity>());
      newton_.D[j] = qp_.P_diag[j], newton_.E[j] = qp_.P_up[j];
      for (int k = term_start_[j]; k < term_start_[j + 1]; ++k) {
        const int g = term_[k] / 2;
        if (term_[k] % 2) {
          add_kron(M_[g], wrr_[g], newton_.D[j], true);
          continue;
        }
        add_kron(M_[g], wll_[g], newton_.D[j], true);
        if (j + 1 <= n_ - 1) add_kron(M_[g], wlr_[g], newton_.E[j], false);
      }
      dx_[j] = -rd_[j];
      add_terms(j, ga_, dx_[j]);
    }
    meet.max(dinf, dpart);
    meet.max(qinf, qpart);
  }

  // The complementarity gap and the residuals of the last refresh().
  double residuals(KnotQpInfo& info) const {
    info.gap = gap_;
    info.primal_residual = pinf_;
    info.dual_residual = dinf_;
    return gap_;
  }

  // The Farkas test of the header comment on the multipliers of the last refresh() (q_).
  bool farkas_certified() const {
    if (!(st_.infeasible_radius > 0) || degree_ == 0) return false;
    const double c = farkas_c_;
    if (!(c > 0)) return false;
    return c > st_.infeasible_radius * (1.0 + x0_norm1_) * qinf_;
  }

  // A Newton direction for the complementarity targets r_c = S Lambda e - target (rows, in rc_)
  // and crc_ (cones), whose right side is in dx_:
  //   N dx = -r_d + A' S^{-1} (r_c - Lambda r_p) - G' W^-2 (r_p + W t)
  // (cone_side(), corrector_side()). Rows:  ds = -r_p - A dx,  dl = S^{-1} (-r_c - Lambda ds).
  // Cones (lambda o (W dz + W^-1 ds) = r_c, scaled; t = lambda \ r_c):
  //   ds = -r_p - G dx,  dz = W^-2 (G dx + W t + r_p).
  // Returns the largest step in [0, 1] that keeps s + a ds, lambda + a dl and the cones' s and z
  // in their cones (the minimum over the rows' and cones' own steps, exact in any order).
  double direction(bool corrector, Eigen::VectorXd& ds_out, Eigen::VectorXd& dl_out, std::vector<Vec4>& cds_out,
                   std::vector<Vec4>& cdz_out) {
    newton_solve(corrector);
    Meet meet;
    double step = 1.0;
    run_rows_cones(
        kRow,
        [&](int b, int e) {
          double part = 1.0;
          for (int r = b; r < e; ++r) {
            const double adx = gv_[qp_.rows[r].group].dot(qp_.rows[r].direction);
            ds_out(r) = -rp_(r) - adx;
            dl_out(r) = (-rc_(r) - lam_(r) * ds_out(r)) / s_(r);
            part = std::min(part, ds_out(r) < 0 ? -s_(r) / ds_out(r) : 1.0);
            part = std::min(part, dl_out(r) < 0 ? -lam_(r) / dl_out(r) : 1.0);
          }
          meet.min(step, part);
        },
        kCone,
        [&](int b, int e) {
          double part = 1.0;
          for (int c = b; c < e; ++c) {
            Vec4 gdx;
            gdx << 0.0, gv_[qp_.cones[c].group];
            cds_out[c] = -crz_[c] - gdx;
            cdz_out[c] = scal_[c].Winv(scal_[c].Winv(gdx + crz_[c]) + ct_[c]);
            part = std::min({part, soc_step(cs_[c], cds_out[c]), soc_step(cz_[c], cdz_out[c])});
          }
          meet.min(step, part);
        });
    return step;
  }
  // Cone c's t = lambda \ r_c and its share of the right side, -(W^-2 (r_p + W t))_u: applied as
  // W^-1 (W^-1 r_p + t), not through W (ill-conditioned near the cone's boundary).
  void cone_side(int c) {
    ct_[c] = soc_divide(scal_[c].lambda, crc_[c]);
    y_rhs_[c] = -scal_[c].Winv(scal_[c].Winv(crz_[c]) + ct_[c]).tail<3>();
  }
  // The corrected direction's targets (Mehrotra's, centred at `target`) and right side, in dx_.
  void corrector_side(double target) {
    run_rows_cones(
        kRow,
        [&](int b, int e) {
          for (int r = b; r < e; ++r) {
            rc_(r) = s_(r) * lam_(r) + dsa_(r) * dla_(r) - target;
            w_(r) = (rc_(r) - lam_(r) * rp_(r)) / s_(r);
          }
        },
        kCone,
        [&](int b, int e) {
          for (int c = b; c < e; ++c) {
            // Mehrotra's corrector in the scaled space: (W^-1 ds_a) o (W dz_a).
            crc_[c] = -soc_product(scal_[c].lambda, scal_[c].lambda) -
                      soc_product(scal_[c].Winv(cdsa_[c]), scal_[c].W(cdza_[c]));
            crc_[c](0) += target;
            cone_side(c);
          }
        });
  }
  // Solves N dx = (the right side) into dx_, then gv_ = U dx per group. The affine direction's
  // right side is in dx_ (refresh()); the corrector's (`corrector`) is formed here from w_ and
  // y_rhs_ (corrector_side()), per group, then per knot. On a twisted factorization each half
  // does its own groups and knots inside the solve's two parallel parts (groups on knots 1..m
  // and on m..n-1, knot m in the middle), so they take no loops of their own.
  void newton_solve(bool corrector) {
    const auto group_side = [&](int g) {
      Eigen::Vector3d side = Eigen::Vector3d::Zero();
      for (int k = row_start_[g]; k < row_start_[g + 1]; ++k) side += w_(row_idx_[k]) * qp_.rows[row_idx_[k]].direction;
      for (int k = cone_start_[g]; k < cone_start_[g + 1]; ++k) side += y_rhs_[cone_idx_[k]];
      ga_[g] = side;
    };
    const auto knot_side = [&](int j) {
      dx_[j] = -rd_[j];
      add_terms(j, ga_, dx_[j]);
    };
    if (!twisted()) {
      if (corrector) {
        run(0, ng_, kGroup, [&](int b, int e) {
          for (int g = b; g < e; ++g) group_side(g);
        });
        run(1, n_, kKnotSide, [&](int b, int e) {
          for (int j = b; j < e; ++j) knot_side(j);
        });
      }
      newton_.solve(dx_);
      run(0, ng_, kGroup, [&](int b, int e) {
        for (int g = b; g < e; ++g) gv_[g] = group_value(dx_, g);
      });
      return;
    }
    const int m = newton_.meeting();
    newton_.solve_twisted(
        dx_, both_halves(),
        [&](int h) {
          if (!corrector) return;
          for (const int g : half_groups_[h]) group_side(g);
          for (int j = h ? m + 1 : 1; j < (h ? n_ : m); ++j) knot_side(j);
        },
        [&] {
          if (corrector) knot_side(m);
        },
        [&](int h) {
          for (const int g : half_groups_[h]) gv_[g] = group_value(dx_, g);
        });
  }

  // Mehrotra: the affine direction, the centring sigma from its gap, the corrected direction,
  // and the step to 0.99 of the boundary.
  void predictor_corrector_step(std::vector<Vec9>& x, double gap) {
    const double mu = degree_ ? gap / degree_ : 0.0;
    const double aa = direction(false, dsa_, dla_, cdsa_, cdza_);
    double gap_aff = (s_ + aa * dsa_).dot(lam_ + aa * dla_);
    run(0, nc_, kElement * 5, [&](int b, int e) {
      for (int c = b; c < e; ++c) cone_value_[c] = (cs_[c] + aa * cdsa_[c]).dot(cz_[c] + aa * cdza_[c]);
    });
    for (int c = 0; c < nc_; ++c) gap_aff += cone_value_[c];
    const double sigma = std::pow(std::clamp(gap_aff / std::max(gap, 1e-300), 0.0, 1.0), 3);
    corrector_side(sigma * mu);
    const double step = direction(true, ds_, dl_, cds_, cdz_);
    // The full Newton step where nothing limits it (no rows: x = x0 in one step).
    const double a = degree_ ? std::min(1.0, 0.99 * step) : 1.0;
    refresh(x, a, true);
  }

  const KnotQp& qp_;
  const KnotQpSettings& st_;
  const int n_, m_, nc_, ng_, degree_;
  // Groups: u_g of the iterate (start(), refresh()) or of the direction (newton_solve()), and
  // the groups' shares of q and of the right side.
  std::vector<Eigen::Vector3d> gv_, gq_, ga_;
  // Rows: slacks, multipliers, A x, bounds, residuals, the two directions and the targets.
  Eigen::VectorXd s_, lam_, ax_, beta_, rp_, ds_, dl_, dsa_, dla_, rc_, w_;  // beta_: the rows' bounds; w_: the right side's weights
  // Cones: the same as 3-vectors (U x) and Q^4 elements, and their scalings.
  std::vector<Eigen::Vector3d> cx_, y_rhs_;
  std::vector<Vec4> cs_, cz_, crz_, cds_, cdz_, cdsa_, cdza_, ct_, crc_;  // ct: lambda \ r_c per cone
  std::vector<SocScaling> scal_;
  std::vector<double> cone_value_;  // per cone: its affine gap term, summed in index order
  // Knots: dual residual, direction (first its right side), x - x0, q = A' lambda + U' z, the
  // next iterate (refresh()); the Newton matrix and its group shares.
  std::vector<Vec9> rd_, dx_, tmp_, q_, xn_;
  double x0_norm1_ = 0;  // ||x0||_1 over the interior knots
  double pinf_ = 0, dinf_ = 0, qinf_ = 0;  // refresh(): max |r_p|, max |r_d|, max |q|
  double gap_ = 0, farkas_c_ = 0;          // refresh(): the gap s' lambda + s_c' z_c, and the Farkas test's c
  bool scaled_ = true;                      // refresh(): every cone's scaling was computed
  BlockTridiagonal<9> newton_;
  std::vector<Mat33> wll_, wrr_, wlr_, M_;
  // index_by_group(): rows and cones of group g at [*_start_[g], *_start_[g + 1]) of *_idx_; the
  // terms of knot j at [term_start_[j], term_start_[j + 1]) of term_ (2 g + side).
  std::vector<int> row_start_, row_idx_, cone_start_, cone_idx_, term_start_, term_;
  std::vector<int> half_groups_[2];  // the groups of the twisted solve's top and bottom half
  bool parallel_ = false;
};

}  // namespace

KnotQpInfo solve_knot_qp(const KnotQp& qp, const KnotQpSettings& settings, std::vector<Vec9>& x, KnotQpIterate& iterate) {
  return InteriorPoint(qp, settings).solve(x, iterate);
}

}  // namespace atrs::detail
