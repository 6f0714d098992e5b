#include "atrs/solver/cadmm.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <stdexcept>

#include <Eigen/Cholesky>
#include <Eigen/Eigenvalues>
#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>
#include <tbb/task_arena.h>

namespace atrs {

namespace {

using Mat6 = Eigen::Matrix<double, 6, 6>;
using Mat63 = Eigen::Matrix<double, 6, 3>;
using Mat33 = Eigen::Matrix3d;
using MatK6 = Eigen::Matrix<double, Eigen::Dynamic, 6>;
using MatK3 = Eigen::Matrix<double, Eigen::Dynamic, 3>;
using MatX = Eigen::MatrixXd;
using Clock = std::chrono::steady_clock;

double seconds_since(Clock::time_point t0) {
  return std::chrono::duration<double>(Clock::now() - t0).count();
}

/// Corridor with unit-norm rows: residuals of corridor rows are then distances in metres.
struct NormalizedCorridor {
  const Polytope* original = nullptr;
  Eigen::Matrix<double, Eigen::Dynamic, 3> A;
  Eigen::RowVectorXd b;  // row vector: broadcast over the K samples
  Mat33 gram = Mat33::Zero();  // A.A
};

/// Immutable per-segment model: everything that changes only when the segment is (re)built.
struct SegmentModel {
  double T = 1.0;
  int corridor = 0;
  Mat6 Bm = Mat6::Zero();  // E-scaled boundary rows [p(0), Tc v(0), Tc^2 a(0), p(1), Tc v(1), Tc^2 a(1)]
  MatK6 Pp, Pv, Pa;   // K x 6 sample rows of p, Tc v, Tc^2 a (normalized coefficients)
  Mat6 Q = Mat6::Zero();   // jerk energy per axis = cbar' Q cbar
  Mat33 U = Mat33::Identity();  // eigenvectors of A'A
  Mat6 Minv[3];       // (H0 + lambda_j Hp)^{-1} in the eigenbasis
};

/// Mutable per-segment iterate; parallel loops write only their own element.
struct SegmentData {
  Mat63 C = Mat63::Zero();    // normalized coefficients
  Mat63 bnd = Mat63::Zero();  // Bm C
  MatK3 gv, ga, sv, sa, wv, wa;
  MatK3 scratch;              // K x 3 work space (sampled positions, corridor multipliers)
  MatX gc, sc, wc;            // K x m corridor rows
  Mat63 Z = Mat63::Zero();    // A_i' P zhat: consensus and slack part of the x-update right side
  Mat63 rhs = Mat63::Zero();  // Z - A_i' P u, the right side of the next x-update
  // Reductions of the last iteration (squared norms).
  double constraint2 = 0, primal_inf = 0, constraint_inf = 0, dual_inf = 0, aty_inf = 0, dual2 = 0;
  double left2 = 0, right2 = 0, unorm = 0, energy = 0;
};

Mat63 scaled_state(const State& s, double Tc) {
  Mat63 m = Mat63::Zero();
  m.row(0) = s.p.transpose();
  m.row(1) = Tc * s.v.transpose();
  m.row(2) = Tc * Tc * s.a.transpose();
  return m;
}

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

template <typename Block>
void project_balls(Block&& x, double radius) {
  for (Eigen::Index k = 0; k < x.rows(); ++k) {
    const double n = x.row(k).norm();
    if (n > radius) x.row(k) *= radius / n;
  }
}

}  // namespace

// ---------------------------------------------------------------------------------------------

const char* to_string(SolverStatus s) {
  switch (s) {
    case SolverStatus::unsolved: return "unsolved";
    case SolverStatus::solved: return "solved";
    case SolverStatus::max_iterations: return "max_iterations";
    case SolverStatus::diverged: return "diverged";
    case SolverStatus::time_limit: return "time_limit";
    case SolverStatus::invalid_input: return "invalid_input";
  }
  return "unknown";
}

CadmmSettings CadmmSettings::tight_durations() {
  CadmmSettings s;
  s.rho = {3.0, 1.0, 1.0, 1.0};
  s.adaptive_rho_interval = 50;
  s.adaptive_rho_mu = 2.0;
  s.adaptive_rho_tau = 5.0;
  return s;
}

void CadmmSettings::validate() const {
  auto bad = [](const std::string& f, const std::string& why) {
    throw std::invalid_argument("settings." + f + ": " + why);
  };
  auto positive = [&](double v, const char* f) {
    if (!(std::isfinite(v) && v > 0)) bad(f, "must be a finite positive number");
  };
  if (samples_per_segment < 2 || samples_per_segment > 1000) bad("samples_per_segment", "must be in [2, 1000]");
  positive(rho.consensus, "rho.consensus");
  positive(rho.corridor, "rho.corridor");
  positive(rho.velocity, "rho.velocity");
  positive(rho.acceleration, "rho.acceleration");
  if (!(relaxation > 0 && relaxation < 2)) bad("relaxation", "must be in (0, 2)");
  if (adaptive_rho_interval < 1) bad("adaptive_rho_interval", "must be >= 1");
  if (!(adaptive_rho_mu > 1)) bad("adaptive_rho_mu", "must be > 1");
  if (!(adaptive_rho_tau > 1)) bad("adaptive_rho_tau", "must be > 1");
  positive(eps_abs, "eps_abs");
  positive(eps_dual_abs, "eps_dual_abs");
  if (!(std::isfinite(eps_rel) && eps_rel >= 0)) bad("eps_rel", "must be finite and >= 0");
  if (max_iterations < 1) bad("max_iterations", "must be >= 1");
  if (std::isnan(time_limit)) bad("time_limit", "must be a number (<= 0: no limit)");
  if (check_interval < 1) bad("check_interval", "must be >= 1");
  if (!std::isfinite(time_scale)) bad("time_scale", "must be finite");
  if (num_threads < 0) bad("num_threads", "must be >= 0");
  if (parallel_grain < 1) bad("parallel_grain", "must be >= 1");
  if (history_length < 2 || history_length > 64) bad("history_length", "must be in [2, 64]");
  positive(divergence_threshold, "divergence_threshold");
  if (dense_samples < 2 || dense_samples > 100000) bad("dense_samples", "must be in [2, 100000]");
  positive(feasibility.continuity, "feasibility.continuity");
  positive(feasibility.corridor, "feasibility.corridor");
  positive(feasibility.velocity, "feasibility.velocity");
  positive(feasibility.acceleration, "feasibility.acceleration");
}

// ---------------------------------------------------------------------------------------------

struct CadmmSolver::Impl {
  CadmmSettings st;
  CadmmInfo info;
  Problem problem;  // owns the corridors referenced by `corridors`
  std::vector<NormalizedCorridor> corridors;
  std::vector<SegmentModel> models;
  std::vector<SegmentData> data;
  std::vector<Mat63> u, u_next;    // scaled consensus duals, double-buffered for the z/u phase
  std::vector<Mat63> zt, zt_next;  // E [z_{i-1}; z_i]: each segment's copy of its two knots, idem
  std::vector<std::vector<double>> history;  // per segment ring of log10(eps_i)
  int history_head = 0;                      // next write position, shared by all rings
  mutable std::vector<SegmentMetrics> metrics;
  mutable bool metrics_valid = false;
  Mat63 z_start = Mat63::Zero(), z_goal = Mat63::Zero();  // scaled fixed end states (top 3 rows used)
  double Tc = 1.0;
  Vec3 origin = Vec3::Zero();  // world position of the internal frame's origin (the start point)
  std::unique_ptr<tbb::task_arena> arena;
  bool ready = false;

