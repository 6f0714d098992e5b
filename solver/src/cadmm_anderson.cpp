// Anderson acceleration (type II, safeguarded) of the ADMM iteration (cadmm.hpp, "Anderson").
//
// The ADMM state x = (z~, u, s, w) of all segments is a fixed point of the map F of one plain
// iteration. With the last m differences dX = [x_{j+1} - x_j], dG = [g_{j+1} - g_j] of the
// residual g = F(x) - x, the next base point is
//   x+ = F(x) - (dX + dG) gamma,  gamma = argmin ||g - dG gamma||^2 (+ a tiny ridge),
// the type-II step of Walker & Ni (2011) as used by SCS 3 (Zhang, O'Donoghue & Boyd 2020). It is
// applied at the start of the next iteration, so every check, metric, split and certificate sees
// a plain ADMM iterate F(x) (whose constraint duals are dual feasible by construction). Safeguard:
// if the residual at a mixed base point exceeds anderson_safeguard times the residual at the last
// base point, the mixed point is dropped, the state goes back to the plain F of the last base
// point and the memory is cleared. Reductions run per segment in parallel and are summed in
// segment order, so the result does not depend on the thread count.
#include "cadmm_impl.hpp"

namespace atrs {

// The state blocks of segment i, in one fixed order: f(block) for each.
template <typename F>
void CadmmSolver::Impl::anderson_visit(int i, F&& f) {
  SegmentData& d = data[i];
  f(zt[i]);
  f(u[i]);
  f(d.sc);
  for (BallRows& b : d.ball) f(b.s);
  f(d.wc);
  for (BallRows& b : d.ball) f(b.w);
}

void CadmmSolver::Impl::anderson_pack(int i, Eigen::VectorXd& x) {
  Eigen::Index size = 0;
  anderson_visit(i, [&](auto& m) { size += m.size(); });
  if (x.size() != size) x.resize(size);
  Eigen::Index o = 0;
  anderson_visit(i, [&](auto& m) {
    Eigen::Map<Eigen::MatrixXd>(x.data() + o, m.rows(), m.cols()) = m;
    o += m.size();
  });
}

void CadmmSolver::Impl::anderson_unpack(int i, const Eigen::VectorXd& x) {
  Eigen::Index o = 0;
  anderson_visit(i, [&](auto& m) {
    m = Eigen::Map<const Eigen::MatrixXd>(x.data() + o, m.rows(), m.cols());
    o += m.size();
  });
  refresh_linear_terms(i, zt[i], u[i]);
}

void CadmmSolver::Impl::anderson_before() {
  const int n = N();
  if (static_cast<int>(aa.segments.size()) != n) {
    anderson_reset();
    aa.segments.resize(n);
  }
  aa.mixed = aa.pending;
  for_each_segment([this](int i) {
    AndersonSegment& a = aa.segments[i];
    anderson_pack(i, a.base);
    if (!aa.pending) return;
    a.plain = a.base;  // F of the last base point, kept for the safeguard
    for (int j = 0; j < aa.count; ++j) a.base.noalias() -= aa.gamma(j) * (a.dx[j] + a.dg[j]);
    anderson_unpack(i, a.base);
  });
  aa.pending = false;
}

void CadmmSolver::Impl::anderson_after() {
  const int n = N();
  const int M = st.anderson_memory;
  std::vector<double> part(n);
  for_each_segment([&](int i) {
    AndersonSegment& a = aa.segments[i];
    anderson_pack(i, a.g);
    a.g -= a.base;
    part[i] = a.g.squaredNorm();
  });
  double norm = 0;
  for (double v : part) norm += v;
  if (!std::isfinite(norm)) {
    anderson_reset();
    return;
  }
  if (aa.mixed && norm > st.anderson_safeguard * st.anderson_safeguard * aa.prev_norm) {
    // Rejected: back to the plain step from the last base point, memory cleared.
    for_each_segment([this](int i) { anderson_unpack(i, aa.segments[i].plain); });
    ++info.anderson_rejected;
    aa.count = aa.head = 0;
    aa.have_prev = aa.pending = false;
    return;
  }
  if (aa.have_prev) {
    for_each_segment([&](int i) {
      AndersonSegment& a = aa.segments[i];
      if (static_cast<int>(a.dx.size()) != M) a.dx.resize(M), a.dg.resize(M);
      a.dx[aa.head] = a.base - a.x_prev;
      a.dg[aa.head] = a.g - a.g_prev;
    });
    aa.head = (aa.head + 1) % M;
    aa.count = std::min(aa.count + 1, M);
  }
  for_each_segment([this](int i) {
    AndersonSegment& a = aa.segments[i];
    a.x_prev = a.base;
    a.g_prev = a.g;
  });
  aa.have_prev = true;
  aa.prev_norm = norm;
  if (aa.count == 0) return;
  // gamma from the normal equations (dG' dG + eta I) gamma = dG' g, summed in segment order.
  const int m = aa.count;
  std::vector<Eigen::MatrixXd> Gp(n);
  std::vector<Eigen::VectorXd> bp(n);
  for_each_segment([&](int i) {
    const AndersonSegment& a = aa.segments[i];
    Gp[i].resize(m, m);
    bp[i].resize(m);
    for (int p = 0; p < m; ++p) {
      bp[i](p) = a.dg[p].dot(a.g);
      for (int q = 0; q <= p; ++q) Gp[i](p, q) = Gp[i](q, p) = a.dg[p].dot(a.dg[q]);
    }
  });
  Eigen::MatrixXd G = Eigen::MatrixXd::Zero(m, m);
  Eigen::VectorXd b = Eigen::VectorXd::Zero(m);
  for (int i = 0; i < n; ++i) G += Gp[i], b += bp[i];
  G.diagonal().array() += st.anderson_regularization * std::max(G.trace(), 1e-300);
  aa.gamma = G.ldlt().solve(b);
  if (!aa.gamma.allFinite()) return;
  aa.pending = true;
}

}  // namespace atrs
