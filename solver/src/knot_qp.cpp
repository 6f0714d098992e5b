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

// The interior point's state over one solve and its steps.
class InteriorPoint {
 public:
  InteriorPoint(const KnotQp& qp, const KnotQpSettings& settings)
      : qp_(qp), st_(settings), n_(qp.n), m_(static_cast<int>(qp.rows.size())), nc_(static_cast<int>(qp.cones.size())),
        ng_(static_cast<int>(qp.groups.size())), degree_(m_ + nc_), gv_(ng_), s_(m_), lam_(m_), ax_(m_), beta_(m_),
        rp_(m_), ds_(m_), dl_(m_), dsa_(m_), dla_(m_), rc_(m_), cx_(nc_), y_rhs_(nc_),
        cs_(nc_), cz_(nc_), crz_(nc_), cds_(nc_), cdz_(nc_), cdsa_(nc_), cdza_(nc_), ct_(nc_), crc_(nc_), scal_(nc_),
        cone_value_(static_cast<std::size_t>(nc_)),
        rd_(n_ + 1), dx_(n_ + 1), tmp_(n_ + 1), q_(n_ + 1, Vec9::Zero()), newton_(n_), wll_(ng_), wrr_(ng_), wlr_(ng_), M_(ng_) {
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
      const double gap = residuals(x, info);
      if (gap <= st_.tolerance * st_.energy_scale && info.primal_residual <= st_.tolerance &&
          info.dual_residual <= st_.tolerance * std::max(1.0, st_.energy_scale)) {
        info.status = KnotQpStatus::solved;
        break;
      }
      if (farkas_certified()) {
        info.status = KnotQpStatus::infeasible;
        break;
      }
      const KnotQpStatus failed = newton_matrix();
      if (failed != KnotQpStatus::solved) {
        info.status = failed;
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
  // elementwise update, a 3- or 4-vector op, a group's gather, a cone's scaling or step, a knot's
  // 9 x 9 products, a knot's Newton blocks. A loop is handed to parallel_for only when it costs
  // kForkNs or more: a job costs ~0.25 us to start and join (spin_team.hpp), so a shorter
  // loop runs faster here (and the team itself runs alone the loops sharing has not paid for).
  static constexpr double kElement = 2, kSmall = 10, kGroup = 15, kCone = 30, kKnot = 60, kAssembly = 300;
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

  // min (or max: `largest`) of f(i) over [first, last) and `init` (f may write index i's own
  // entries): exact in any order, so the partition of a parallel run does not change it. Each chunk folds its part, then the chunks'
  // results meet under a lock (one per chunk).
  template <typename F>
  double fold(int first, int last, double init, bool largest, double ns_per_index, F&& f) const {
    std::mutex lock;
    double out = init;
    run(first, last, ns_per_index, [&](int b, int e) {
      double part = init;
      for (int i = b; i < e; ++i) part = largest ? std::max(part, f(i)) : std::min(part, f(i));
      std::lock_guard<std::mutex> guard(lock);
      out = largest ? std::max(out, part) : std::min(out, part);
    });
    return out;
  }

  // Large QPs factor the Newton matrix from both ends (BlockTridiagonal::factor_twisted): the
  // choice depends on the size only, so the result does not depend on the thread count.
  bool twisted() const { return knot_qp_parallel(qp_); }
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
  }

  // gv_[g] = u_g of v per group (V_i' wl + V_{i+1}' wr).
  void group_values(const std::vector<Vec9>& v) {
    run(0, ng_, kGroup, [&](int b, int e) {
      for (int g = b; g < e; ++g) {
        const KnotQpGroup& grp = qp_.groups[g];
        gv_[g].setZero();
        if (grp.segment >= 1) gv_[g].noalias() += knot(v[grp.segment]).transpose() * grp.wl;
        if (grp.segment + 1 <= n_ - 1) gv_[g].noalias() += knot(v[grp.segment + 1]).transpose() * grp.wr;
      }
    });
  }
  // out = A v for the rows, cu = U v for the cones. Group g: u_g = V_i' wl + V_{i+1}' wr, V_j
  // knot j's 3 x 3; row r of group g: a_r' v = d_r' u_g.
  void rows_times(const std::vector<Vec9>& v, Eigen::VectorXd& out, std::vector<Eigen::Vector3d>& cu) {
    group_values(v);
    run(0, m_, kElement, [&](int b, int e) {
      for (int r = b; r < e; ++r) out(r) = gv_[qp_.rows[r].group].dot(qp_.rows[r].direction);
    });
    for (int c = 0; c < nc_; ++c) cu[c] = gv_[qp_.cones[c].group];
  }
  // out = init(j) + A' w + U' y per knot j, then finish(j): V_i += wl (sum w_r d_r + y)',
  // V_{i+1} += wr (...)' per group, with w(r) the rows' and y(c) the cones' weights (each
  // computed once, in the group's loop).
  template <typename W, typename Y, typename Init, typename Finish>
  void add_At(W&& w, Y&& y, std::vector<Vec9>& out, Init&& init, Finish&& finish) {
    run(0, ng_, kGroup, [&](int b, int e) {
      for (int g = b; g < e; ++g) {
        Eigen::Vector3d acc = Eigen::Vector3d::Zero();
        for (int k = row_start_[g]; k < row_start_[g + 1]; ++k) acc += w(row_idx_[k]) * qp_.rows[row_idx_[k]].direction;
        for (int k = cone_start_[g]; k < cone_start_[g + 1]; ++k) acc += y(cone_idx_[k]);
        gv_[g] = acc;
      }
    });
    run(1, n_, kKnot, [&](int b, int e) {
      for (int j = b; j < e; ++j) {
        out[j] = init(j);
        for (int k = term_start_[j]; k < term_start_[j + 1]; ++k) {
          const int g = term_[k] / 2;
          const Eigen::Vector3d& wt = term_[k] % 2 ? qp_.groups[g].wr : qp_.groups[g].wl;
          knot(out[j]).noalias() += wt * gv_[g].transpose();
        }
        finish(j);
      }
    });
  }
  // Starting point: slacks at least a small positive value, multipliers warm (ADMM or last
  // refinement) and at least mu0 / s, so that the first complementarity is balanced. Resume: the
  // last solve's iterate for the rows and cones it had (a prefix), the cold start for the rest.
  void start(const std::vector<Vec9>& x, const KnotQpIterate& iterate) {
    const double mu0 = 1e-3 * std::max(st_.energy_scale, 1e-12) / std::max(degree_, 1);
    rows_times(x, ax_, cx_);
    const int m_old = st_.resume ? static_cast<int>(std::min(iterate.slack.size(), iterate.lambda.size())) : 0;
    const int nc_old = st_.resume ? static_cast<int>(std::min(iterate.cone_s.size(), iterate.cone_z.size())) : 0;
    for (int r = 0; r < m_; ++r) {
      if (r < m_old) {
        s_(r) = iterate.slack(r);
        lam_(r) = std::max(iterate.lambda(r), 1e-300);
        continue;
      }
      s_(r) = std::max(std::abs(qp_.rows[r].beta - ax_(r)), 1e-3);
      lam_(r) = std::max(r < iterate.lambda.size() ? iterate.lambda(r) : qp_.rows[r].warm, mu0 / s_(r));
    }
    for (int c = 0; c < nc_; ++c) {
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
  }

  // Residuals r_d = P (x - x0) + q, q = A' lambda + U' y, r_p = A x + s - beta (rows) and
  // G x + s - h (cones) into info; returns the complementarity gap.
  double residuals(const std::vector<Vec9>& x, KnotQpInfo& info) {
    for (int j = 1; j < n_; ++j) tmp_[j] = x[j] - qp_.x0[j];
    // q = A' lambda + U' y per knot, then r_d = P (x - x0) + q there.
    add_At([&](int r) { return lam_(r); }, [&](int c) { return Eigen::Vector3d(cz_[c].tail<3>()); }, q_,
           [](int) { return Vec9::Zero(); },
           [&](int j) {
             rd_[j].noalias() = qp_.P_diag[j] * tmp_[j];
             if (j + 1 < n_) rd_[j].noalias() += qp_.P_up[j] * tmp_[j + 1];
             if (j > 1) rd_[j].noalias() += qp_.P_up[j - 1].transpose() * tmp_[j - 1];
             rd_[j] += q_[j];
           });
    // The residuals with their maximum (folded per chunk: exact in any order); the gap's sums in
    // index order.
    double pinf = fold(0, m_, 0.0, true, kElement, [&](int r) {
      rp_(r) = ax_(r) + s_(r) - qp_.rows[r].beta;
      return std::abs(rp_(r));
    });
    pinf = std::max(pinf, fold(0, nc_, 0.0, true, kSmall, [&](int c) {
                      crz_[c](0) = cs_[c](0) - qp_.cones[c].radius;
                      crz_[c].tail<3>() = cx_[c] + qp_.cones[c].fixed + cs_[c].tail<3>();
                      return crz_[c].lpNorm<Eigen::Infinity>();
                    }));
    double gap = s_.dot(lam_);
    for (int c = 0; c < nc_; ++c) gap += cs_[c].dot(cz_[c]);
    double dinf = 0;
    for (int j = 1; j < n_; ++j) dinf = std::max(dinf, rd_[j].lpNorm<Eigen::Infinity>());
    info.gap = gap;
    info.primal_residual = pinf;
    info.dual_residual = dinf;
    return gap;
  }

  // The Farkas test of the header comment on the multipliers of the last residuals() (q_).
  bool farkas_certified() const {
    if (!(st_.infeasible_radius > 0) || degree_ == 0) return false;
    double c = -beta_.dot(lam_);
    for (int k = 0; k < nc_; ++k) c -= qp_.cones[k].radius * cz_[k](0) - qp_.cones[k].fixed.dot(cz_[k].tail<3>());
    if (!(c > 0)) return false;
    double qinf = 0;
    for (int j = 1; j < n_; ++j) qinf = std::max(qinf, q_[j].lpNorm<Eigen::Infinity>());
    return c > st_.infeasible_radius * (1.0 + x0_norm1_) * qinf;
  }

  // Newton matrix P + A' diag(lambda / s) A + U' W^-2_uu U, by groups: the rows of a group share
  // its weights, so its share is kron(sum_r w_r d_r d_r' (+ W^-2_uu for a ball), w w'). Factorized.
  KnotQpStatus newton_matrix() {
    std::atomic<bool> scaled{true};
    run(0, nc_, kCone, [&](int b, int e) {
      for (int c = b; c < e; ++c)
        if (!scal_[c].compute(cs_[c], cz_[c])) scaled = false;
    });
    if (!scaled) return KnotQpStatus::scaling_failed;
    run(0, ng_, kGroup, [&](int b, int e) {
      for (int g = b; g < e; ++g) {
        Mat33 M = Mat33::Zero();
        for (int k = row_start_[g]; k < row_start_[g + 1]; ++k) {
          const int r = row_idx_[k];
          const KnotQpRow& row = qp_.rows[r];
          M.noalias() += (lam_(r) / s_(r)) * row.direction * row.direction.transpose();
        }
        for (int k = cone_start_[g]; k < cone_start_[g + 1]; ++k) M += scal_[cone_idx_[k]].Winv2_uu();
        M_[g] = M;
      }
    });
    run(1, n_, kAssembly, [&](int b, int e) {
      for (int j = b; j < e; ++j) {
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
      }
    });
    const bool factored = twisted() ? newton_.factor_twisted(n_ / 2, both_halves()) : newton_.factor();
    return factored ? KnotQpStatus::solved : KnotQpStatus::factorization_failed;
  }

  // One Newton direction for the complementarity targets rc_of(r) (rows, r_c = S Lambda e -
  // target) and crc_of(c) (cones), kept in rc_ and crc_. Rows:
  //   ds = -r_p - A dx,  dl = S^{-1} (-r_c - Lambda ds).
  // Cones (lambda o (W dz + W^-1 ds) = r_c, scaled; t = lambda \ r_c):
  //   ds = -r_p - G dx,  dz = W^-2 (G dx + W t + r_p).
  // dx from N dx = -r_d + A' S^{-1} (r_c - Lambda r_p) - G' W^-2 (r_p + W t). Returns the largest
  // step in [0, 1] that keeps s + a ds, lambda + a dl and the cones' s and z in their cones (the
  // minimum over the rows' and cones' own steps, folded per chunk: exact in any order).
  template <typename Rc, typename Crc>
  double direction(Rc&& rc_of, Crc&& crc_of, Eigen::VectorXd& ds_out, Eigen::VectorXd& dl_out, std::vector<Vec4>& cds_out,
                   std::vector<Vec4>& cdz_out) {
    run(0, m_, kElement, [&](int b, int e) {
      for (int r = b; r < e; ++r) rc_(r) = rc_of(r);
    });
    // The right side, in dx_; each cone's target and right side in its group's loop.
    // W^-2 (r_p + W t) = W^-1 (W^-1 r_p + t): applied so, not through W (ill-conditioned near
    // the cone's boundary).
    add_At([&](int r) { return (rc_(r) - lam_(r) * rp_(r)) / s_(r); },
           [&](int c) {
             crc_[c] = crc_of(c);
             ct_[c] = soc_divide(scal_[c].lambda, crc_[c]);  // t
             y_rhs_[c] = -scal_[c].Winv(scal_[c].Winv(crz_[c]) + ct_[c]).tail<3>();
             return y_rhs_[c];
           },
           dx_, [&](int j) { return Vec9(-rd_[j]); }, [](int) {});
    if (twisted()) newton_.solve_twisted(dx_, both_halves());
    else newton_.solve(dx_);
    group_values(dx_);
    std::mutex lock;
    double step = 1.0;
    const auto meet = [&](double part) {
      std::lock_guard<std::mutex> guard(lock);
      step = std::min(step, part);
    };
    run(0, m_, kSmall, [&](int b, int e) {
      double part = 1.0;
      for (int r = b; r < e; ++r) {
        const double adx = gv_[qp_.rows[r].group].dot(qp_.rows[r].direction);
        ds_out(r) = -rp_(r) - adx;
        dl_out(r) = (-rc_(r) - lam_(r) * ds_out(r)) / s_(r);
        part = std::min(part, ds_out(r) < 0 ? -s_(r) / ds_out(r) : 1.0);
        part = std::min(part, dl_out(r) < 0 ? -lam_(r) / dl_out(r) : 1.0);
      }
      meet(part);
    });
    run(0, nc_, kCone, [&](int b, int e) {
      double part = 1.0;
      for (int c = b; c < e; ++c) {
        Vec4 gdx;
        gdx << 0.0, gv_[qp_.cones[c].group];
        cds_out[c] = -crz_[c] - gdx;
        cdz_out[c] = scal_[c].Winv(scal_[c].Winv(gdx + crz_[c]) + ct_[c]);
        part = std::min({part, soc_step(cs_[c], cds_out[c]), soc_step(cz_[c], cdz_out[c])});
      }
      meet(part);
    });
    return step;
  }

  // Mehrotra: the affine direction, the centring sigma from its gap, the corrected direction,
  // and the step to 0.99 of the boundary.
  void predictor_corrector_step(std::vector<Vec9>& x, double gap) {
    const double mu = degree_ ? gap / degree_ : 0.0;
    const double aa = direction([&](int r) { return s_(r) * lam_(r); },
                                [&](int c) -> Vec4 { return -soc_product(scal_[c].lambda, scal_[c].lambda); }, dsa_, dla_,
                                cdsa_, cdza_);
    double gap_aff = (s_ + aa * dsa_).dot(lam_ + aa * dla_);
    run(0, nc_, kSmall, [&](int b, int e) {
      for (int c = b; c < e; ++c) cone_value_[c] = (cs_[c] + aa * cdsa_[c]).dot(cz_[c] + aa * cdza_[c]);
    });
    for (int c = 0; c < nc_; ++c) gap_aff += cone_value_[c];
    const double sigma = std::pow(std::clamp(gap_aff / std::max(gap, 1e-300), 0.0, 1.0), 3);
    const double target = sigma * mu;
    const double step = direction([&](int r) { return s_(r) * lam_(r) + dsa_(r) * dla_(r) - target; },
                                  [&](int c) -> Vec4 {
                                    // Mehrotra's corrector in the scaled space: (W^-1 ds_a) o (W dz_a).
                                    Vec4 crc = -soc_product(scal_[c].lambda, scal_[c].lambda) -
                                               soc_product(scal_[c].Winv(cdsa_[c]), scal_[c].W(cdza_[c]));
                                    crc(0) += target;
                                    return crc;
                                  },
                                  ds_, dl_, cds_, cdz_);
    // The full Newton step where nothing limits it (no rows: x = x0 in one step).
    const double a = degree_ ? std::min(1.0, 0.99 * step) : 1.0;
    run(1, n_, kSmall, [&](int b, int e) {
      for (int j = b; j < e; ++j) x[j] += a * dx_[j];
    });
    // The new A x and U x, with the rows' and cones' own updates.
    group_values(x);
    run(0, m_, kSmall, [&](int b, int e) {
      for (int r = b; r < e; ++r) {
        s_(r) += a * ds_(r);
        lam_(r) += a * dl_(r);
        ax_(r) = gv_[qp_.rows[r].group].dot(qp_.rows[r].direction);
      }
    });
    run(0, nc_, kSmall, [&](int b, int e) {
      for (int c = b; c < e; ++c) {
        cs_[c] += a * cds_[c], cz_[c] += a * cdz_[c];
        cx_[c] = gv_[qp_.cones[c].group];
      }
    });
  }

  const KnotQp& qp_;
  const KnotQpSettings& st_;
  const int n_, m_, nc_, ng_, degree_;
  std::vector<Eigen::Vector3d> gv_;
  // Rows: slacks, multipliers, A x, bounds, residuals and the two directions.
  Eigen::VectorXd s_, lam_, ax_, beta_, rp_, ds_, dl_, dsa_, dla_, rc_;  // beta_: the rows' bounds
  // Cones: the same as 3-vectors (U x) and Q^4 elements, and their scalings.
  std::vector<Eigen::Vector3d> cx_, y_rhs_;
  std::vector<Vec4> cs_, cz_, crz_, cds_, cdz_, cdsa_, cdza_, ct_, crc_;  // ct: lambda \ r_c per cone
  std::vector<SocScaling> scal_;
  std::vector<double> cone_value_;  // per cone: its affine gap term, summed in index order
  // Knots: dual residual, direction (first its right side), x - x0; the Newton matrix and its group shares.
  std::vector<Vec9> rd_, dx_, tmp_, q_;  // q_: A' lambda + U' y (the Farkas test)
  double x0_norm1_ = 0;                        // ||x0||_1 over the interior knots
  BlockTridiagonal<9> newton_;
  std::vector<Mat33> wll_, wrr_, wlr_, M_;
  // index_by_group(): rows and cones of group g at [*_start_[g], *_start_[g + 1]) of *_idx_; the
  // terms of knot j at [term_start_[j], term_start_[j + 1]) of term_ (2 g + side).
  std::vector<int> row_start_, row_idx_, cone_start_, cone_idx_, term_start_, term_;
  bool parallel_ = false;
};

}  // namespace

KnotQpInfo solve_knot_qp(const KnotQp& qp, const KnotQpSettings& settings, std::vector<Vec9>& x, KnotQpIterate& iterate) {
  return InteriorPoint(qp, settings).solve(x, iterate);
}

}  // namespace atrs::detail
