#pragma once
// The re-splitting MDP around the CADMM solver (paper Sec. III-B to III-D; docs/METHOD.md, section 3).
// Torch-free: the networks and TD3 live in atrs_rl; this part is shared with deployment.
//
// Every segment is an agent with the same policy. A decision step runs `decision_interval` ADMM
// iterations, then every segment observes the paper's 11 features
//   local  [log10 eps_i, log10 ||y_i||, Jbar_i = log10(J_i / T_i), tanh(k_slope), T_i, delta_i]
//   global [log10 max eps, log10 max ||y||, max Jbar, log10 mean eps, N / N_max]
// and, with EnvSettings::observation = extended (the default; a departure from the paper,
// docs/METHOD.md, section 3), 5 more that say how tight the durations are:
//   local  [s_i = mean speed / v_max (knot-to-knot distance / T_i), v_i = peak sampled speed / v_max]
//   global [max_i s_i, max_i v_i, tau = (sum_i s_i T_i + v_max / a_max) / sum_i T_i]
// (SegmentMetrics::mean_speed_ratio / peak_speed_ratio / speed_up_time, each clipped to [0, 4]).
// tau is the time tightness of the chain: the minimum rest-to-rest time over its knot-to-knot
// length L at the limits, L / v_max + v_max / a_max, over its total duration. It is a property of
// the structure, about the front end's cruise speed factor whatever the chain's length (Map A
// chains as generated, 20 short, 20 medium and 10 long per factor: 0.60-0.62 at speed factor 0.6,
// 0.77-0.80 at 0.8, 0.83-0.89 at 0.9, 0.90-0.99 at 1.0; short chains lowest, since their profile
// spends longest accelerating at half a_max). The converged solution moves
// its knots so that its middle segments run faster than the cruise speed (s_i up to 0.9 at speed
// factor 0.6) and early iterates overshoot, so s_i and v_i say where the limit binds now, not the
// regime. With observation = paper the 5 entries are 0, and the networks read only the first 11
// (networks.hpp).
// with k_slope the least-squares slope of the segment's log10(eps) history per decision interval
// (slope per iteration x decision_interval) and delta_i = tanh(log10 eps_right - log10 eps_left)
// (the paper writes tanh(eps_right - eps_left); raw residuals of 1e-6..1e-2 would make that
// feature constant, so the log difference is used), eps_left/right = squared boundary residuals.
// Actions a_i in [-1, 1]^4 = [gate, ratio, bias, inflation] map to r_s = 0.4 a_ratio + 0.5,
// r_t = clip(r_s + 0.2 a_bias, 0.1, 0.9), eta = max(0, 0.3 a_inf). The paper's r_s inside r_t is
// the neutral time split under constant speed; with time_ratio_from_arc (default) the neutral is
// the actual time fraction tau(r_s) at which the segment's polynomial reaches the arc-length point
// r_s, so that a_bias = 0 and a_inf <= 0 split without changing the trajectory (and the solver's
// dual warm start then keeps a converged chain converged: a split only perturbs by what it
// changes). Measured: docs/BENCHMARKS.md. Election: at most one split per
// step, the highest gate above gate_threshold (ties: lowest index) among the segments whose
// children would both last at least min_split_duration.
// Reward of agent i: r = r_prog - lambda2 + r_term + [i split] r_act with
//   r_prog = lambda1 (log10 max eps before - after),
//   r_term = -R_fail on failure; on success 0.5 R_conv if N >= N_max, else R_conv + lambda3 (K_base - K),
//   r_act  = -lambda4 - lambda5 |Jbar_left - Jbar_right| - lambda6 eta - lambda7 max(0, delta_i (a_ratio + a_bias)) zeta,
// where the guidance term penalizes moving the split point towards the side with the larger
// residual, as the paper's text describes (its printed formula has the opposite sign).

#include <array>
#include <optional>
#include <string>
#include <vector>

#include "atrs/solver/cadmm.hpp"

