#include "atrs/rl/networks.hpp"

namespace atrs::rl {

namespace {

torch::nn::Sequential mlp_trunk(int in, int hidden) {
  return torch::nn::Sequential(torch::nn::Linear(in, hidden), torch::nn::LayerNorm(torch::nn::LayerNormOptions({hidden})),
                               torch::nn::ReLU(), torch::nn::Linear(hidden, hidden),
                               torch::nn::LayerNorm(torch::nn::LayerNormOptions({hidden})), torch::nn::ReLU());
}

}  // namespace

ActorImpl::ActorImpl(int hidden, int obs_dim_) : obs_dim(obs_dim_) {
  encoder = register_module("encoder", mlp_trunk(obs_dim, hidden));
  gate = register_module("gate", torch::nn::Linear(hidden, 1));
  ratio = register_module("ratio", torch::nn::Linear(hidden, 1));
  bias = register_module("bias", torch::nn::Linear(hidden, 1));
  inflation = register_module("inflation", torch::nn::Linear(hidden, 1));
}

torch::Tensor ActorImpl::forward(const torch::Tensor& obs) {
  const torch::Tensor h = encoder->forward(obs.size(1) > obs_dim ? obs.narrow(1, 0, obs_dim) : obs);
  return torch::tanh(torch::cat({gate->forward(h), ratio->forward(h), bias->forward(h), inflation->forward(h)}, 1));
}

CriticImpl::CriticImpl(int hidden, int obs_dim_) : obs_dim(obs_dim_) {
  net = register_module("net", mlp_trunk(obs_dim + kActDim, hidden));
  net->push_back(torch::nn::Linear(hidden, 1));
}

torch::Tensor CriticImpl::forward(const torch::Tensor& obs, const torch::Tensor& act) {
  return net->forward(torch::cat({obs.size(1) > obs_dim ? obs.narrow(1, 0, obs_dim) : obs, act}, 1));
}

void soft_update(torch::nn::Module& target, const torch::nn::Module& source, double tau) {
  torch::NoGradGuard no_grad;
  const auto src = source.parameters();
  auto dst = target.parameters();
  TORCH_CHECK(src.size() == dst.size(), "soft_update: architectures differ");
  for (size_t k = 0; k < src.size(); ++k) dst[k].mul_(1.0 - tau).add_(src[k], tau);
}

void hard_update(torch::nn::Module& target, const torch::nn::Module& source) { soft_update(target, source, 1.0); }

}  // namespace atrs::rl
