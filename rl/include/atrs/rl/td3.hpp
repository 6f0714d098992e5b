#pragma once
// TD3 (Fujimoto et al. 2018) over the shared re-splitting policy (paper Sec. III-E, Table I).
// LibTorch types: used by the trainer and the tests only, never by deployment code.
//
// One update on a batch (s, a, r, s', d):
//   a'  = clip(actor_t(s') + clip(N(0, sigma_t), -c, c), -1, 1)          (target policy smoothing)
//   y   = r + gamma (1 - d) min(Q1_t(s', a'), Q2_t(s', a'))               (clipped double Q)
//   L_Q = mean (Q1(s, a) - y)^2 + mean (Q2(s, a) - y)^2                    (one Adam step, both critics)
// and every `policy_delay` updates
//   L_pi = -mean Q1(s, actor(s))  (Adam step on the actor), then every target moves by tau;
//   with bc_alpha > 0 (TD3+BC, Fujimoto & Gu 2021): L_pi = -lambda mean Q1 + mean (actor(s) - a)^2,
//   lambda = bc_alpha / mean |Q1|, which keeps the actor near the actions in the buffer.
// No actor step before actor_start_updates critic updates (the critics first learn the
// demonstrations' values).
// The target noise comes from a SplitMix64 owned by the agent, so a seed fixes every update and a
// checkpoint restores it exactly.

#include <cstdint>
#include <string>
#include <utility>
#include <vector>

#include <torch/torch.h>

#include "atrs/rl/networks.hpp"
#include "atrs/rl/replay_buffer.hpp"
#include "atrs/rl/train_settings.hpp"

namespace atrs::rl {

/// Bit-exact uint64 <-> int64 (LibTorch archives hold int64 tensors; generator states are uint64).
std::int64_t to_i64(std::uint64_t v);
std::uint64_t to_u64(std::int64_t v);

/// Reads one tensor into a fresh tensor. (InputArchive::read into a defined tensor calls set_(),
/// which keeps the old dtype and reinterprets the bits: a double read into an int64 tensor came
/// back as its bit pattern.)
torch::Tensor read_tensor(torch::serialize::InputArchive& ar, const std::string& key);

/// A batch as tensors: obs (B, 11), act (B, 4), reward (B, 1), next_obs (B, 11), done (B, 1).
struct Batch {
  torch::Tensor obs, act, reward, next_obs, done;
};
Batch make_batch(const ReplayBuffer& buffer, const std::vector<std::size_t>& indices);

struct UpdateInfo {
  double critic_loss = 0;  ///< L_Q before the step
  double actor_loss = 0;   ///< L_pi before the step (0 when the actor was not updated)
  bool actor_updated = false;
};

class Td3Agent {
 public:
  /// Networks initialized from torch's generator seeded with `seed`; the targets start as copies.
  /// They read the first obs_dim observation entries (network_obs_dim).
  Td3Agent(const Td3Settings& settings, std::uint64_t seed, int obs_dim = kObsDim);

  UpdateInfo update(const Batch& batch);
  /// Behaviour cloning: `steps` Adam steps (learning rate lr) of mean (actor(s) - a)^2 on batches
  /// drawn from the buffer, then the target actor is set to the actor. Returns the last loss.
  double behaviour_clone(const ReplayBuffer& buffer, int steps, double lr, SplitMix64& rng);
  /// Deterministic actions for a (B, kObsDim) observation tensor (no grad).
  torch::Tensor act(const torch::Tensor& obs);

  Actor& actor() { return actor_; }
  Critic& critic1() { return q1_; }
  Critic& critic2() { return q2_; }
  Actor& actor_target() { return actor_t_; }
  Critic& critic1_target() { return q1_t_; }
  Critic& critic2_target() { return q2_t_; }
  std::int64_t updates() const { return updates_; }

  /// Networks, targets, optimizer states, update count and noise generator.
  void save(torch::serialize::OutputArchive& archive) const;
  void load(torch::serialize::InputArchive& archive);

 private:
  /// The six networks with their archive keys.
  std::vector<std::pair<std::string, torch::nn::Module*>> modules();
  Td3Settings st_;
  Actor actor_{nullptr}, actor_t_{nullptr};
  Critic q1_{nullptr}, q2_{nullptr}, q1_t_{nullptr}, q2_t_{nullptr};
  std::unique_ptr<torch::optim::Adam> actor_opt_, critic_opt_;
  std::int64_t updates_ = 0;
  SplitMix64 noise_rng_;
};

}  // namespace atrs::rl
