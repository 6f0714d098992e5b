#pragma once
// Training configuration (configs/train.json): TD3 hyperparameters of the paper's Table I, the
// environment (decision cadence, soft budget, reward weights) and the run. Torch-free.

#include <cstdint>
#include <string>

#include "atrs/rl/env.hpp"
#include "atrs/rl/policy.hpp"

namespace atrs::rl {

struct Td3Settings {
  double actor_lr = 4e-4;          ///< Adam learning rate of the actor
  double critic_lr = 4e-3;         ///< Adam learning rate of both critics
  double gamma = 0.99;             ///< discount, in [0, 1)
  double tau = 0.005;              ///< soft target update rate, in (0, 1]
  double exploration_noise_start = 0.1;  ///< std of the Gaussian action noise at episode 0
  double exploration_noise_end = 0.01;   ///< ... annealed linearly to this at the last episode
  double target_noise = 0.2;       ///< target policy smoothing noise std
  double target_noise_clip = 0.5;  ///< ... clipped to +- this
  int policy_delay = 4;            ///< critic updates per actor update, >= 1
  int batch_size = 512;            ///< transitions per update, [1, 65536]
  int buffer_size = 40000;         ///< replay buffer capacity, [batch_size, 10^7]
  int hidden = 256;                ///< hidden width of every network, [1, 4096]
  int warmup_transitions = 2048;   ///< random actions until the buffer holds this many
  int updates_per_step = 1;        ///< gradient updates per environment decision step
  int actor_start_updates = 0;     ///< no actor step during the first this many updates
  double bc_alpha = 0.0;           ///< TD3+BC weight alpha (0: the plain TD3 actor loss)
};

/// Demonstrations: the warm-up transitions come from a fixed rule (RulePolicy, with exploration
/// noise) instead of uniformly random actions, and the actor is behaviour-cloned on them before
/// the TD3 updates begin.
struct DemoSettings {
  bool enabled = false;
  RuleSettings rule;               ///< the teacher
  int bc_steps = 3000;             ///< behaviour-cloning Adam steps on the warm-up buffer, >= 0
  double bc_lr = 1e-3;             ///< their learning rate, > 0
};

/// Credit assignment of the split decision (docs/TRAINING.md, "Counterfactual credit").
/// counterfactual = false: every agent's transition carries the env's per-step reward (the paper's
/// reward, shared by all agents) and TD3 bootstraps as usual. counterfactual = true: the one
/// decision that changes anything, the elected split, is credited with what it changed. Split k
/// of an episode gets
///   r = saving (C_{k-1} - C_k) / C_0 + r_act,
/// C_k = the iterations of the episode if no split followed split k (measured: the run itself for
/// the last split, a copy of the environment continued without splits for the earlier ones),
/// C_0 = K_base, and a continuation that fails counts failure_factor x max_iterations. This is the
/// n-step return to the episode's end of the difference reward against the no-split
/// continuation, so the TD target needs no bootstrap (the transition is terminal). Agents that
/// did not bid (gate <= threshold) did nothing: their transitions get reward 0, and keep_no_split
/// of them per decision step (in expectation, at random) are stored so that the critics learn the
/// value of not splitting without drowning the splits. Bids
/// that lost the election are not stored (their action was not carried out).
struct CreditSettings {
  bool counterfactual = true;
  double saving = 1.0;           ///< reward per fraction of C_0 saved, > 0
  double failure_factor = 1.5;   ///< cost of a failed continuation in units of max_iterations, >= 1
  double keep_no_split = 1.0;    ///< no-bid transitions stored per decision step (expected), in (0, 1000]
  double explore_start = 0.3;    ///< probability per decision step of a forced random split
  double explore_end = 0.05;     ///< ... annealed linearly to this at the last episode
  double explore_warmup = 0.5;   ///< ... during the warm-up (no actor yet; gates are -1 otherwise)
  int explore_forks = 0;         ///< > 0: exploratory splits are made on copies of the environment (at
                                 ///< most this many per episode, before its first split) and credited
                                 ///< against C_0; the episode itself follows the policy. 0: in the episode
  double explore_neutral = 0.5;  ///< share of forced splits at the arc midpoint, neutral time ratio and
                                 ///< eta in {0, 0.15, 0.3} (the rest: uniformly random parameters)
};

struct TrainSettings {
  Td3Settings td3;
  EnvSettings env;                 ///< env.solver holds the solver settings used in training
  DemoSettings demo;
  CreditSettings credit;
  int episodes = 10000;            ///< training episodes
  /// Episodes over which the exploration noise and the exploration probability anneal from start
  /// to end; 0 = `episodes`. Set it when a run may be resumed to another episode count: the
  /// schedules then do not depend on the count, so a resumed run equals an uninterrupted one.
  int schedule_episodes = 0;
  int parallel_envs = 8;           ///< environments stepped together (OpenMP, batched inference), [1, 4096]
  int round_episodes = 64;         ///< episodes per round: slots are refilled within a round; interrupts
                                   ///< and checkpoints take effect at round ends, [1, 10^6]
  double guidance_decay_episodes = 3000;  ///< zeta(k) = max(0, 1 - k / this): the guidance fades out
  std::uint64_t seed = 1;          ///< fixes instance order, exploration and network initialization
  int log_every = 20;              ///< episodes between log.csv rows, >= 1
  int checkpoint_every = 500;      ///< episodes between checkpoints, >= 1

  /// Throws std::invalid_argument naming the bad field.
  void validate() const;
};

/// JSON: nested objects "td3", "env" (with "reward" and "solver") and the run fields; absent
/// fields keep their defaults, unknown fields are an error naming their path.
std::string train_settings_to_json(const TrainSettings& s, int indent = 2);
TrainSettings train_settings_from_json(const std::string& text);
TrainSettings load_train_settings(const std::string& path);

}  // namespace atrs::rl
