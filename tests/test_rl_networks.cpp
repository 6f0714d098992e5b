// Networks of the shared policy: shapes, bounds, parameter count from the paper's layout, soft
// updates by tau, and one critic step lowering its loss on a fixed batch.
// LibTorch (through glog-style c10 logging) defines CHECK; Catch's macros are used with the
// CATCH_ prefix here so that every assertion is Catch's.
#include "atrs/rl/networks.hpp"

#define CATCH_CONFIG_PREFIX_ALL
#include <catch2/catch.hpp>

using namespace atrs::rl;

CATCH_TEST_CASE("actor and critic shapes, bounds and parameter counts", "[rl][torch]") {
  torch::manual_seed(1);
  Actor actor;
  Critic critic;
  const torch::Tensor obs = 3.0 * torch::randn({7, kObsDim});
  const torch::Tensor a = actor->forward(obs);
  CATCH_REQUIRE(a.sizes() == torch::IntArrayRef({7, kActDim}));
  CATCH_CHECK(a.abs().max().item<float>() <= 1.0f);
  CATCH_REQUIRE(critic->forward(obs, a).sizes() == torch::IntArrayRef({7, 1}));
  auto count = [](const torch::nn::Module& m) {
    long n = 0;
    for (const auto& p : m.parameters()) n += p.numel();
    return n;
  };
  const long h = 256;
  // Linear(in, h) + LayerNorm(h) + Linear(h, h) + LayerNorm(h)
  auto trunk = [&](long in) { return (in * h + h) + 2 * h + (h * h + h) + 2 * h; };
  CATCH_CHECK(count(*actor) == trunk(kObsDim) + 4 * (h + 1));
  CATCH_CHECK(count(*critic) == trunk(kObsDim + kActDim) + (h + 1));
  // Heads are independent: zeroing the gate head changes only the gate column.
  {
    torch::NoGradGuard ng;
    actor->gate->weight.zero_();
    actor->gate->bias.zero_();
  }
  const torch::Tensor b = actor->forward(obs);
  CATCH_CHECK(b.select(1, 0).abs().max().item<float>() == 0.0f);
  CATCH_CHECK(torch::allclose(b.slice(1, 1, 4), a.slice(1, 1, 4)));
}

CATCH_TEST_CASE("soft update moves the target by tau", "[rl][torch]") {
  torch::manual_seed(2);
  Critic source, target;
  const torch::Tensor s0 = source->parameters()[0].clone(), t0 = target->parameters()[0].clone();
  CATCH_REQUIRE_FALSE(torch::allclose(s0, t0));
  soft_update(*target, *source, 0.005);
  CATCH_CHECK(torch::allclose(target->parameters()[0], 0.995 * t0 + 0.005 * s0, 1e-6, 1e-7));
  hard_update(*target, *source);
  CATCH_CHECK(torch::equal(target->parameters()[0], source->parameters()[0]));
}

CATCH_TEST_CASE("one critic step lowers the loss on a fixed toy batch", "[rl][torch]") {
  // A small plain gradient step must descend (first order), whatever the initialization: this
  // checks that the loss's gradient reaches every parameter with the right sign. (One Adam step at
  // the training's 4e-3 moves every parameter by ~lr whatever its gradient, which can overshoot.)
  torch::manual_seed(3);
  Critic critic;
  torch::optim::SGD opt(critic->parameters(), torch::optim::SGDOptions(1e-3));
  const torch::Tensor obs = torch::randn({512, kObsDim});
  const torch::Tensor act = torch::rand({512, kActDim}) * 2 - 1;
  const torch::Tensor target = obs.select(1, 0).unsqueeze(1) - act.select(1, 0).unsqueeze(1);
  auto loss = [&] { return torch::mse_loss(critic->forward(obs, act), target); };
  const double before = loss().item<double>();
  opt.zero_grad();
  loss().backward();
  opt.step();
  const double after = loss().item<double>();
  CATCH_CAPTURE(before, after);
  CATCH_CHECK(after < before);
}
