#pragma once
// Consensus-ADMM (CADMM) trajectory optimizer over a chain of quintic segments: the fixed-structure
// "TOP" baseline of the ATRS paper (Sec. III-A), with a step-wise API and a re-split operation.
//
// Problem (sampled at K times tau_k = k/(K-1), k = 0..K-1, of every segment):
//   min   sum_i  int_0^{T_i} ||p_i'''(t)||^2 dt
//   s.t.  E B_i c_i = E [z_{i-1}; z_i]          consensus on [p, v, a] at both ends of segment i
//         A_i p_i(t_k) <= b_i                   corridor rows (normalized to ||a_r|| = 1)
//         ||v_i(t_k)|| <= v_max, ||a_i(t_k)|| <= a_max
//   z_0 = start, z_N = goal are fixed; z_1..z_{N-1} are free consensus variables.
// E = diag(1, T_c, T_c^2) on (p, v, a) puts every residual in metres (T_c = time_scale).
// Constraint rows are written G_i c_i = s_i, s_i in C_i (half-lines and balls).
//
// Scaled-form ADMM (Boyd et al. 2011, Sec. 3.1.1), per iteration k:
//   x:  c_i = argmin c'Q_i c + rho_z/2 ||E(B_i c - z~_i + u_i)||^2 + sum_f rho_f/2 ||G_f c - s_f + w_f||^2
//       = M_i^{-1} [rho_z (EB_i)'(E z~_i - u_i) + sum_f rho_f G_f'(s_f - w_f)]     (per segment)
//   z:  z_j = mean of the two neighbours' (E B c + u) at knot j;  s_f = Proj_{C_f}(G_f c + w_f)
//   u:  u_i += E B_i c_i - E z~_i;   w_f += G_f c - s_f
// M_i = 2Q_i + rho_z (EB)'(EB) + sum_f rho_f G_f'G_f is factorized at setup and only when a split
// or a penalty change touches segment i. Because every sample of a segment shares corridor A_i,
// M_i = H0 (x) I_3 + H_p (x) A_i'A_i decouples into three 6x6 systems in the eigenbasis of A_i'A_i.
//
// Residuals (Boyd Sec. 3.3): r = A x + B z - c stacked over all rows; d = rho A'B (z^{k+1} - z^k).
// They drive the adaptive penalty (OSQP's balance rule against fixed scales, see CadmmSettings)
// and the per-segment metrics; they are not the stopping test.
//
// Returned trajectory: the quintics through the consensus knots, C^_i = (E B_i)^{-1} E z~_i. With
// consensus on p, v, a at both ends the knots determine every segment, so the returned trajectory
// is continuous by construction (to round-off) and meets start and goal exactly.
//
// Stopping test (checked every check_interval iterations): stop with "solved" only when
//   (1) the rebuilt trajectory is densely feasible within settings.feasibility (the success
//       tolerances; checked at dense_samples per segment, after a cheap pre-test at the K
//       constraint samples), and
//   (2) its energy J^ is certified within stop.gap_rel of the optimum of the sampled problem as
//       posed:  J^ - L <= gap_rel L + gap_abs,  where L is a Lagrangian lower bound on that optimum.
// The bound dualizes only the constraint rows, with the ADMM's own multipliers lambda = rho w
// (w >= 0 on half-lines and radial on balls by construction, so lambda is dual feasible), and keeps
// continuity and the fixed ends exact:
//   L(lambda) = min_{z_1..z_{N-1}} sum_i [ J_i(z~_i) + lambda_i' G_i C_i(z~_i) ] - sum_i sigma_{C_i}(lambda_i)
// with sigma the support function of the posed sets (half-line: lambda b, ball: r ||lambda||) and
// C_i(z~_i) the quintic through the knots. The minimum is a block-tridiagonal SPD system in the
// knots (3 x 3 blocks per axis, O(N)): weak duality makes L <= p* for any such lambda, and L -> p*
// as lambda -> lambda*. So (2) cannot hold at more than gap_rel above the optimum, whatever the
// ADMM's state (docs/BENCHMARKS.md, "Stopping and success").
// Dual refinement (cadmm_dual.cpp): the ADMM's multipliers converge far more slowly than its
// primal, so the bound is also maximized over lambda >= 0 on a working set of rows (near-active
// rows of the rebuilt trajectory, grown by cutting planes: rows the QP's solution violates), by
// solving the knot QP on that set with a primal-dual interior-point method whose Newton systems
// are block tridiagonal (O(N) per step); corridor faces are linear rows, speed and acceleration
// balls second-order cones (Nesterov-Todd scaling). Any dual-feasible lambda gives a valid bound,
// and the best one since the last setup or split is kept (the working rows of the segments a split
// leaves alone are kept too: they depend only on those segments). Once a refinement's cutting
// planes close (its QP solution violates no row or ball) and its interior point meets
// stop.refine_tolerance, its bound is the sampled problem's optimum up to that tolerance: no
// later refinement could raise it, so none runs until the next setup or split (closed but
// stopped by the interior point's iteration cap: the interval grows by stop.refine_backoff).
// A working set whose QP the interior point certifies infeasible (a Farkas certificate from its
// multipliers) makes the sampled problem infeasible too: no refinement runs on that structure
// again, and the solve goes on (a split can make it feasible).
// The QP's solution is the optimum of the
// working-set problem and a second candidate trajectory (stop.polish, on by default, like OSQP's
// polishing): the test and the returned trajectory use whichever candidate is densely feasible
// and lower. The ADMM's part is then to identify the active rows, which it does in tens of
// iterations, while its own iterate needs hundreds to reach 1 % of the optimum
// (docs/BENCHMARKS.md, "Polishing"). The refinement is a sequential O(N) solve; with polish off
// the stop waits for the ADMM's rebuilt trajectory, for studies of the parallel iteration alone.
// Constraint margins (settings.margin) tighten the sets the ADMM projects onto, so that the
// optimum's inter-sample overshoot stays within the success tolerances; the certificate is still
// computed against the sets as posed, so it bounds the gap to the user's problem.
// Every loop over segments is a oneTBB parallel_for whose body writes only its own segment; all
// reductions run sequentially in segment order, so results do not depend on the thread count.
// The refinement's interior point keeps the same rule on large working sets (knot_qp.hpp).