namespace atrs::rl {

constexpr int kObsDim = 16;       ///< entries of an Observation (ObsIndex)
constexpr int kPaperObsDim = 11;  ///< the paper's features, the first entries
constexpr int kActDim = 4;
using Observation = std::array<float, kObsDim>;
using Action = std::array<float, kActDim>;

/// Entries of an Observation (header comment).
enum ObsIndex : int {
  kObsLogEps = 0,           ///< log10 eps_i
  kObsLogDualNorm,          ///< log10 ||y_i||
  kObsEnergyDensity,        ///< log10(J_i / T_i)
  kObsEpsSlope,             ///< tanh(slope of the log10 eps_i history per decision interval)
  kObsDuration,             ///< T_i (s)
  kObsBoundaryBalance,      ///< tanh(log10 eps_right - log10 eps_left)
  kObsLogMaxEps,            ///< log10 max_i eps_i
  kObsLogMaxDualNorm,       ///< log10 max_i ||y_i||
  kObsMaxEnergyDensity,     ///< max_i log10(J_i / T_i)
  kObsLogMeanEps,           ///< log10 mean_i eps_i
  kObsFill,                 ///< N / N_max
  kObsMeanSpeedRatio,       ///< extended: mean speed / v_max of the segment (knot distance / T_i)
  kObsPeakSpeedRatio,       ///< extended: peak sampled speed / v_max of the segment
  kObsMaxMeanSpeedRatio,    ///< extended: max over the chain of kObsMeanSpeedRatio
  kObsMaxPeakSpeedRatio,    ///< extended: max over the chain of kObsPeakSpeedRatio
  kObsTimeTightness,        ///< extended: the chain's minimum rest-to-rest time at the limits / its duration
};
static_assert(kObsTimeTightness + 1 == kObsDim, "ObsIndex covers the observation");

/// Which features an observation carries (header comment).
enum class ObservationSet {
  paper,     ///< the paper's 11; entries kPaperObsDim.. are 0
  extended,  ///< the 11 and the 5 duration-tightness entries
};
const char* to_string(ObservationSet s);
/// "paper" or "extended"; throws std::invalid_argument naming `field` otherwise.
ObservationSet observation_set_from_string(const std::string& s, const std::string& field);

/// Entries of an Action, each in [-1, 1] (header comment).
enum ActIndex : int {
  kActGate = 0,   ///< split bid: a split needs gate > EnvSettings::gate_threshold
  kActRatio,      ///< spatial ratio r_s = 0.4 a + 0.5
  kActBias,       ///< time-ratio offset 0.2 a
  kActInflation,  ///< eta = max(0, 0.3 a)
};
static_assert(kActInflation + 1 == kActDim, "ActIndex covers the action");

/// The action that never splits (gate -1, neutral ratio and bias, no inflation).
constexpr Action kNoSplitAction = {-1.0f, 0.0f, 0.0f, -1.0f};

/// Defaults re-derived for the certified stop (docs/BENCHMARKS.md, "Training"): with counterfactual
/// credit a split earns the fraction of K_base it saves, so the split agent's immediate terms are
/// small against that (a split must save 2 % of K_base to pay; eta = 0.3 costs 1.5 %).
struct RewardWeights {
  double progress = 1.0;          ///< lambda1, per decade of max eps reduction
  double step = 0.05;             ///< lambda2, per decision step
  double iteration_bonus = 0.01;  ///< lambda3, per iteration saved against K_base
  double split = 0.02;            ///< lambda4, per split
  double balance = 0.01;          ///< lambda5, per decade of |Jbar_left - Jbar_right|
  double inflation = 0.05;        ///< lambda6, per unit of eta
  double guidance = 0.05;         ///< lambda7, consistency guidance weight
  double success = 5.0;           ///< R_conv
  double failure = 5.0;           ///< R_fail
};

struct EnvSettings {
  CadmmSettings solver = CadmmSettings::admm_only();  ///< solver settings (max_iterations is the episode
                                                     ///< budget); no polishing: the ADMM is what splits act on
  int decision_interval = 20;       ///< ADMM iterations per decision step, >= 1
  double gate_threshold = 0.3;      ///< delta_gate
  double n_max_factor = 1.5;        ///< soft budget N_max = ceil(n_max_factor * N_0), >= 1
  double hard_cap_factor = 2.0;     ///< no split once N >= ceil(hard_cap_factor * N_max)
  bool time_ratio_from_arc = true;  ///< neutral time ratio = the time fraction of the arc-length
                                    ///< point (CadmmSolver::split_time_fraction); false: r_s as in
                                    ///< the paper's formula (exact only at constant speed)
  double min_split_duration = 0.1;  ///< (s) a segment is not split if a child would be shorter: the
                                    ///< x-update scales like T^-5, so tiny segments are ill-conditioned
  /// No split while the chain's time tightness tau (header comment) is below this, in [0, 4]; 0 =
  /// regardless of it. The policy is then not asked (run_episode, Planner): durations well short of
  /// the limits are the regime where no split pays (docs/METHOD.md, section 3).
  double min_time_tightness = 0.0;
  /// With polishing on (solver.stop.polish, refine_interval > 0): no split of a structure (the
  /// chain as set up or as last split) before refine_interval iterations have run on it, i.e.
  /// before the certificate has had its first refinement on it. Polished, the fixed structure is
  /// certified at that first refinement on most chains, at the limit too; a split before it
  /// throws that away and starts the wait again (docs/BENCHMARKS.md, "One policy in every
  /// regime"). No effect on the ADMM alone, where training runs.
  bool split_after_refinement = true;
  /// Where the certificate has proved the current structure infeasible (CadmmInfo::infeasible: no
  /// success is possible without a split) and the actions elect no split, split as the blind rule
  /// does instead: the longest eligible segment at its arc-length midpoint, inflated by 0.3 (the
  /// shipped policy's teacher, configs/train_policy.json). Off by default and in training; the
  /// learned policy's deployment and evaluation turn it on (docs/METHOD.md, section 3).
  bool split_if_infeasible = false;
  ObservationSet observation = ObservationSet::extended;  ///< features observed (header comment)
  RewardWeights reward;