  int N() const { return static_cast<int>(models.size()); }

  template <typename F>
  void for_each_segment(F&& f) {
    const int n = N();
    if (n < 2 * st.parallel_grain || st.num_threads == 1) {
      for (int i = 0; i < n; ++i) f(i);
      return;
    }
    arena->execute([&] {
      tbb::parallel_for(tbb::blocked_range<int>(0, n, st.parallel_grain),
                        [&](const tbb::blocked_range<int>& r) {
                          for (int i = r.begin(); i < r.end(); ++i) f(i);
                        });
    });
  }

  void build_model(SegmentModel& m, double T, int corridor) const {
    const int K = st.samples_per_segment;
    const NormalizedCorridor& nc = corridors[corridor];
    m.T = T;
    m.corridor = corridor;
    const double s = Tc / T;
    for (int r = 0; r < 3; ++r) {
      m.Bm.row(r) = basis_derivative(0.0, r) * std::pow(s, r);
      m.Bm.row(3 + r) = basis_derivative(1.0, r) * std::pow(s, r);
    }
    m.Pp.resize(K, 6);
    m.Pv.resize(K, 6);
    m.Pa.resize(K, 6);
    for (int k = 0; k < K; ++k) {
      const double tau = static_cast<double>(k) / (K - 1);
      m.Pp.row(k) = basis_derivative(tau, 0);
      m.Pv.row(k) = basis_derivative(tau, 1) * s;
      m.Pa.row(k) = basis_derivative(tau, 2) * s * s;
    }
    // ADMM works on the energy scaled by T_c^5 (same optimum), so penalties are scale-free.
    m.Q = jerk_gram_normalized() * std::pow(Tc / T, 5);
    const Penalties& rho = info.rho;
    const Mat6 H0 = 2.0 * m.Q + rho.consensus * m.Bm.transpose() * m.Bm +
                    rho.velocity * m.Pv.transpose() * m.Pv + rho.acceleration * m.Pa.transpose() * m.Pa;
    const Mat6 Hp = rho.corridor * m.Pp.transpose() * m.Pp;
    Eigen::SelfAdjointEigenSolver<Mat33> eig(nc.gram);
    m.U = eig.eigenvectors();
    for (int j = 0; j < 3; ++j) {
      const Mat6 M = H0 + std::max(0.0, eig.eigenvalues()(j)) * Hp;
      Eigen::LLT<Mat6> llt(M);
      if (llt.info() != Eigen::Success) throw std::runtime_error("CADMM: x-update matrix not positive definite");
      m.Minv[j] = llt.solve(Mat6::Identity());
    }
  }