#include <memory>
#include <string>
#include <vector>

#include "atrs/solver/feasibility.hpp"
#include "atrs/solver/problem.hpp"
#include "atrs/solver/trajectory.hpp"

namespace atrs {

/// ADMM penalty parameters, one per constraint family. The energy inside the ADMM is scaled by
/// T_c^5, so these are dimensionless; defaults chosen by measurement under the certified stop
/// with the ADMM alone (docs/BENCHMARKS.md, "Penalty defaults").
struct Penalties {
  double consensus = 3.0;      ///< rho_z for the p/v/a consensus rows, > 0
  double corridor = 0.7;       ///< rho for corridor half-space rows, > 0
  double velocity = 0.7;       ///< rho for velocity-ball rows, > 0
  double acceleration = 0.7;   ///< rho for acceleration-ball rows, > 0
};

/// Certified stopping test (header comment, "Stopping test").
struct StoppingCriteria {
  double gap_rel = 1e-2;   ///< certified relative gap (J^ - L) / L to the sampled optimum, > 0
  double gap_abs = 1e-6;   ///< absolute slack of the gap test (m^2/s^5), for near-zero optima, > 0
  /// Dual refinement of the bound (cadmm_dual.cpp): at a check at least refine_interval
  /// iterations after the last one (0: never), when a stop is possible: with polish, whenever the
  /// rebuilt trajectory is infeasible or the gap open; without, once its sampled violation is
  /// below refine_violation times its tolerance and the gap is open. The working set starts with
  /// the rows within refine_near_corridor (m) of a corridor face or refine_near_limit (relative)
  /// of a limit (a ball, as a cone), and those with a positive ADMM multiplier.
  int refine_interval = 25;           ///< >= 0
  double refine_violation = 10.0;     ///< > 0
  double refine_near_corridor = 1.0;  ///< m, >= 0
  double refine_near_limit = 0.1;     ///< -, >= 0
  double refine_backoff = 2.0;        ///< the interval is multiplied by this after a refinement whose cuts close short of
                                      ///< refine_tolerance (one that meets it ends the refinements until setup or a split), >= 1
  int refine_iterations = 100;        ///< interior-point iterations per cutting-plane round (at most; it stops
                                      ///< on convergence, typically 10-30), >= 1
  /// Interior-point convergence of the closing solve, relative to the working set's optimum
  /// (complementarity, dual residual; the earlier cutting-plane rounds stop at 1e-3 of the
  /// rebuilt energy) and absolute in normalized units (primal residual). The bound is then within
  /// about this fraction of the working set's best, far inside gap_rel. With polish the QP's solution is a
  /// candidate trajectory and min(refine_tolerance, 1e-9) applies. (0, 1e-2]
  double refine_tolerance = 1e-6;
  int refine_rounds = 8;              ///< cutting-plane rounds (rows and balls violated by the QP's solution added), >= 1
  int refine_max_rows = 100000;       ///< skip the refinement above this many rows and balls (~250 bytes each), >= 1
  /// Polishing: the refinement's QP solution is also a candidate trajectory (quintics through
  /// knots, so continuous); the test and the returned trajectory use whichever candidate is
  /// densely feasible and lower (header comment). false: the stop waits for the ADMM's own
  /// rebuilt trajectory (what studies of the parallel iteration itself want).
  bool polish = true;

