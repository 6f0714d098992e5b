#pragma once
// TD3 training of the shared re-splitting policy on a problem set (`atrs train`). Torch-free
// interface; the implementation (atrs_rl) owns the networks.
//
// Rollouts run on `parallel_envs` slots stepped in lockstep, in rounds of `round_episodes`
// episodes: a slot whose episode ends starts the round's next one at once (so batches stay full),
// and rounds end at fixed episode counts (interrupts and checkpoints take effect there, so a resumed
// run makes the same rounds as an uninterrupted one). At every decision step the observations of
// all agents of all running environments are stacked into one (sum N_e, 11) tensor and the actor
// runs once on it (batched inference); then the environments advance their ADMM iterations
// concurrently with OpenMP, each solver single-threaded (num_threads = 1), so OpenMP across
// environments and TBB inside the solver never oversubscribe the cores; the network runs on one
// LibTorch thread. After each lockstep step the agent makes `updates_per_step` TD3 updates once
// the buffer holds max(batch_size, warmup_transitions) transitions (random actions until then, or
// with demo.enabled the teacher RulePolicy's actions plus exploration noise; the actor is then
// behaviour-cloned on that warm-up buffer once, before the first TD3 update).
//
// Transitions, credit.counterfactual = false: agent i of a step gives (s_i, a_i, r_i, s'_i, done)
// with r_i the env's reward and s'_i the observation of the same segment after the step (a split
// segment continues as its child with the larger residual, ResplitEnv::StepResult::next_index).
// credit.counterfactual = true (default): the elected split's transition carries its measured
// saving against the no-split continuation, non-bidding agents' transitions reward 0, all terminal
// (train_settings.hpp, CreditSettings). K_base (the fixed structure's iterations) is computed once
// per instance before training.
//
// Files in the output directory (all written atomically: temp file + rename):
//   checkpoint.pt   networks, targets, optimizers, replay buffer, generators, log: a resume
//                   continues exactly where the checkpoint was taken (same seed and thread count
//                   give the same weights as an uninterrupted run);
//   log.csv         one row per logged batch of episodes (columns in docs/FORMATS.md);
//   k_base.csv      the fixed-structure iterations of every training instance;
//   splits.csv      every credited split of the run (counterfactual credit);
//   validation.csv  with TrainOptions::validation: one row per checkpoint, the greedy actor's
//                   iterations on the validation chains over the fixed structure's;
//   best.pt         ... the checkpoint of the lowest of those ratios so far (the first on a tie),
//                   what `atrs export` should take: TD3's actor can drift into never splitting
//                   late in a run (docs/BENCHMARKS.md, "Training").
// Checkpoints are written every `checkpoint_every` episodes, at the end, and on interruption.
//
// Distributed training (`mpirun -np K atrs train ...`, K >= 2; atrs/dist/comm.hpp). Rank 0 is the
// learner: it owns the replay buffer, the TD3 updates, the log and every file. Ranks 1..K-1 are
// actors: they step environments with a copy of the actor. Rounds are in lockstep:
//   1. the learner broadcasts the round (its episodes, the warm-up flag) and the actor's weights;
//   2. actor a runs the round's episodes k with (k - start) % (K-1) == a on its parallel_envs
//      slots, as above but without updates; its action and exploration generator is a function of
//      (seed, round, rank); its noise, guidance and exploration schedules are the round's start's;
//   3. meanwhile the learner makes the updates owed by the previous round: updates_per_step per
//      parallel_envs environment decision steps of that round (the single process's ratio);
//   4. the actors send their transitions, finished episodes and splits.csv rows in one message;
//      the learner appends the transitions in rank order and logs the episodes in index order.
// So the actor is one round behind the learner (weights broadcast every round, M = the round's
// updates), and the same seed and K give the same weights, whatever the timing; a resumed run
// (the learner checkpoints, the owed updates included; actors restart from the broadcast) gives
// an uninterrupted run's weights. With K = 1, or without a launcher, nothing of this runs: the
// single process above, unchanged. Rounds are never asynchronous here. If they were (actors
// streaming transitions, the learner updating on whatever has arrived), the seed would still fix
// which episodes run on which instances, K_base and each actor's exploration within a round, but
// not the weights: they would depend on arrival order and timing, so two runs would differ.

#include <atomic>
#include <functional>
#include <optional>
#include <string>
#include <vector>

#include "atrs/rl/train_settings.hpp"
#include "atrs/solver/problem.hpp"

namespace atrs::rl {

struct TrainProgress {
  int episodes = 0, total = 0;
  double success_rate = 0;     ///< over the last logged batch
  double iterations_mean = 0;  ///< ditto
  double k_base_mean = 0;      ///< fixed-structure iterations of the same episodes
  double reward_mean = 0;      ///< episode return (sum over steps of the mean agent reward)
  double elapsed = 0, eta = 0; ///< s
};

struct TrainOptions {
  std::string out_dir;
  bool resume = false;          ///< continue from out_dir/checkpoint.pt
  int threads = 0;              ///< OpenMP and LibTorch threads; 0 = all cores
  std::function<void(const TrainProgress&)> progress;  ///< called after every log row
  const std::atomic<bool>* interrupt = nullptr;          ///< set: checkpoint at the next round, stop
  std::function<void(const std::string&)> on_message;    ///< one-off events (behaviour cloning, validation)
  /// Validation chains, never trained on. At every checkpoint the current actor runs each one
  /// greedily (no action noise, no exploration; the training env settings) and the ratio
  /// sum(its iterations) / sum(the fixed structure's), a failure counting credit.failure_factor x
  /// the cap, goes to validation.csv; best.pt is written where the ratio is the lowest so far.
  /// Validation draws nothing from the training's generators and changes no network: the same seed
  /// gives the same weights and log with or without it. Empty: none.
  std::vector<Problem> validation;
};

struct TrainSummary {
  int episodes = 0;              ///< episodes done in total (resumed ones included)
  bool interrupted = false;
  double wall_time = 0;          ///< s, this run
  double rollout_time = 0;       ///< s, environment steps (ADMM iterations, splits)
  double network_time = 0;       ///< s, batched inference and TD3 updates
  double baseline_time = 0;      ///< s, K_base computation
  double validation_time = 0;    ///< s, the validation runs (and their fixed-structure baseline)
  double validation_best = 0;    ///< lowest validation ratio so far (0: no validation)
  int validation_best_episodes = 0;  ///< the episodes of best.pt
  std::int64_t updates = 0;
  std::int64_t decision_steps = 0;  ///< environment decision steps of this run (all ranks)
  double bc_loss = 0;            ///< last behaviour-cloning loss (0: no cloning in this run)
  std::string checkpoint;        ///< path of the last checkpoint
};

/// Throws std::invalid_argument on bad settings, an empty problem set, an unusable output
/// directory (checked by writing a probe file before any work) or a checkpoint that cannot be read
/// or whose settings differ from `settings` (other than `episodes`).
TrainSummary train(const TrainSettings& settings, const std::vector<Problem>& problems, const TrainOptions& options);

/// Writes the actor of a training checkpoint as a TorchScript policy file (see
/// torchscript_policy.hpp), with min_time_tightness, if given, as its deployment gate. Throws
/// std::invalid_argument naming the file when it cannot be read.
void export_checkpoint(const std::string& checkpoint_path, const std::string& policy_path,
                       std::optional<double> min_time_tightness = std::nullopt);

}  // namespace atrs::rl