  /// Fresh iterate for a segment whose coefficients are C: slacks are the projections of its
  /// constraint rows, constraint duals are zero.
  void init_data(int i, const Mat63& C) {
    const SegmentModel& m = models[i];
    const NormalizedCorridor& nc = corridors[m.corridor];
    SegmentData& d = data[i];
    const int K = st.samples_per_segment;
    d.C = C;
    d.bnd = m.Bm * C;
    d.gv = m.Pv * C;
    d.ga = m.Pa * C;
    d.gc = (m.Pp * C) * nc.A.transpose();
    d.sc = d.gc.cwiseMin(nc.b.replicate(K, 1));
    d.sv = d.gv;
    d.sa = d.ga;
    project_balls(d.sv, Tc * problem.limits.v_max);
    project_balls(d.sa, Tc * Tc * problem.limits.a_max);
    d.wc.setZero(K, nc.A.rows());
    d.wv.setZero(K, 3);
    d.wa.setZero(K, 3);
    d.scratch.setZero(K, 3);
  }

  /// A_i' P v for stacked row values (consensus part, corridor, velocity, acceleration).
  Mat63 apply_At(int i, const Mat63& cons, const MatX& corr, const MatK3& vel, const MatK3& acc,
                 MatK3& scratch) const {
    const SegmentModel& m = models[i];
    const Penalties& rho = info.rho;
    scratch.noalias() = corr * corridors[m.corridor].A;
    Mat63 out;
    out.noalias() = rho.consensus * (m.Bm.transpose() * cons);
    out.noalias() += rho.corridor * (m.Pp.transpose() * scratch);
    out.noalias() += rho.velocity * (m.Pv.transpose() * vel);
    out.noalias() += rho.acceleration * (m.Pa.transpose() * acc);
    return out;
  }

  /// Recomputes Z, A'y and the next right side from the current z~, u, s, w of segment i.
  /// Returns Z^{new} - Z^{old}, the segment's dual residual.
  Mat63 refresh_linear_terms(int i, const Mat63& zti, const Mat63& ui) {
    SegmentData& d = data[i];
    const Mat63 Z = apply_At(i, zti, d.sc, d.sv, d.sa, d.scratch);
    const Mat63 Y = apply_At(i, ui, d.wc, d.wv, d.wa, d.scratch);
    const Mat63 dual = Z - d.Z;
    d.Z = Z;
    d.rhs = Z - Y;
    d.aty_inf = Y.cwiseAbs().maxCoeff();
    d.dual_inf = dual.cwiseAbs().maxCoeff();
    return dual;
  }

