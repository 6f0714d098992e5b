#pragma once
// Evaluation of re-splitting methods: every method on every instance, the same env settings (solver,
// decision cadence, budget) for all, one ResplitEnv episode per (instance, method) run.
//
// Methods: top (fixed structure), heuristic (largest residual, 0.5 / 0.5, no inflation), rule
// (rl::RulePolicy of EvaluationSettings::rule: the trainer's demonstration teacher), atrs (the
// TorchScript policy) and atrs-noinflation (the same policy with its inflation head forced to 0:
// the ablation). Run j = item * methods + method. Runs are made one after another on the calling
// thread by default, so that wall times compare like with like; jobs > 1 makes that many at once,
// each on its own thread with its own copy of the policy, with the same results. Under mpirun the
// runs are dealt round robin to the ranks and rank 0 gathers them (dist::Comm::world()); a rank
// that fails makes rank 0 throw, naming it. Torch-free: the policy stays behind TorchScriptPolicy.

#include <atomic>
#include <functional>
#include <optional>
#include <string>
#include <vector>

#include "atrs/rl/env.hpp"
#include "atrs/rl/policy.hpp"
#include "atrs/rl/torchscript_policy.hpp"
#include "atrs/solver/problem.hpp"

namespace atrs::rl {

/// The method names evaluate() accepts, in a fixed order: "top" (the fixed structure), the other
/// built-in policies (builtin_policies()), then "atrs" and "atrs-noinflation" (the learned policy
/// file, without its inflation head).
const std::vector<std::string>& evaluation_methods();
/// Throws std::invalid_argument "<field>: unknown method '<method>' (<the list>)" unless `method`
/// is one of evaluation_methods().
void check_evaluation_method(const std::string& method, const std::string& field);

struct EvaluationItem {
  Problem problem;
  std::string file;  ///< the problem set it came from
  int index = 0;     ///< its index in that set
};

struct EvaluationSettings {
  std::vector<std::string> methods;  ///< names of evaluation_methods(), at least one
  std::string policy;                ///< TorchScript policy file, required by atrs and atrs-noinflation
  PolicyEvaluation policy_evaluation = PolicyEvaluation::direct;
  EnvSettings env;                   ///< every method's env (env.solver: the solver settings)
  /// the atrs methods' EnvSettings::min_time_tightness (the policy's deployment gate, atrs
  /// evaluate: the file's record unless --min-time-tightness); the others run with env's
  double policy_min_time_tightness = 0.0;
  /// the atrs methods' EnvSettings::split_if_infeasible (atrs evaluate --infeasible-split); the
  /// others run with env's (off: TOP never splits)
  bool policy_split_if_infeasible = true;
  RuleSettings rule;                 ///< the rule method's settings
  int jobs = 1;                      ///< runs made at once, >= 1
  int trace_instance = -1;           ///< item whose convergence every method records (-1: none)

  /// Throws std::invalid_argument naming the bad field.
  void validate() const;
};

/// One (instance, method) run.
struct EvaluationRun {
  std::string group;  ///< map kind / density / length class, from the problem's meta
  std::string file;
  int index = 0;
  bool success = false;
  int iterations = 0, segments = 0, splits = 0, refinements = 0;
  double time_ms = 0, inference_ms = 0, refine_ms = 0, energy = 0, duration = 0;
};

struct Evaluation {
  std::vector<std::string> methods;
  std::vector<std::optional<EvaluationRun>> runs;  ///< indexed by j; empty where not made (interrupted)
  std::vector<std::string> traces;                 ///< convergence.csv rows of run j
  int done = 0;
  int total = 0;
  std::string policy_evaluation;  ///< "direct" or "torchscript" as the policy ran; "" without one
  int ranks = 1;
};

/// Runs every (item, method). `stop` ends the work at the next run (what was made is returned);
/// `progress(done, total)` is called after each run of this rank (rank 0 only). In a distributed
/// run every rank returns; only rank 0's result holds the gathered runs (`is_root`).
Evaluation evaluate(const std::vector<EvaluationItem>& items, const EvaluationSettings& settings,
                    const std::atomic<bool>& stop, const std::function<void(int, int)>& progress, bool* is_root);

/// The solver modes an evaluation compares (atrs evaluate --modes): "admm", the ADMM alone
/// (stop.polish off: the MDP's settings and the paper's comparison), and "polished" (stop.polish
/// on: the shipped defaults, what users run). Returns `solver` in that mode; throws
/// std::invalid_argument "<field>: unknown solver mode '<mode>' (admm, polished)".
CadmmSettings solver_in_mode(CadmmSettings solver, const std::string& mode, const std::string& field);

/// Writes DIR/results.json (per method overall and per group: count, success rate; iterations and
/// time as the mean over all runs, a failure with its cap and its time, the mean over the
/// instances every method solves, and the median; inference mean, energy and duration over the
/// successful runs), instances.csv, convergence.csv and table.md (those three numbers per method
/// and setting); returns table.md's text. `problems` and `solver_threads`
/// are recorded in results.json.
std::string write_evaluation(const std::string& dir, const Evaluation& e, const EvaluationSettings& settings,
                             const std::vector<std::string>& problems, int solver_threads);

}  // namespace atrs::rl