  /// f(name, field) for every field: the settings' JSON keys stop.<name> (json_io) come from
  /// here, so a new criterion is its field, its line below and its step in cadmm_stopping.cpp.
  template <typename Self, typename F>
  static void for_each_field(Self& s, F&& f) {
    f("gap_rel", s.gap_rel);
    f("gap_abs", s.gap_abs);
    f("refine_interval", s.refine_interval);
    f("refine_violation", s.refine_violation);
    f("refine_near_corridor", s.refine_near_corridor);
    f("refine_near_limit", s.refine_near_limit);
    f("refine_backoff", s.refine_backoff);
    f("refine_iterations", s.refine_iterations);
    f("refine_tolerance", s.refine_tolerance);
    f("refine_rounds", s.refine_rounds);
    f("refine_max_rows", s.refine_max_rows);
    f("polish", s.polish);
  }
};

/// Tightening of the constraint sets the ADMM projects onto (the certificate and the success
/// check use the sets as posed). Chosen by measurement (docs/BENCHMARKS.md, "Stopping and
/// success").
struct ConstraintMargins {
  double corridor = 0.0;      ///< m, every corridor face moved inwards by this, [0, 0.5]
  double velocity = 0.0;      ///< relative: the speed ball radius is v_max (1 - velocity), [0, 0.5)
  double acceleration = 0.0;  ///< relative: the acceleration ball radius is a_max (1 - acceleration), [0, 0.5)
};

/// The ball constraint families  ||d^r p_i(t_k) / dt^r|| <= limit (1 - margin)  at the K samples,
/// as data: each entry names where its limit, penalty, margin, success tolerance and dense-check
/// field live in the structs above. Every part of the solver loops over this table: the ADMM's
/// slacks and ball projections, the x-update matrix, the Lagrangian bound and its support
/// function, the certificate's second-order cones, the candidate check, the split's warm start,
/// the adaptive penalty, the settings' validation and JSON keys (rho.<name>, margin.<name>,
/// feasibility.<name>_rel), the problem's limits.<limit_key> and check_feasibility. A new family
/// (a jerk limit, r = 3) is one entry here plus its fields in Limits, Penalties,
/// ConstraintMargins and the feasibility structs. The corridor is the one half-space family.
struct BallFamily {
  const char* name;       ///< "velocity"
  const char* limit_key;  ///< "v_max": its field in a problem's "limits"
  const char* label;      ///< "v": in FeasibilityReport::to_string, with `unit`
  const char* unit;       ///< "m/s"
  int derivative;         ///< r in 1..3 (<= 2: continuous at the knots, fixed at the chain's ends)
  double Limits::*limit;
  double Penalties::*rho;
  double ConstraintMargins::*margin;
  double FeasibilityTolerances::*tolerance;  ///< relative to the limit
  double FeasibilityReport::*excess;         ///< physical units above the limit
};
inline constexpr BallFamily kBallFamilies[] = {
    {"velocity", "v_max", "v", "m/s", 1, &Limits::v_max, &Penalties::velocity, &ConstraintMargins::velocity,
     &FeasibilityTolerances::velocity_rel, &FeasibilityReport::max_velocity_excess},
    {"acceleration", "a_max", "a", "m/s^2", 2, &Limits::a_max, &Penalties::acceleration,
     &ConstraintMargins::acceleration, &FeasibilityTolerances::acceleration_rel,
     &FeasibilityReport::max_acceleration_excess},
};
inline constexpr int kNumBallFamilies = static_cast<int>(sizeof kBallFamilies / sizeof kBallFamilies[0]);
/// The families the per-segment metrics (SegmentMetrics) name.
inline constexpr int kVelocityFamily = 0, kAccelerationFamily = 1;

struct CadmmSettings {
  int samples_per_segment = 10;     ///< K constraint samples per segment, endpoints included, [2, 1000]
  Penalties rho;                    ///< initial penalties
  /// q in the per-segment consensus penalty rho_i = rho.consensus (T_c / T_i)^q: short, stiff
  /// segments get a stiffer consensus; z is then the rho-weighted average at each knot. [0, 3]
  double consensus_duration_exponent = 1.0;
  double relaxation = 1.8;          ///< over-relaxation alpha (Boyd 3.4.3), in (0, 2)
  bool adaptive_rho = true;         ///< rescale all penalties by sqrt((r/s_p)/(d/s_d)) (OSQP rule)
  int adaptive_rho_interval = 25;   ///< iterations between adaptive-rho checks, >= 1
  double adaptive_rho_mu = 5.0;     ///< act only when that factor leaves [1/mu, mu], > 1
  double adaptive_rho_tau = 2.0;    ///< and change rho by at most this factor per update, > 1
  /// Balance scales of the adaptive-rho rule: s_p for ||r||_inf (m), and per segment
  /// s_d = dual_abs + dual_rel ||A_i'y_i||_inf for ||d_i||_inf: they set when the penalties
  /// move, not when the solve stops (the certified test does). > 0 (rel >= 0).
  double adaptive_rho_primal_scale = 5e-4;
  double adaptive_rho_dual_abs = 1e-4;
  double adaptive_rho_dual_rel = 2e-2;
  StoppingCriteria stop;            ///< certified stopping test (see the header comment)
  ConstraintMargins margin;         ///< tightening of the sampled constraints against inter-sample overshoot
  int max_iterations = 2000;        ///< iteration cap of solve(), >= 1
  double time_limit = 0.0;          ///< wall-time budget (s) of step()/solve() calls summed; <= 0: none
  int check_interval = 5;           ///< test the stopping criteria every this many iterations, >= 1
  double time_scale = 0.0;          ///< T_c (s) in E = diag(1, T_c, T_c^2); <= 0: mean initial T_i
  int num_threads = 0;              ///< oneTBB worker count; 0 = all hardware threads
  int parallel_grain = 8;           ///< segments per TBB task; chains shorter than this run serially
  int history_length = 8;           ///< length of the per-segment log10(eps_i) history, >= 2
  double divergence_threshold = 1e6;   ///< primal residual (m) above which the solve is "diverged"
  int dense_samples = 100;          ///< samples per segment of the dense feasibility report, [2, 100000]
  FeasibilityTolerances feasibility;  ///< success requires the dense report within these

