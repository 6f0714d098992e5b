#include "atrs/rl/td3.hpp"

#include <cstring>

namespace atrs::rl {

std::int64_t to_i64(std::uint64_t v) {
  std::int64_t r;
  std::memcpy(&r, &v, sizeof r);
  return r;
}
std::uint64_t to_u64(std::int64_t v) {
  std::uint64_t r;
  std::memcpy(&r, &v, sizeof r);
  return r;
}

torch::Tensor read_tensor(torch::serialize::InputArchive& ar, const std::string& key) {
  torch::Tensor t;
  ar.read(key, t);
  return t;
}

namespace {

void save_module(torch::serialize::OutputArchive& ar, const std::string& key, const torch::nn::Module& m) {
  torch::serialize::OutputArchive sub;
  m.save(sub);
  ar.write(key, sub);
}
void load_module(torch::serialize::InputArchive& ar, const std::string& key, torch::nn::Module& m) {
  torch::serialize::InputArchive sub;
  ar.read(key, sub);
  m.load(sub);
}

}  // namespace

Batch make_batch(const ReplayBuffer& buffer, const std::vector<std::size_t>& indices) {
  const auto b = static_cast<std::int64_t>(indices.size());
  Batch out;
  out.obs = torch::empty({b, kObsDim});
  out.act = torch::empty({b, kActDim});
  out.reward = torch::empty({b, 1});
  out.next_obs = torch::empty({b, kObsDim});
  out.done = torch::empty({b, 1});
  float* o = out.obs.data_ptr<float>();
  float* a = out.act.data_ptr<float>();
  float* r = out.reward.data_ptr<float>();
  float* n = out.next_obs.data_ptr<float>();
  float* d = out.done.data_ptr<float>();
  for (std::int64_t k = 0; k < b; ++k) {
    const Transition& t = buffer.at(indices[static_cast<std::size_t>(k)]);
    std::copy(t.obs.begin(), t.obs.end(), o + k * kObsDim);
    std::copy(t.action.begin(), t.action.end(), a + k * kActDim);
    r[k] = t.reward;
    std::copy(t.next_obs.begin(), t.next_obs.end(), n + k * kObsDim);
    d[k] = t.done ? 1.0f : 0.0f;
  }
  return out;
}

Td3Agent::Td3Agent(const Td3Settings& settings, std::uint64_t seed, int obs_dim)
    : st_(settings), noise_rng_(splitmix64_mix(seed ^ 0x7d3a5e11ULL)) {
  torch::manual_seed(static_cast<std::uint64_t>(seed));
  actor_ = Actor(st_.hidden, obs_dim);
  q1_ = Critic(st_.hidden, obs_dim);
  q2_ = Critic(st_.hidden, obs_dim);
  actor_t_ = Actor(st_.hidden, obs_dim);
  q1_t_ = Critic(st_.hidden, obs_dim);
  q2_t_ = Critic(st_.hidden, obs_dim);
  hard_update(*actor_t_, *actor_);
  hard_update(*q1_t_, *q1_);
  hard_update(*q2_t_, *q2_);
  actor_opt_ = std::make_unique<torch::optim::Adam>(actor_->parameters(), torch::optim::AdamOptions(st_.actor_lr));
  std::vector<torch::Tensor> critic_params = q1_->parameters();
  for (const auto& p : q2_->parameters()) critic_params.push_back(p);
  critic_opt_ = std::make_unique<torch::optim::Adam>(critic_params, torch::optim::AdamOptions(st_.critic_lr));
}

torch::Tensor Td3Agent::act(const torch::Tensor& obs) {
  torch::NoGradGuard ng;
  return actor_->forward(obs);
}

UpdateInfo Td3Agent::update(const Batch& batch) {
  UpdateInfo info;
  const std::int64_t b = batch.obs.size(0);
  torch::Tensor y;
  if (batch.done.min().item<float>() > 0.5f) {
    y = batch.reward;  // every transition terminal (e.g. counterfactual credit): no bootstrap
  } else {
    torch::NoGradGuard ng;
    torch::Tensor noise = torch::empty({b, kActDim});
    float* p = noise.data_ptr<float>();
    for (std::int64_t k = 0; k < b * kActDim; ++k) p[k] = static_cast<float>(noise_rng_.normal() * st_.target_noise);
    noise.clamp_(-st_.target_noise_clip, st_.target_noise_clip);
    const torch::Tensor a2 = (actor_t_->forward(batch.next_obs) + noise).clamp(-1.0, 1.0);
    const torch::Tensor qt = torch::min(q1_t_->forward(batch.next_obs, a2), q2_t_->forward(batch.next_obs, a2));
    y = batch.reward + st_.gamma * (1.0 - batch.done) * qt;
  }
  const torch::Tensor critic_loss = torch::mse_loss(q1_->forward(batch.obs, batch.act), y) +
                                    torch::mse_loss(q2_->forward(batch.obs, batch.act), y);
  critic_opt_->zero_grad();
  critic_loss.backward();
  critic_opt_->step();
  info.critic_loss = critic_loss.item<double>();
  ++updates_;
  if (updates_ % st_.policy_delay == 0 && updates_ > st_.actor_start_updates) {
    const torch::Tensor pi = actor_->forward(batch.obs);
    const torch::Tensor q = q1_->forward(batch.obs, pi);
    torch::Tensor actor_loss;
    if (st_.bc_alpha > 0) {  // TD3+BC: -lambda Q + (pi(s) - a)^2, lambda = alpha / mean |Q|
      const torch::Tensor lambda = st_.bc_alpha / (q.abs().mean().detach() + 1e-6);
      actor_loss = -lambda * q.mean() + torch::mse_loss(pi, batch.act);
    } else {
      actor_loss = -q.mean();
    }
    actor_opt_->zero_grad();
    actor_loss.backward();
    actor_opt_->step();
    info.actor_loss = actor_loss.item<double>();
    info.actor_updated = true;
    soft_update(*actor_t_, *actor_, st_.tau);
    soft_update(*q1_t_, *q1_, st_.tau);
    soft_update(*q2_t_, *q2_, st_.tau);
  }
  return info;
}

double Td3Agent::behaviour_clone(const ReplayBuffer& buffer, int steps, double lr, SplitMix64& rng) {
  if (buffer.size() == 0 || steps <= 0) return 0.0;
  torch::optim::Adam opt(actor_->parameters(), torch::optim::AdamOptions(lr));
  double loss_v = 0.0;
  for (int k = 0; k < steps; ++k) {
    const Batch b = make_batch(buffer, buffer.sample_indices(static_cast<std::size_t>(st_.batch_size), rng));
    const torch::Tensor loss = torch::mse_loss(actor_->forward(b.obs), b.act);
    opt.zero_grad();
    loss.backward();
    opt.step();
    loss_v = loss.item<double>();
  }
  soft_update(*actor_t_, *actor_, 1.0);
  return loss_v;
}

std::vector<std::pair<std::string, torch::nn::Module*>> Td3Agent::modules() {
  return {{"actor", actor_.get()},       {"actor_target", actor_t_.get()},     {"critic1", q1_.get()},
          {"critic2", q2_.get()},        {"critic1_target", q1_t_.get()},      {"critic2_target", q2_t_.get()}};
}

void Td3Agent::save(torch::serialize::OutputArchive& ar) const {
  // modules() hands out mutable pointers for load(); saving only reads through them.
  for (const auto& [key, m] : const_cast<Td3Agent*>(this)->modules()) save_module(ar, key, *m);
  torch::serialize::OutputArchive ao, co;
  actor_opt_->save(ao);
  critic_opt_->save(co);
  ar.write("actor_optimizer", ao);
  ar.write("critic_optimizer", co);
  ar.write("updates", torch::tensor(updates_, torch::kInt64));
  ar.write("noise_rng", torch::tensor(to_i64(noise_rng_.state()), torch::kInt64));
}

void Td3Agent::load(torch::serialize::InputArchive& ar) {
  for (const auto& [key, m] : modules()) load_module(ar, key, *m);
  torch::serialize::InputArchive ao, co;
  ar.read("actor_optimizer", ao);
  ar.read("critic_optimizer", co);
  actor_opt_->load(ao);
  critic_opt_->load(co);
  updates_ = read_tensor(ar, "updates").item<std::int64_t>();
  noise_rng_.set_state(to_u64(read_tensor(ar, "noise_rng").item<std::int64_t>()));
}

}  // namespace atrs::rl
