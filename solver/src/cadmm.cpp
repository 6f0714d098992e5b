#include "cadmm_impl.hpp"
#include "problem_checks.hpp"

namespace atrs {

// ---------------------------------------------------------------------------------------------

const char* to_string(SolverStatus s) {
  switch (s) {
    case SolverStatus::unsolved: return "unsolved";
    case SolverStatus::solved: return "solved";
    case SolverStatus::max_iterations: return "max_iterations";
    case SolverStatus::diverged: return "diverged";
    case SolverStatus::time_limit: return "time_limit";
  }
  return "unknown";
}

CadmmSettings CadmmSettings::admm_only() {
  CadmmSettings s;
  s.stop.polish = false;
  return s;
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
  auto positive = [&](double v, const std::string& f) {
    if (!(std::isfinite(v) && v > 0)) bad(f, "must be a finite positive number");
  };
  if (samples_per_segment < 2 || samples_per_segment > 1000) bad("samples_per_segment", "must be in [2, 1000]");
  positive(rho.consensus, "rho.consensus");
  if (!(consensus_duration_exponent >= 0 && consensus_duration_exponent <= 3))
    bad("consensus_duration_exponent", "must be in [0, 3]");
  positive(rho.corridor, "rho.corridor");
  for (const BallFamily& f : kBallFamilies) positive(rho.*f.rho, std::string("rho.") + f.name);
  if (!(relaxation > 0 && relaxation < 2)) bad("relaxation", "must be in (0, 2)");
  if (adaptive_rho_interval < 1) bad("adaptive_rho_interval", "must be >= 1");
  if (!(adaptive_rho_mu > 1)) bad("adaptive_rho_mu", "must be > 1");
  if (!(adaptive_rho_tau > 1)) bad("adaptive_rho_tau", "must be > 1");
  positive(adaptive_rho_primal_scale, "adaptive_rho_primal_scale");
  positive(adaptive_rho_dual_abs, "adaptive_rho_dual_abs");
  if (!(std::isfinite(adaptive_rho_dual_rel) && adaptive_rho_dual_rel >= 0))
    bad("adaptive_rho_dual_rel", "must be finite and >= 0");
  positive(stop.gap_rel, "stop.gap_rel");
  positive(stop.gap_abs, "stop.gap_abs");
  if (stop.refine_interval < 0) bad("stop.refine_interval", "must be >= 0 (0: never)");
  positive(stop.refine_violation, "stop.refine_violation");
  if (!(stop.refine_near_corridor >= 0)) bad("stop.refine_near_corridor", "must be >= 0");
  if (!(stop.refine_near_limit >= 0)) bad("stop.refine_near_limit", "must be >= 0");
  if (!(stop.refine_backoff >= 1 && stop.refine_backoff <= 100)) bad("stop.refine_backoff", "must be in [1, 100]");
  if (stop.refine_iterations < 1) bad("stop.refine_iterations", "must be >= 1");
  if (!(stop.refine_tolerance > 0 && stop.refine_tolerance <= 1e-2)) bad("stop.refine_tolerance", "must be in (0, 1e-2]");
  if (stop.refine_rounds < 1) bad("stop.refine_rounds", "must be >= 1");
  if (stop.refine_max_rows < 1) bad("stop.refine_max_rows", "must be >= 1");
  if (!(margin.corridor >= 0 && margin.corridor <= 0.5)) bad("margin.corridor", "must be in [0, 0.5] (m)");
  for (const BallFamily& f : kBallFamilies)
    if (!(margin.*f.margin >= 0 && margin.*f.margin < 0.5)) bad(std::string("margin.") + f.name, "must be in [0, 0.5)");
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
  for (const BallFamily& f : kBallFamilies)
    positive(feasibility.*f.tolerance, std::string("feasibility.") + f.name + "_rel");
}

// ---------------------------------------------------------------------------------------------


// ---------------------------------------------------------------------------------------------

CadmmSolver::CadmmSolver(CadmmSettings settings) : impl_(std::make_unique<Impl>()) {
  settings.validate();
  impl_->st = settings;
  impl_->arena = Impl::Arena(settings.num_threads);
}
CadmmSolver::CadmmSolver(const CadmmSolver& other) : impl_(std::make_unique<Impl>(*other.impl_)) {
  Impl& I = *impl_;
  I.refinement.cache = Impl::copy_dual_cache(other.impl_->refinement.cache);
  for (std::size_t i = 0; i < I.corridors.size(); ++i) I.corridors[i].original = &I.problem.segments[i].corridor;
}
CadmmSolver& CadmmSolver::operator=(const CadmmSolver& other) {
  if (this != &other) *this = CadmmSolver(other);
  return *this;
}
CadmmSolver::~CadmmSolver() = default;
CadmmSolver::CadmmSolver(CadmmSolver&&) noexcept = default;
CadmmSolver& CadmmSolver::operator=(CadmmSolver&&) noexcept = default;

void CadmmSolver::setup(const Problem& problem) {
  const auto t0 = Clock::now();
  Impl& I = *impl_;
  detail::validate_with(problem, [&](int n, const std::function<void(int)>& check) { I.for_each_index(n, check); });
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
    nc.b_posed = ((P.b - P.A * I.origin).array() / norms.array()).matrix().transpose();
    nc.b = nc.b_posed.array() - I.st.margin.corridor;
    // The margin never cuts off the fixed start or goal (their samples could not move).
    for (int r = 0; r < nc.A.rows(); ++r) {
      auto keep = [&](const Vec3& p) { nc.b(r) = std::max(nc.b(r), std::min(nc.b_posed(r), nc.A.row(r).dot(p))); };
      if (i == 0) keep(start.p);
      if (i == N - 1) keep(goal.p);
    }
    nc.gram = nc.A.transpose() * nc.A;
  }
  // Ball radii with the margins, never below the fixed end states' own speed and acceleration
  // (for the derivatives a state fixes, r <= 2).
  for (int f = 0; f < kNumBallFamilies; ++f) {
    const BallFamily& F = kBallFamilies[f];
    const double limit = problem.limits.*F.limit, scale = ipow(I.Tc, F.derivative);
    double radius = limit * (1.0 - I.st.margin.*F.margin);
    if (F.derivative <= 2) {
      const auto end = [&](const State& s) { return (F.derivative == 1 ? s.v : s.a).norm(); };
      radius = std::max(radius, std::min(std::max(end(start), end(goal)), limit));
    }
    I.radius[f] = scale * radius;
    I.radius_posed[f] = scale * limit;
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
  I.reset_chain_factor();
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
  I.reset_refinement();  // a new problem: earlier bounds do not apply
  I.returned_knots.clear();
  I.solved_report.reset();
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
    const bool check = I.info.iterations % I.st.check_interval == 0;
    if (check) I.check_convergence();
    // The penalty adaptation balances the residuals on its own schedule, whatever the stopping
    // test: the iteration does not depend on how (or how often) convergence is tested.
    if (I.info.status == SolverStatus::unsolved && I.st.adaptive_rho &&
        I.info.iterations % I.st.adaptive_rho_interval == 0) {
      if (check || I.scan_residuals()) I.adapt_rho();
    }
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

const CadmmInfo& CadmmSolver::info() const { return impl_->info; }
const CadmmSettings& CadmmSolver::settings() const { return impl_->st; }
int CadmmSolver::num_segments() const { return impl_->N(); }

Trajectory CadmmSolver::trajectory() const { return impl_->rebuilt_trajectory(); }

Trajectory CadmmSolver::iterate_trajectory() const {
  const Impl& I = *impl_;
  std::vector<TrajectoryPiece> pieces(I.N());
  for (int i = 0; i < I.N(); ++i) {
    pieces[i].duration = I.models[i].T;
    pieces[i].coeffs = normalized_to_physical(I.data[i].C, I.models[i].T);
    pieces[i].coeffs.row(0) += I.origin.transpose();
  }
  return Trajectory(std::move(pieces));
}

std::vector<const Polytope*> CadmmSolver::corridors() const { return impl_->corridor_pointers(); }

FeasibilityReport CadmmSolver::feasibility() const {
  const Impl& I = *impl_;
  if (I.solved_report) return *I.solved_report;  // the stop's own dense check of this trajectory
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
  CadmmSolver solver(settings);
  solver.setup(problem);
  return solver.solve();
}

}  // namespace atrs

