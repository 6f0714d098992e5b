#pragma once
// Networks of the shared re-splitting policy (paper Sec. III-C; docs/METHOD.md, section 4). LibTorch types:
// include only inside atrs_rl (training, export); deployment code sees the torch-free Policy.
//   Actor:  shared encoder 2 x [Linear(256), LayerNorm, ReLU] on the first obs_dim features
//           (kObsDim, or kPaperObsDim for the paper's observation), then four independent heads
//           Linear(256 -> 1) + tanh for gate, ratio, bias, inflation.
//   Critic: on concat(s, a) (obs_dim + 4 inputs), 2 x [Linear(256), LayerNorm, ReLU], then Linear(1).
// Both take (B, kObsDim) observation tensors and read their first obs_dim columns.
// TD3 uses two critics and target copies of all three networks, moved by soft_update.

#include <torch/torch.h>

#include "atrs/rl/env.hpp"

namespace atrs::rl {

struct ActorImpl : torch::nn::Module {
  explicit ActorImpl(int hidden = 256, int obs_dim = kObsDim);
  /// obs: (B, >= obs_dim) -> actions (B, 4) in [-1, 1], columns [gate, ratio, bias, inflation].
  torch::Tensor forward(const torch::Tensor& obs);

  int obs_dim = kObsDim;
  torch::nn::Sequential encoder{nullptr};
  torch::nn::Linear gate{nullptr}, ratio{nullptr}, bias{nullptr}, inflation{nullptr};
};
TORCH_MODULE(Actor);

struct CriticImpl : torch::nn::Module {
  explicit CriticImpl(int hidden = 256, int obs_dim = kObsDim);
  /// obs (B, >= obs_dim), act (B, 4) -> Q (B, 1).
  torch::Tensor forward(const torch::Tensor& obs, const torch::Tensor& act);

  int obs_dim = kObsDim;
  torch::nn::Sequential net{nullptr};
};
TORCH_MODULE(Critic);

/// target <- tau * source + (1 - tau) * target, parameter by parameter (same architecture).
void soft_update(torch::nn::Module& target, const torch::nn::Module& source, double tau);
/// target <- source.
void hard_update(torch::nn::Module& target, const torch::nn::Module& source);

/// Observation entries a network reads for this observation set.
inline int network_obs_dim(ObservationSet s) { return s == ObservationSet::paper ? kPaperObsDim : kObsDim; }

/// Writes `actor` as a TorchScript policy file (layout in torchscript_policy.hpp), atomically
/// (temp file + rename). `source` is recorded in the metadata (for example the checkpoint path);
/// so is `training_env`, if not empty: the JSON of the EnvSettings the policy was trained in (its
/// solver settings above all, which the policy's observations depend on); and, if given,
/// min_time_tightness as the file's "deployment" record (TorchScriptPolicy::min_time_tightness).
void save_actor_torchscript(Actor& actor, const std::string& path, const std::string& source,
                            const std::string& training_env = "", std::optional<double> min_time_tightness = std::nullopt);

}  // namespace atrs::rl