  /// Throws std::invalid_argument naming the bad field.
  void validate() const;
};

/// Decoded split action of one agent.
struct SplitParams {
  double spatial_ratio = 0.5, time_ratio = 0.5, inflation = 0.0;
  double time_offset = 0.0;  ///< 0.2 a_bias: time_ratio = clip(neutral + time_offset, 0.1, 0.9)
};
SplitParams decode_action(const Action& a);
/// Index of the elected agent (highest gate > threshold, lowest index on ties), or none.
std::optional<int> elect(const std::vector<Action>& actions, double gate_threshold);

/// Observations of every segment from the solver's metrics (pure function, see the header).
std::vector<Observation> build_observations(const std::vector<SegmentMetrics>& metrics, int n_max,
                                            int decision_interval,
                                            ObservationSet set = ObservationSet::extended);

/// The chain's time tightness tau = (sum_i s_i T_i + v_max / a_max) / sum_i T_i (header comment),
/// in [0, 4]; 0 for an empty chain. The same value as the observation's kObsTimeTightness.
double time_tightness(const std::vector<SegmentMetrics>& metrics);

/// Least-squares slope of y over x = 0, 1, ..., n-1 (0 for fewer than two points).
double history_slope(const std::vector<double>& y);

struct StepResult {
  std::vector<float> rewards;          ///< one per agent of the step (indexed as the actions)
  std::vector<int> next_index;         ///< agent i's segment in the next observation (split: the
                                       ///< child with the larger residual)
  std::optional<int> split;            ///< the elected agent, if a split happened
  double split_reward = 0;             ///< r_act of the elected agent (included in its reward)
  bool done = false;
  bool success = false;
};

/// How an episode ends.
struct Outcome {
  int iterations = 0;
  bool success = false;
};

/// One solver run on one problem instance, stepped by decisions. Copyable: a copy continues
/// independently and exactly as the original would (counterfactual rollouts in training).
class ResplitEnv {
 public:
  /// k_base: iterations the fixed structure needs on this instance (its cap if it fails).
  ResplitEnv(const Problem& problem, int k_base, EnvSettings settings = {});

  const std::vector<Observation>& observations() const { return obs_; }
  /// Whether a split can happen at this step: the episode runs, N is below the hard cap, the
  /// chain's time tightness is at least EnvSettings::min_time_tightness, and (polished, with
  /// EnvSettings::split_after_refinement) the structure has had its first refinement. When false, step()
  /// ignores the actions, so a caller need not compute them.
  bool splits_allowed() const;
  int num_segments() const { return solver_.num_segments(); }
  int n_max() const { return n_max_; }
  int iterations() const { return solver_.info().iterations; }
  bool done() const { return done_; }
  const CadmmSolver& solver() const { return solver_; }

  /// Applies the actions (one per current segment), runs one decision interval, returns rewards.
  /// `guidance_decay` is zeta(k) in [0, 1]. Throws std::invalid_argument on a size mismatch.
  StepResult step(const std::vector<Action>& actions, double guidance_decay = 0.0);
  /// The agent step() would elect for these actions (eligibility and election as in step()), or
  /// none. Throws std::invalid_argument on a size mismatch.
  std::optional<int> elected(const std::vector<Action>& actions) const;
  /// The episode's outcome if no split were made from now on, computed on a copy (this env is
  /// unchanged). On a finished episode: its own outcome.
  Outcome continue_without_splits() const;
  /// Outcome so far (final once done()).
  Outcome outcome() const;

 private:
  void observe();
  SplitParams resolve(int segment, const Action& a) const;
  /// Election with the resolved parameters of the agents above the gate (params[j] set for those).
  std::optional<int> elect_eligible(const std::vector<Action>& actions, std::vector<SplitParams>& params) const;
  bool success_ = false;
  EnvSettings st_;
  CadmmSolver solver_;
  int k_base_ = 0;
  int n_max_ = 0;
  int structure_since_ = 0;  ///< iteration at which the current structure was set up or split
  bool done_ = false;
  std::vector<Observation> obs_;
};

}  // namespace atrs::rl