  /// Throws std::invalid_argument naming the bad field.
  void validate() const;

  /// A preset for *short tight* problems (front-end durations at 0.9 v_max): the defaults with the
  /// adaptive-rho band [1/2, 2], changes of up to x5 every 50 iterations and rho 3 / 1. ADMM alone
  /// it needs fewer iterations than the defaults on short tight chains (148 against 162) and more
  /// on medium and long ones (Map A: 345 / 510 against 220 / 270) and on generous durations; with
  /// polishing both stop at the first refinement. configs/solver_tight.json holds the same settings
  /// (a test keeps them equal); docs/BENCHMARKS.md, "Penalty defaults" and "The fixed structure
  /// in each regime".
  static CadmmSettings tight_durations();

  /// The defaults without polishing (stop.polish = false): the solve stops when the ADMM's own
  /// rebuilt trajectory is certified, so iteration counts measure the parallel iteration. The
  /// re-splitting MDP, training and `atrs evaluate` use these: with polishing the fixed structure
  /// stops at the first refinement on almost every instance (docs/BENCHMARKS.md, "Polishing"),
  /// and there is nothing left for a split to gain.
  static CadmmSettings admm_only();
};

enum class SolverStatus {
  unsolved,        ///< set up, stopping criteria not (yet) met, iterations remain
  solved,          ///< stopping criteria met
  max_iterations,  ///< iteration cap reached without meeting the stopping criteria
  diverged,        ///< residual non-finite or primal residual above divergence_threshold
  time_limit,      ///< settings.time_limit of solve time spent without meeting the stopping criteria
};
const char* to_string(SolverStatus s);

struct CadmmInfo {
  SolverStatus status = SolverStatus::unsolved;
  int iterations = 0;          ///< ADMM iterations run so far (all calls to step())
  int num_segments = 0;        ///< current segment count (grows with splits)
  int num_splits = 0;
  double primal_residual = 0;  ///< ||r||_inf (m) of the ADMM iterate, last check
  double dual_residual = 0;    ///< ||d_i||_inf of the segment most out of balance (adaptive-rho scale)
  // Certificate of the last check (header comment, "Stopping test"):
  double energy = 0;           ///< J^: jerk energy of the rebuilt (returned) trajectory (m^2/s^5)
  double lower_bound = 0;      ///< L: Lagrangian lower bound on the sampled problem's optimum
  double relative_gap = 0;     ///< (J^ - L) / max(L, gap_abs); an upper bound on J^'s suboptimality
  double sample_violation = 0; ///< worst violation of the rebuilt trajectory at the K samples, as a
                               ///< fraction of its success tolerance (<= 1: within)
  int dense_checks = 0;        ///< dense feasibility checks run by the stopping test
  int refinements = 0;         ///< dual refinements run (StoppingCriteria::refine_interval)
  int refine_rounds = 0;       ///< their cutting-plane rounds, over all refinements
  int refine_iterations = 0;   ///< their interior-point iterations, over all rounds
  int refine_rows = 0;         ///< rows and balls in the working set of the last refinement
  bool refined = false;        ///< the returned trajectory is the refinement's QP solution (stop.polish)
  bool infeasible = false;     ///< a refinement certified the current structure's sampled problem infeasible
                               ///< (header comment, "Dual refinement"): no success without a split; reset by one
  Penalties rho;               ///< current penalties
  double setup_time = 0;       ///< s, setup() including factorization
  double solve_time = 0;       ///< s, spent in step() and split() so far
  double refine_time = 0;      ///< s, of solve_time spent in the dual refinements (`refinements`)
  std::string message;         ///< why it diverged
};

/// Per-segment solver state, the observation the re-splitting policy builds on.
struct SegmentMetrics {
  double primal_residual = 0;    ///< ||r^p_i||: consensus residual E(B c_i - z~_i) (m)
  double constraint_residual = 0;///< ||G c_i - s_i|| (m)
  double dual_residual = 0;      ///< ||r^d_i||: segment block of rho A'B(z^{k+1} - z^k)
  double epsilon = 0;            ///< eps_i = ||r^p_i||^2 + ||r^d_i||^2
  double dual_norm = 0;          ///< ||y_i|| = rho_z ||u_i||, the continuity duals
  double energy = 0;             ///< J_i = int ||jerk||^2 over the segment (current c_i)
  double duration = 0;           ///< T_i (s)
  double left_residual = 0;      ///< ||r^p|| restricted to the left knot (m)
  double right_residual = 0;     ///< ||r^p|| restricted to the right knot (m)
  /// The ADMM's constraint multipliers lambda = rho w of the segment (internal units), summed over
  /// its samples: corridor rows (>= 0), and the norms of the velocity and acceleration ones. Zero
  /// where nothing binds; not part of the policy's observation (diagnostics, atrs_bench_split).
  double corridor_multiplier = 0, velocity_multiplier = 0, acceleration_multiplier = 0;
  /// How tight the segment's duration is, from the current iterate c_i (the x-update's polynomial
  /// at its K samples, before projection), as fractions of the limits the solver enforces (v_max
  /// and a_max less their margins): the peak sampled speed and acceleration (>= 1 where the limit
  /// binds; transient iterates overshoot), and the mean speed: the distance between the segment's
  /// two consensus knots over T_i (a property of the structure: about the front end's cruise
  /// speed factor where the segment cruises).
  double peak_speed_ratio = 0, peak_acceleration_ratio = 0, mean_speed_ratio = 0;
  double speed_up_time = 0;      ///< v_max / a_max (s) of those limits, the same for every segment
  std::vector<double> log_epsilon_history;  ///< last history_length values of log10(eps_i), oldest first
};

/// Re-split of one segment (docs/METHOD.md, section 2).
struct SplitAction {
  int segment = 0;            ///< index of the segment to split
  double spatial_ratio = 0.5; ///< r_s in [0.1, 0.9]: new knot at this fraction of the arc length
  double time_ratio = 0.5;    ///< r_t in [0.1, 0.9]: left duration share
  double inflation = 0.0;     ///< eta in [0, 0.3]: total duration grows by (1 + eta)
};

struct CadmmResult {
  CadmmInfo info;
  Trajectory trajectory;
  FeasibilityReport feasibility;
  bool success = false;  ///< status == solved AND the dense report within settings.feasibility
};

class CadmmSolver {
 public:
  explicit CadmmSolver(CadmmSettings settings = {});
  ~CadmmSolver();
  CadmmSolver(CadmmSolver&&) noexcept;
  CadmmSolver& operator=(CadmmSolver&&) noexcept;
  /// A deep copy of the whole state (iterates, duals, penalties, refinement cache, history): the
  /// copy continues exactly as the original would (same iterations, same result), independently.
  /// Used for counterfactual rollouts ("what if this split had not been made").
  CadmmSolver(const CadmmSolver& other);
  CadmmSolver& operator=(const CadmmSolver& other);