  // x-update, slack projection and constraint-dual update of segment i (ADMM steps x, s, w).
  void update_x_s_w(int i) {
    const SegmentModel& m = models[i];
    const NormalizedCorridor& nc = corridors[m.corridor];
    SegmentData& d = data[i];
    const int K = st.samples_per_segment;
    const Mat63 R = d.rhs * m.U;
    Mat63 Cr;
    for (int j = 0; j < 3; ++j) Cr.col(j) = m.Minv[j] * R.col(j);
    d.C = Cr * m.U.transpose();
    d.bnd = m.Bm * d.C;
    d.gv = m.Pv * d.C;
    d.ga = m.Pa * d.C;
    d.scratch.noalias() = m.Pp * d.C;
    d.gc.noalias() = d.scratch * nc.A.transpose();
    // s-update: projections onto half-lines and balls; keep the change for the dual residual.
    // s- and w-updates with over-relaxation (Boyd Sec. 3.4.3): h = alpha G c + (1 - alpha) s^k
    // replaces G c; s = Proj(h + w); w += h - s. Element loops: no temporaries on the hot path.
    const double al = st.relaxation, bl = 1.0 - al;
    double r2 = 0, rinf = 0;
    for (Eigen::Index r = 0; r < d.gc.cols(); ++r) {
      const double b = nc.b(r);
      for (int k = 0; k < K; ++k) {
        const double g = d.gc(k, r), h = al * g + bl * d.sc(k, r), s = std::min(h + d.wc(k, r), b);
        d.wc(k, r) += h - s;
        d.sc(k, r) = s;
        r2 += (g - s) * (g - s);
        rinf = std::max(rinf, std::abs(g - s));
      }
    }
    auto balls = [&](const MatK3& g, MatK3& sl, MatK3& w, double radius) {
      for (int k = 0; k < K; ++k) {
        const Eigen::RowVector3d h = al * g.row(k) + bl * sl.row(k);
        Eigen::RowVector3d s = h + w.row(k);
        const double n = s.norm();
        if (n > radius) s *= radius / n;
        w.row(k) += h - s;
        sl.row(k) = s;
        const Eigen::RowVector3d res = g.row(k) - s;
        r2 += res.squaredNorm();
        rinf = std::max(rinf, res.cwiseAbs().maxCoeff());
      }
    };
    balls(d.gv, d.sv, d.wv, Tc * problem.limits.v_max);
    balls(d.ga, d.sa, d.wa, Tc * Tc * problem.limits.a_max);
    d.constraint2 = r2;
    d.constraint_inf = rinf;
  }

  // z-update of this segment's two knots (computed identically by both neighbours), u-update,
  // dual residual and per-segment reductions.
  void update_z_u(int i) {
    const SegmentModel& m = models[i];
    SegmentData& d = data[i];
    const int n = N();
    // Relaxed boundary values h = alpha E B c + (1 - alpha) E z~^k of a segment.
    const double al = st.relaxation;
    auto h = [&](int s) -> Mat63 { return al * data[s].bnd + (1.0 - al) * zt[s]; };
    const Mat63 hi = h(i);
    Mat63& z = zt_next[i];
    if (i == 0) {
      z.topRows<3>() = z_start.topRows<3>();
    } else {
      const Mat63 hl = h(i - 1);
      z.topRows<3>() = 0.5 * ((hl.bottomRows<3>() + u[i - 1].bottomRows<3>()) +
                               (hi.topRows<3>() + u[i].topRows<3>()));
    }
    if (i == n - 1) {
      z.bottomRows<3>() = z_goal.topRows<3>();
    } else {
      const Mat63 hr = h(i + 1);
      z.bottomRows<3>() = 0.5 * ((hi.bottomRows<3>() + u[i].bottomRows<3>()) +
                                  (hr.topRows<3>() + u[i + 1].topRows<3>()));
    }
    u_next[i] = u[i] + hi - z;
    const Mat63 rp = d.bnd - z;
    d.left2 = rp.topRows<3>().squaredNorm();
    d.right2 = rp.bottomRows<3>().squaredNorm();
    d.primal_inf = rp.cwiseAbs().maxCoeff();
    d.unorm = info.rho.consensus * u_next[i].norm();
    d.energy = (d.C.transpose() * m.Q * d.C).trace() / std::pow(Tc, 5);
    // Dual residual d_i = Z_i^{k+1} - Z_i^k = rho A_i'(zhat^{k+1} - zhat^k) (Boyd Sec. 3.3).
    d.dual2 = refresh_linear_terms(i, z, u_next[i]).squaredNorm();
  }

  void push_history() {
    const int n = N();
    for (int i = 0; i < n; ++i) {
      const SegmentData& d = data[i];
      const double eps = d.left2 + d.right2 + d.dual2;
      history[i][history_head] = std::log10(std::max(eps, 1e-300));
    }
    history_head = (history_head + 1) % st.history_length;
  }

