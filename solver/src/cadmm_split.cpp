// CadmmSolver::split: the re-split of one segment and its warm start (docs/METHOD.md, section 2).
#include "cadmm_impl.hpp"

namespace atrs {

namespace {

/// Normalized time in [0.05, 0.95] at which a segment's polynomial (normalized coefficients C)
/// has covered the fraction r of its arc length (polyline of 64 pieces; a zero-length segment
/// maps r to itself).
double arc_fraction_to_time(const Mat63& C, double r) {
  constexpr int kArc = 64;
  std::vector<double> cum(kArc + 1, 0.0);
  Eigen::Vector3d prev = (basis_derivative(0.0, 0) * C).transpose();
  for (int k = 1; k <= kArc; ++k) {
    const Eigen::Vector3d p = (basis_derivative(static_cast<double>(k) / kArc, 0) * C).transpose();
    cum[k] = cum[k - 1] + (p - prev).norm();
    prev = p;
  }
  double tau = r;
  if (cum[kArc] > 1e-9) {
    const double target = r * cum[kArc];
    const int k = static_cast<int>(std::lower_bound(cum.begin(), cum.end(), target) - cum.begin());
    const int k0 = std::max(1, std::min(k, kArc));
    const double seg = cum[k0] - cum[k0 - 1];
    const double f = seg > 0 ? (target - cum[k0 - 1]) / seg : 0.0;
    tau = (k0 - 1 + f) / kArc;
  }
  return std::clamp(tau, 0.05, 0.95);
}

}  // namespace

void CadmmSolver::split(const SplitAction& a) {
  Impl& I = *impl_;
  if (!I.ready) throw std::logic_error("CadmmSolver::split: setup() has not been called");
  const int n = I.N();
  if (a.segment < 0 || a.segment >= n)
    throw std::invalid_argument("split.segment: " + std::to_string(a.segment) + " out of range [0, " +
                                std::to_string(n) + ")");
  auto in = [](double v, double lo, double hi) { return std::isfinite(v) && v >= lo && v <= hi; };
  if (!in(a.spatial_ratio, 0.1, 0.9)) throw std::invalid_argument("split.spatial_ratio: must be in [0.1, 0.9]");
  if (!in(a.time_ratio, 0.1, 0.9)) throw std::invalid_argument("split.time_ratio: must be in [0.1, 0.9]");
  if (!in(a.inflation, 0.0, 0.3)) throw std::invalid_argument("split.inflation: must be in [0, 0.3]");
  const auto t0 = Clock::now();
  const int i = a.segment;
  const SegmentModel old_m = I.models[i];
  const SegmentData old_d = I.data[i];
  const Mat63 old_u = I.u[i];
  const Mat63 old_zt = I.zt[i];
  const double T = old_m.T;

  // New knot at the fraction r_s of the current polynomial's arc length.
  const double tau = arc_fraction_to_time(old_d.C, a.spatial_ratio);
  const double grow = 1.0 + a.inflation;
  // The parent's physical state at normalized time t (duration T).
  auto parent_state = [&](double t) {
    State st;
    st.p = (basis_derivative(t, 0) * old_d.C).transpose();
    st.v = (basis_derivative(t, 1) * old_d.C).transpose() / T;
    st.a = (basis_derivative(t, 2) * old_d.C).transpose() / (T * T);
    return st;
  };
  const State exact_knot = parent_state(tau);
  State knot = exact_knot;  // velocity and acceleration rescaled for the inflated durations
  knot.v /= grow;
  knot.a /= grow * grow;
  const double TL = grow * T * a.time_ratio, TR = grow * T * (1.0 - a.time_ratio);

  // Outer boundary states of the old segment (unscaled from its knot copies).
  auto unscale = [&](const Mat63& zt, int top) {
    State s;
    s.p = zt.row(top).transpose();
    s.v = zt.row(top + 1).transpose() / I.Tc;
    s.a = zt.row(top + 2).transpose() / (I.Tc * I.Tc);
    return s;
  };
  const State left = unscale(old_zt, 0), right = unscale(old_zt, 3);
  const Mat63 zk = scaled_state(knot, I.Tc);

  I.models.insert(I.models.begin() + i + 1, SegmentModel{});
  I.reset_chain_factor();
  I.data.insert(I.data.begin() + i + 1, SegmentData{});
  I.u.insert(I.u.begin() + i + 1, Mat63::Zero());
  I.u_next.insert(I.u_next.begin() + i + 1, Mat63::Zero());
  I.zt.insert(I.zt.begin() + i + 1, Mat63::Zero());
  I.zt_next.insert(I.zt_next.begin() + i + 1, Mat63::Zero());
  I.history.insert(I.history.begin() + i + 1, I.history[i]);

  I.build_model(I.models[i], TL, old_m.corridor);
  I.build_model(I.models[i + 1], TR, old_m.corridor);
  const Coeffs cl = min_jerk_quintic(left.p, left.v, left.a, knot.p, knot.v, knot.a, TL);
  const Coeffs cr = min_jerk_quintic(knot.p, knot.v, knot.a, right.p, right.v, right.a, TR);
  I.init_data(i, physical_to_normalized(cl, TL));
  I.init_data(i + 1, physical_to_normalized(cr, TR));
  I.zt[i] << old_zt.topRows<3>(), zk.topRows<3>();
  I.zt[i + 1] << zk.topRows<3>(), old_zt.bottomRows<3>();
  // Warm start of the duals (so that a split of a converged chain stays near its fixed point):
  //  - outer consensus duals are kept (the neighbours' knot equilibrium depends on them);
  //  - constraint duals: each child takes the parent's scaled duals interpolated at its sample
  //    times (child time sigma maps to parent time tau * sigma, or tau + (1 - tau) sigma), scaled
  //    by the share tau or 1 - tau of the parent it covers: a sampled multiplier is a force
  //    density times the sample spacing;
  //  - the new knot's consensus duals come from the stationarity 2 Q c + sum_f rho_f G_f' w_f +
  //    rho_z Bm' u = 0 (Bm is invertible) of the parent's exact restrictions to [0, tau] and
  //    [tau, 1] (durations tau T and (1 - tau) T: the parent's own internal forces at the new
  //    knot), averaged between the two sides so that u_left + u_right = 0 holds at the knot.
  //    With time_ratio = tau and no inflation the children are those restrictions and the split
  //    keeps a converged chain converged; otherwise only the duration change perturbs it.
  const int K = I.st.samples_per_segment;
  auto interp = [K](const auto& W, double t) {  // W: K x cols, t in [0, 1] over the parent
    const double x = std::clamp(t, 0.0, 1.0) * (K - 1);
    const int k = std::min(K - 2, static_cast<int>(x));
    const double f = x - k;
    return ((1.0 - f) * W.row(k) + f * W.row(k + 1)).eval();
  };
  const State p0 = parent_state(0.0), p1 = parent_state(1.0);
  const NormalizedCorridor& nc = I.corridors[old_m.corridor];
  Mat63 u_stat[2];
  for (int c = 0; c < 2; ++c) {
    const int s = i + c;
    SegmentData& d = I.data[s];
    const double share = c == 0 ? tau : 1.0 - tau;
    for (int k = 0; k < K; ++k) {
      const double sigma = static_cast<double>(k) / (K - 1);
      const double t = c == 0 ? tau * sigma : tau + (1.0 - tau) * sigma;
      d.wc.row(k) = share * interp(old_d.wc, t);
      for (int f = 0; f < kNumBallFamilies; ++f) d.ball[f].w.row(k) = share * interp(old_d.ball[f].w, t);
    }
    SegmentModel em;
    const double Te = share * T;
    I.build_model(em, Te, old_m.corridor);
    const Coeffs ce = c == 0 ? min_jerk_quintic(p0.p, p0.v, p0.a, exact_knot.p, exact_knot.v, exact_knot.a, Te)
                             : min_jerk_quintic(exact_knot.p, exact_knot.v, exact_knot.a, p1.p, p1.v, p1.a, Te);
    const Mat63 Ce = physical_to_normalized(ce, Te);
    const Penalties& rho = I.info.rho;
    Mat63 F = 2.0 * em.Q * Ce;
    F.noalias() += rho.corridor * (em.Pp.transpose() * (d.wc * nc.A));
    for (int f = 0; f < kNumBallFamilies; ++f)
      F.noalias() += rho.*kBallFamilies[f].rho * (em.Pb[f].transpose() * d.ball[f].w);
    u_stat[c] = -em.Bm.transpose().partialPivLu().solve(F);  // the consensus force y = rho_z u
  }
  // Forces y = rho_z u are what the warm start keeps; the children's penalties differ from the
  // parent's when rho_z depends on the duration, so their scaled duals are rescaled.
  const double rp = old_m.rho_z, rl = I.models[i].rho_z, rr = I.models[i + 1].rho_z;
  const Eigen::Matrix3d y_knot = 0.5 * (u_stat[0].bottomRows<3>() - u_stat[1].topRows<3>());
  I.u[i] << old_u.topRows<3>() * (rp / rl), y_knot / rl;
  I.u[i + 1] << -y_knot / rr, old_u.bottomRows<3>() * (rp / rr);
  for (int s : {i, i + 1}) {
    SegmentData& d = I.data[s];
    I.refresh_linear_terms(s, I.zt[s], I.u[s]);
    d.bnd = I.models[s].Bm * d.C;
    d.energy = (d.C.transpose() * I.models[s].Q * d.C).trace() / std::pow(I.Tc, 5);
    d.left2 = d.right2 = d.dual2 = 0.0;
  }
  I.info.num_segments = I.N();
  I.reset_refinement(/*keep_cache=*/true);  // a new problem: earlier bounds do not apply
  I.split_dual_cache(i);                     // but the other segments' working rows do
  I.returned_knots.clear();
  I.solved_report.reset();
  ++I.info.num_splits;
  if (I.info.status == SolverStatus::solved) I.info.status = SolverStatus::unsolved;
  I.metrics_valid = false;
  I.info.solve_time += seconds_since(t0);
}

double CadmmSolver::split_time_fraction(int segment, double spatial_ratio) const {
  const Impl& I = *impl_;
  if (!I.ready) throw std::logic_error("CadmmSolver::split_time_fraction: setup() has not been called");
  if (segment < 0 || segment >= I.N()) throw std::invalid_argument("split_time_fraction: segment out of range");
  return arc_fraction_to_time(I.data[segment].C, std::clamp(spatial_ratio, 0.0, 1.0));
}

}  // namespace atrs