  /// Validates (throws ProblemError / std::invalid_argument naming the field), builds and
  /// factorizes every segment, warm-starts the knots from the problem's front-end knots.
  void setup(const Problem& problem);

  /// Runs up to k iterations; stops early once solved, diverged or out of time. Returns the status.
  SolverStatus step(int k = 1);
  /// Runs to termination (solved, max_iterations, diverged or time_limit) and returns the full result.
  CadmmResult solve();

  /// Splits one segment; only the two new segments are factorized, all other state is kept.
  /// Throws std::invalid_argument on an out-of-range segment or ratio.
  void split(const SplitAction& action);
  /// Normalized time in [0.05, 0.95] of the point at the fraction spatial_ratio of segment's
  /// current arc length (where split() puts the new knot). A split with time_ratio equal to this
  /// and no inflation keeps the trajectory (and, through the dual warm start, a converged chain)
  /// as it is.
  double split_time_fraction(int segment, double spatial_ratio) const;

  const CadmmInfo& info() const;
  const CadmmSettings& settings() const;
  int num_segments() const;
  /// Metrics of every segment after the last iteration (computed at every iteration).
  const std::vector<SegmentMetrics>& segment_metrics() const;
  /// Current trajectory: the quintics through the consensus knots (continuous by construction).
  Trajectory trajectory() const;
  /// The ADMM x-iterate (each segment's own coefficients; continuous only at convergence).
  Trajectory iterate_trajectory() const;
  /// Corridor of each current segment (split halves share their parent's corridor).
  std::vector<const Polytope*> corridors() const;
  FeasibilityReport feasibility() const;
  /// Result at the current iterate (status as is).
  CadmmResult result() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

/// Convenience: set up and solve. A bad problem or settings throws, as setup() does
/// (ProblemError / std::invalid_argument naming the field): an error, not a status.
CadmmResult solve_problem(const Problem& problem, const CadmmSettings& settings = {});

}  // namespace atrs