  void iterate_once() {
    for_each_segment([this](int i) { update_x_s_w(i); });
    for_each_segment([this](int i) { update_z_u(i); });
    std::swap(u, u_next);
    std::swap(zt, zt_next);
    push_history();
    metrics_valid = false;
    ++info.iterations;
  }

  // Stopping test (Boyd Sec. 3.3.1 in the infinity norm, as OSQP) with reductions in segment
  // order. The infinity norm keeps the test independent of N, and since every primal row is in
  // metres, ||r||_inf <= eps_abs bounds each continuity and constraint violation directly.
  void check_convergence() {
    double r = 0, worst = -1;
    for (int i = 0; i < N(); ++i) {
      const SegmentData& s = data[i];
      r = std::max({r, s.primal_inf, s.constraint_inf});
      // The dual test is per segment, relative to that segment's own ||A_i'y_i||: segments of very
      // different durations (after re-splits) have dual scales decades apart, and one short
      // segment must not make the test vacuous for the rest of the chain.
      const double thr = st.eps_dual_abs + st.eps_rel * s.aty_inf;
      if (s.dual_inf / thr > worst) {
        worst = s.dual_inf / thr;
        info.dual_residual = s.dual_inf;
        info.eps_dual = thr;
      }
    }
    info.primal_residual = r;
    // Absolute only: corridor rows carry absolute positions, so Boyd's relative primal term
    // eps_rel max(||Ax||, ||Bz||) would grow with the chain's extent (measured: at rho = 3 it
    // accepted 3 cm continuity gaps).
    info.eps_primal = st.eps_abs;
    // Divergence is judged on the primal residual (metres); the dual residual's scale grows like
    // (T_c/T)^5 for short segments and says nothing absolute.
    if (!std::isfinite(info.primal_residual) || !std::isfinite(info.dual_residual) ||
        info.primal_residual > st.divergence_threshold) {
      info.status = SolverStatus::diverged;
      info.message = "residual non-finite or primal residual above divergence_threshold";
      return;
    }
    if (info.primal_residual <= info.eps_primal && info.dual_residual <= info.eps_dual) {
      info.status = SolverStatus::solved;
      return;
    }
    if (st.adaptive_rho && info.iterations % st.adaptive_rho_interval == 0) adapt_rho();
  }

