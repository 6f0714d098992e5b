// The stopping test of CadmmSolver and its certificate (math in cadmm.hpp, "Stopping test"), and
// the adaptive penalty, which balances the ADMM residuals against fixed scales and is
// deliberately independent of the stopping test.
#include "cadmm_impl.hpp"
#include "feasibility_parts.hpp"

namespace atrs {

bool CadmmSolver::Impl::scan_residuals() {
  double r = 0, worst = -1;
  for (int i = 0; i < N(); ++i) {
    const SegmentData& s = data[i];
    r = std::max({r, s.primal_inf, s.constraint_inf});
    // Per segment, relative to the segment's own ||A_i'y_i||: after re-splits, dual scales of
    // segments differ by decades, and one short segment would otherwise dominate the balance.
    const double scale = st.adaptive_rho_dual_abs + st.adaptive_rho_dual_rel * s.aty_inf;
    if (!(s.dual_inf / scale <= worst)) {  // also picks up a NaN
      worst = s.dual_inf / scale;
      info.dual_residual = s.dual_inf;
    }
  }
  info.primal_residual = r;
  dual_balance = worst;
  // Divergence is judged on the primal residual (metres); the dual residual's scale grows like
  // (T_c/T)^5 for short segments and says nothing absolute.
  return std::isfinite(r) && std::isfinite(worst) && r <= st.divergence_threshold;
}

std::vector<Mat33> CadmmSolver::Impl::consensus_knots() const {
  const int n = N();
  std::vector<Mat33> z(n + 1);
  for (int i = 0; i < n; ++i) z[i] = zt[i].topRows<3>();
  z[n] = zt[n - 1].bottomRows<3>();
  return z;
}

struct CadmmSolver::Impl::CandidateParts {
  explicit CandidateParts(int n) : energy(n), corridor(n), ball(n) {}
  std::vector<double> energy, corridor;
  std::vector<std::array<double, kNumBallFamilies>> ball;  // worst sampled norm / posed radius - 1
};

struct CadmmSolver::Impl::BoundParts {
  explicit BoundParts(int n) : f(n), support(n) {}
  std::vector<Mat63> f;  // Bminv' G' lambda: the multipliers' linear term on the knots
  std::vector<double> support;  // the support function of the posed sets
};

void CadmmSolver::Impl::candidate_part(const Candidate& cand, int i, CandidateParts& parts) const {
  const SegmentModel& m = models[i];
  const NormalizedCorridor& nc = corridors[m.corridor];
  Mat63 Zi;
  Zi << cand.knots[i], cand.knots[i + 1];
  const Mat63 C = m.Bminv * Zi;
  parts.energy[i] = (C.transpose() * m.Q * C).trace();
  parts.corridor[i] = (((m.Pp * C) * nc.A.transpose()).rowwise() - nc.b_posed).maxCoeff();
  for (int f = 0; f < kNumBallFamilies; ++f)
    parts.ball[i][f] = (m.Pb[f] * C).rowwise().norm().maxCoeff() / radius_posed[f] - 1.0;
}

void CadmmSolver::Impl::combine_candidate(Candidate& cand, const CandidateParts& parts) const {
  const FeasibilityTolerances& tol = st.feasibility;
  cand.energy = 0;
  cand.violation = 0;
  for (int i = 0; i < N(); ++i) {
    cand.energy += parts.energy[i];
    cand.violation = std::max(cand.violation, parts.corridor[i] / tol.corridor);
    for (int f = 0; f < kNumBallFamilies; ++f)
      cand.violation = std::max(cand.violation, parts.ball[i][f] / (tol.*kBallFamilies[f].tolerance));
  }
  cand.valid = std::isfinite(cand.energy) && std::isfinite(cand.violation);
}

void CadmmSolver::Impl::evaluate_candidate(Candidate& cand) {
  CandidateParts parts(N());
  for_each_segment([&](int i) { candidate_part(cand, i, parts); });
  combine_candidate(cand, parts);
}

void CadmmSolver::Impl::bound_part(int i, const MatX& corridor, const std::array<const MatK3*, kNumBallFamilies>& ball,
                                   BoundParts& parts) const {
  const SegmentModel& m = models[i];
  const NormalizedCorridor& nc = corridors[m.corridor];
  Mat63 F = m.Pp.transpose() * (corridor * nc.A);
  double sigma = (corridor.array().rowwise() * nc.b_posed.array()).sum();
  for (int b = 0; b < kNumBallFamilies; ++b) {
    const Mat63 term = m.Pb[b].transpose() * *ball[b];
    F += term;
    sigma += radius_posed[b] * ball[b]->rowwise().norm().sum();
  }
  parts.f[i].noalias() = m.Bminv.transpose() * F;
  parts.support[i] = sigma;
}

double CadmmSolver::Impl::bound_of_parts(const BoundParts& parts) {
  const int n = N();
  const std::vector<Mat63>& f = parts.f;
  // Knots minimizing sum_i tr(z~_i' H_i z~_i) + tr(f_i' z~_i) with z_0, z_N fixed: K z = r with
  // r_j = -(f2^{j-1} + f1^j) / 2 and the fixed ends moved to the right side (ChainFactor).
  std::vector<Mat33> r(n + 1, Mat33::Zero());
  for (int j = 1; j < n; ++j) r[j] = -0.5 * (f[j - 1].bottomRows<3>() + f[j].topRows<3>());
  const std::vector<Mat33> z = chain_minimizer(std::move(r), chain_factor());
  // Each segment's term in parallel, their sum in segment order.
  std::vector<double> term(static_cast<std::size_t>(n));
  for_each_segment([&](int i) {
    Mat63 Zi;
    Zi << z[i], z[i + 1];
    term[static_cast<std::size_t>(i)] =
        (Zi.transpose() * models[i].H * Zi).trace() + (f[i].transpose() * Zi).trace() - parts.support[i];
  });
  double bound = 0;
  for (const double t : term) bound += t;
  return bound;
}

double CadmmSolver::Impl::lagrangian_bound(const Multipliers& lam) {
  BoundParts parts(N());
  for_each_segment([&](int i) {
    std::array<const MatK3*, kNumBallFamilies> ball;
    for (int b = 0; b < kNumBallFamilies; ++b) ball[b] = &lam.ball[b][i];
    bound_part(i, lam.corridor[i], ball, parts);
  });
  return bound_of_parts(parts);
}

void CadmmSolver::Impl::evaluate_with_admm_bound(Candidate& cand) {
  const int n = N();
  CandidateParts cparts(n);
  BoundParts bparts(n);
  for_each_segment([&](int i) {
    candidate_part(cand, i, cparts);
    const MatX corridor = info.rho.corridor * data[i].wc;
    std::array<MatK3, kNumBallFamilies> ball;
    std::array<const MatK3*, kNumBallFamilies> ball_ptr;
    for (int f = 0; f < kNumBallFamilies; ++f) {
      ball[f] = info.rho.*kBallFamilies[f].rho * data[i].ball[f].w;
      ball_ptr[f] = &ball[f];
    }
    bound_part(i, corridor, ball_ptr, bparts);
  });
  combine_candidate(cand, cparts);
  raise_bound(bound_of_parts(bparts));
}

std::vector<Mat33> CadmmSolver::Impl::chain_minimizer(std::vector<Mat33> r, const ChainFactor& chain) const {
  const int n = N();
  if (n > 1) {
    r[1] -= models[0].H.bottomLeftCorner<3, 3>() * z_start.topRows<3>();
    r[n - 1] -= models[n - 1].H.topRightCorner<3, 3>() * z_goal.topRows<3>();
  }
  chain.solve(r);
  r[0] = z_start.topRows<3>();
  r[n] = z_goal.topRows<3>();
  return r;
}

// The stopping test, in its steps: divergence, the rebuilt candidate, the ADMM's bound, the
// refinement where a stop is possible (with its schedule and, polishing, its candidate), the
// certified gap, and the dense check.
void CadmmSolver::Impl::check_convergence() {
  if (!scan_residuals()) {
    info.status = SolverStatus::diverged;
    info.message = "residual non-finite or primal residual above divergence_threshold";
    return;
  }
  Candidate best;
  best.knots = consensus_knots();
  evaluate_with_admm_bound(best);
  const bool refined = refinement_due(best) && refine(best);
  if (!gap_certified(best)) return;
  // The dense check (the success test itself) runs only when the cheap tests pass.
  ++info.dense_checks;
  FeasibilityReport report = dense_check(best.knots);
  if (!report.within(st.feasibility)) return;
  info.status = SolverStatus::solved;
  solved_report = std::move(report);
  info.refined = refined;
  if (refined) returned_knots = std::move(best.knots);
}

FeasibilityReport CadmmSolver::Impl::dense_check(const std::vector<Mat33>& knots) {
  // check_feasibility, per piece in parallel (the maxima are the same in any order).
  const Trajectory traj = trajectory_through(knots);
  const std::vector<const Polytope*> corr = corridor_pointers();
  FeasibilityReport rep;
  rep.samples_per_segment = st.dense_samples;
  rep.limits = problem.limits;
  std::vector<FeasibilityReport> part(static_cast<std::size_t>(N()));
  for_each_segment([&](int i) {
    detail::check_continuity_pieces(traj, problem.start, problem.goal, i, i + 1, part[i]);
    detail::check_pieces(traj, corr, problem.limits, st.dense_samples, i, i + 1, part[i]);
  });
  for (const FeasibilityReport& p : part) detail::merge_reports(rep, p);
  return rep;
}

void CadmmSolver::Impl::raise_bound(double bound) {
  // Every dual-feasible lambda gives a valid bound on the same problem: keep the best one seen
  // since the structure last changed (setup or split).
  if (std::isfinite(bound)) refinement.best_bound = std::max(refinement.best_bound, bound);
}

bool CadmmSolver::Impl::gap_open(const Candidate& c) const {
  const double scale = std::pow(Tc, 5);  // the ADMM's energy is the physical one times T_c^5
  const double L = refinement.best_bound / scale, E = c.energy / scale;
  return !(E - L <= st.stop.gap_rel * std::max(L, 0.0) + st.stop.gap_abs);
}

bool CadmmSolver::Impl::refinement_due(const Candidate& rebuilt) const {
  // Only where a stop is possible: the rebuilt trajectory nearly feasible and the bound not yet
  // close enough; with polishing also while the rebuilt trajectory is infeasible (the QP's
  // solution may be feasible long before the ADMM's iterate is, and its cutting planes add the
  // violated rows).
  const bool worth = st.stop.polish ? (rebuilt.violation > 1.0 || gap_open(rebuilt))
                                    : (rebuilt.violation <= st.stop.refine_violation && gap_open(rebuilt));
  return st.stop.refine_interval > 0 && info.iterations >= refinement.next_at && rebuilt.valid && worth;
}

bool CadmmSolver::Impl::refine(Candidate& best) {
  const Clock::time_point t0 = Clock::now();
  Candidate cand;
  Multipliers lam;
  refinement.closed = refinement.exact = false;
  bool polished = false;
  if (refine_multipliers(best, cand, lam)) {
    raise_bound(lagrangian_bound(lam));
    if (st.stop.polish) {
      evaluate_candidate(cand);
      if (cand.valid && cand.violation <= 1.0 && (best.violation > 1.0 || cand.energy < best.energy)) {
        best = std::move(cand);
        polished = true;
      }
    }
  }
  schedule_refinement();
  info.refine_time += seconds_since(t0);
  return polished;
}

void CadmmSolver::Impl::schedule_refinement() {
  // A closed working set whose QP met the tolerance gives the sampled problem's optimum: no
  // later refinement can raise the bound (nor, with polishing, change the QP's solution) until
  // the structure changes, so none runs before the next setup or split. Closed but short of the
  // tolerance (the interior point's iteration cap): refine less often. A working set certified
  // infeasible: none either (more rows cannot make it feasible).
  if ((refinement.closed && refinement.exact) || refinement.infeasible) {
    refinement.next_at = std::numeric_limits<int>::max();
    return;
  }
  if (refinement.closed)
    refinement.interval = static_cast<int>(std::min(1e6, std::ceil(refinement.interval * st.stop.refine_backoff)));
  refinement.next_at = info.iterations + refinement.interval;
}

bool CadmmSolver::Impl::gap_certified(const Candidate& best) {
  const double scale = std::pow(Tc, 5);
  info.energy = best.energy / scale;
  info.lower_bound = refinement.best_bound / scale;
  info.relative_gap = (info.energy - info.lower_bound) / std::max(info.lower_bound, st.stop.gap_abs);
  info.sample_violation = best.violation;
  const double slack = st.stop.gap_rel * std::max(info.lower_bound, 0.0) + st.stop.gap_abs;
  return best.valid && best.violation <= 1.0 && info.energy - info.lower_bound <= slack;
}

void CadmmSolver::Impl::adapt_rho() {
  // OSQP's rule rho *= sqrt((r / s_p) / (d / s_d)) against the fixed balance scales; act only on
  // a change beyond a factor mu, and by at most tau per update.
  const double ratio = (info.primal_residual / st.adaptive_rho_primal_scale) / std::max(dual_balance, 1e-300);
  const double raw = std::sqrt(ratio);
  if (raw < st.adaptive_rho_mu && raw > 1.0 / st.adaptive_rho_mu) return;
  const double f = std::clamp(raw, 1.0 / st.adaptive_rho_tau, st.adaptive_rho_tau);
  info.rho.consensus *= f;
  info.rho.corridor *= f;
  for (const BallFamily& F : kBallFamilies) info.rho.*F.rho *= f;
  // Scaled duals u = y / rho keep y fixed.
  reset_chain_factor();
  for_each_segment([this, f](int i) {
    build_model(models[i], models[i].T, models[i].corridor);
    u[i] /= f;
    data[i].wc /= f;
    for (BallRows& b : data[i].ball) b.w /= f;
    data[i].Z = apply_At(i, zt[i], data[i].sc, &BallRows::s, data[i].scratch);
    refresh_linear_terms(i, zt[i], u[i]);
  });
}

Trajectory CadmmSolver::Impl::rebuilt_trajectory() const {
  return trajectory_through(returned_knots.empty() ? consensus_knots() : returned_knots);
}

Trajectory CadmmSolver::Impl::trajectory_through(const std::vector<Mat33>& knots) const {
  std::vector<TrajectoryPiece> pieces(N());
  for_each_segment([&](int i) {
    const double T = models[i].T;
    Mat63 Zi;
    Zi << knots[i], knots[i + 1];
    pieces[i].duration = T;
    pieces[i].coeffs = normalized_to_physical(models[i].Bminv * Zi, T);
    pieces[i].coeffs.row(0) += origin.transpose();
  });
  return Trajectory(std::move(pieces));
}

std::vector<const Polytope*> CadmmSolver::Impl::corridor_pointers() const {
  std::vector<const Polytope*> out(N());
  for (int i = 0; i < N(); ++i) out[i] = corridors[models[i].corridor].original;
  return out;
}

}  // namespace atrs