  void adapt_rho() {
    // Balance the residuals relative to their own stopping thresholds (the OSQP rule,
    // rho *= sqrt((r / eps_pri) / (d / eps_dual))); act only on a change beyond a factor mu,
    // and by at most tau per update.
    const double ratio = (info.primal_residual / info.eps_primal) / std::max(info.dual_residual / info.eps_dual, 1e-300);
    const double raw = std::sqrt(ratio);
    if (raw < st.adaptive_rho_mu && raw > 1.0 / st.adaptive_rho_mu) return;
    const double f = std::clamp(raw, 1.0 / st.adaptive_rho_tau, st.adaptive_rho_tau);
    info.rho.consensus *= f;
    info.rho.corridor *= f;
    info.rho.velocity *= f;
    info.rho.acceleration *= f;
    // Scaled duals u = y / rho keep y fixed.
    for_each_segment([this, f](int i) {
      build_model(models[i], models[i].T, models[i].corridor);
      u[i] /= f;
      data[i].wc /= f;
      data[i].wv /= f;
      data[i].wa /= f;
      data[i].Z = apply_At(i, zt[i], data[i].sc, data[i].sv, data[i].sa, data[i].scratch);
      refresh_linear_terms(i, zt[i], u[i]);
    });
  }
};

// ---------------------------------------------------------------------------------------------

CadmmSolver::CadmmSolver(CadmmSettings settings) : impl_(std::make_unique<Impl>()) {
  settings.validate();
  impl_->st = settings;
  const int automatic = tbb::task_arena::automatic;  // copy: the static member is not ODR-defined
  impl_->arena = std::make_unique<tbb::task_arena>(settings.num_threads > 0 ? settings.num_threads : automatic);
}
CadmmSolver::~CadmmSolver() = default;
CadmmSolver::CadmmSolver(CadmmSolver&&) noexcept = default;
CadmmSolver& CadmmSolver::operator=(CadmmSolver&&) noexcept = default;

void CadmmSolver::setup(const Problem& problem) {
  const auto t0 = Clock::now();
  validate(problem);
  Impl& I = *impl_;
  I.problem = problem;
  const int N = problem.num_segments();
  I.info = CadmmInfo{};
  I.info.rho = I.st.rho;
  double Tsum = 0;
  for (const auto& s : problem.segments) Tsum += s.duration;
  I.Tc = I.st.time_scale > 0 ? I.st.time_scale : Tsum / N;
  // Internally positions are measured from the start point: conditioning and the relative
  // stopping terms then do not depend on where the chain sits in the world frame.
  I.origin = problem.start.p;
  State start = problem.start, goal = problem.goal;
  start.p -= I.origin;
  goal.p -= I.origin;
  I.z_start = scaled_state(start, I.Tc);
  I.z_goal = scaled_state(goal, I.Tc);

  I.corridors.assign(N, {});
  for (int i = 0; i < N; ++i) {
    const Polytope& P = I.problem.segments[i].corridor;
    NormalizedCorridor& nc = I.corridors[i];
    nc.original = &P;
    const Eigen::VectorXd norms = P.A.rowwise().norm();
    nc.A = P.A.array().colwise() / norms.array();
    nc.b = ((P.b - P.A * I.origin).array() / norms.array()).matrix().transpose();
    nc.gram = nc.A.transpose() * nc.A;
  }
  // Knot warm start: front-end positions, mean neighbouring chord velocity, zero acceleration.
  std::vector<State> knots(N + 1);
  knots[0] = start;
  knots[N] = goal;
  for (int j = 1; j < N; ++j) {
    knots[j].p = problem.knots[j] - I.origin;
    Vec3 v = 0.5 * ((problem.knots[j] - problem.knots[j - 1]) / problem.segments[j - 1].duration +
                    (problem.knots[j + 1] - problem.knots[j]) / problem.segments[j].duration);
    if (v.norm() > problem.limits.v_max) v *= problem.limits.v_max / v.norm();
    knots[j].v = v;
  }
  I.models.assign(N, {});
  I.data.assign(N, {});
  I.u.assign(N, Mat63::Zero());
  I.u_next.assign(N, Mat63::Zero());
  I.zt.assign(N, Mat63::Zero());
  I.zt_next.assign(N, Mat63::Zero());
  I.history.assign(N, std::vector<double>(I.st.history_length, 0.0));
  I.history_head = 0;
  I.for_each_segment([&](int i) {
    const double T = problem.segments[i].duration;
    I.build_model(I.models[i], T, i);
    const Coeffs c = min_jerk_quintic(knots[i].p, knots[i].v, knots[i].a, knots[i + 1].p,
                                      knots[i + 1].v, knots[i + 1].a, T);
    I.init_data(i, physical_to_normalized(c, T));
    I.zt[i].topRows<3>() = scaled_state(knots[i], I.Tc).topRows<3>();
    I.zt[i].bottomRows<3>() = scaled_state(knots[i + 1], I.Tc).topRows<3>();
    I.refresh_linear_terms(i, I.zt[i], I.u[i]);
  });
  I.info.num_segments = N;
  I.metrics_valid = false;
  I.ready = true;
  I.info.setup_time = seconds_since(t0);
}

SolverStatus CadmmSolver::step(int k) {
  Impl& I = *impl_;
  if (!I.ready) throw std::logic_error("CadmmSolver::step: setup() has not been called");
  const auto t0 = Clock::now();
  for (int it = 0; it < k; ++it) {
    if (I.info.status == SolverStatus::solved || I.info.status == SolverStatus::diverged ||
        I.info.status == SolverStatus::time_limit)
      break;
    if (I.info.iterations >= I.st.max_iterations) {
      I.info.status = SolverStatus::max_iterations;
      break;
    }
    I.iterate_once();
    if (I.info.iterations % I.st.check_interval == 0) I.check_convergence();
    if (I.info.status == SolverStatus::unsolved && I.info.iterations >= I.st.max_iterations)
      I.info.status = SolverStatus::max_iterations;
    // The budget covers every step() call so far (solve_time is only updated on return).
    if (I.info.status == SolverStatus::unsolved && I.st.time_limit > 0 &&
        I.info.solve_time + seconds_since(t0) >= I.st.time_limit) {
      I.info.status = SolverStatus::time_limit;
      I.info.message = "settings.time_limit of " + std::to_string(I.st.time_limit) + " s reached";
    }
  }
  I.info.solve_time += seconds_since(t0);
  return I.info.status;
}

CadmmResult CadmmSolver::solve() {
  while (impl_->info.status == SolverStatus::unsolved) step(impl_->st.max_iterations);
  return result();
}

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
      d.wv.row(k) = share * interp(old_d.wv, t);
      d.wa.row(k) = share * interp(old_d.wa, t);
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
    F.noalias() += rho.velocity * (em.Pv.transpose() * d.wv);
    F.noalias() += rho.acceleration * (em.Pa.transpose() * d.wa);
    u_stat[c] = -em.Bm.transpose().partialPivLu().solve(F) / rho.consensus;
  }
  const Eigen::Matrix3d u_knot = 0.5 * (u_stat[0].bottomRows<3>() - u_stat[1].topRows<3>());
  I.u[i] << old_u.topRows<3>(), u_knot;
  I.u[i + 1] << -u_knot, old_u.bottomRows<3>();
  for (int s : {i, i + 1}) {
    SegmentData& d = I.data[s];
    I.refresh_linear_terms(s, I.zt[s], I.u[s]);
    d.bnd = I.models[s].Bm * d.C;
    d.energy = (d.C.transpose() * I.models[s].Q * d.C).trace() / std::pow(I.Tc, 5);
    d.left2 = d.right2 = d.dual2 = 0.0;
  }
  I.info.num_segments = I.N();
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

const CadmmInfo& CadmmSolver::info() const { return impl_->info; }
const CadmmSettings& CadmmSolver::settings() const { return impl_->st; }
int CadmmSolver::num_segments() const { return impl_->N(); }

const std::vector<SegmentMetrics>& CadmmSolver::segment_metrics() const {
  const Impl& I = *impl_;
  if (I.metrics_valid) return I.metrics;
  const int n = I.N();
  const int H = I.st.history_length;
  I.metrics.resize(n);
  for (int i = 0; i < n; ++i) {
    const SegmentData& d = I.data[i];
    SegmentMetrics& m = I.metrics[i];
    m.primal_residual = std::sqrt(d.left2 + d.right2);
    m.constraint_residual = std::sqrt(d.constraint2);
    m.dual_residual = std::sqrt(d.dual2);
    m.epsilon = d.left2 + d.right2 + d.dual2;
    m.dual_norm = d.unorm;
    m.energy = d.energy;
    m.duration = I.models[i].T;
    m.left_residual = std::sqrt(d.left2);
    m.right_residual = std::sqrt(d.right2);
    m.log_epsilon_history.resize(H);
    for (int h = 0; h < H; ++h) m.log_epsilon_history[h] = I.history[i][(I.history_head + h) % H];
  }
  I.metrics_valid = true;
  return I.metrics;
}

Trajectory CadmmSolver::trajectory() const {
  const Impl& I = *impl_;
  std::vector<TrajectoryPiece> pieces(I.N());
  for (int i = 0; i < I.N(); ++i) {
    pieces[i].duration = I.models[i].T;
    pieces[i].coeffs = normalized_to_physical(I.data[i].C, I.models[i].T);
    pieces[i].coeffs.row(0) += I.origin.transpose();
  }
  return Trajectory(std::move(pieces));
}

std::vector<const Polytope*> CadmmSolver::corridors() const {
  const Impl& I = *impl_;
  std::vector<const Polytope*> out(I.N());
  for (int i = 0; i < I.N(); ++i) out[i] = I.corridors[I.models[i].corridor].original;
  return out;
}

FeasibilityReport CadmmSolver::feasibility() const {
  const Impl& I = *impl_;
  return check_feasibility(trajectory(), corridors(), I.problem.limits, I.problem.start, I.problem.goal,
                           I.st.dense_samples);
}

CadmmResult CadmmSolver::result() const {
  CadmmResult r;
  r.info = impl_->info;
  r.trajectory = trajectory();
  r.feasibility = feasibility();
  r.success = r.info.status == SolverStatus::solved && r.feasibility.within(impl_->st.feasibility);
  return r;
}

CadmmResult solve_problem(const Problem& problem, const CadmmSettings& settings) {
  try {
    CadmmSolver solver(settings);
    solver.setup(problem);
    return solver.solve();
  } catch (const std::invalid_argument& e) {
    CadmmResult r;
    r.info.status = SolverStatus::invalid_input;
    r.info.message = e.what();
    return r;
  }
}

}  // namespace atrs
