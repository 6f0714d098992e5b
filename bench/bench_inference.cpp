// Batched actor inference per decision step: the observations of all N segments in one (N, 11)
// tensor, one forward pass. Prints a markdown table (best of 200 runs after 20 warm-up runs).
//   atrs_bench_inference
#include <algorithm>
#include <chrono>
#include <cstdio>

#include "atrs/rl/networks.hpp"

int main() {
  c10::InferenceMode inference;  // no autograd bookkeeping at all
  at::set_num_threads(1);
  torch::manual_seed(0);
  atrs::rl::Actor actor;
  actor->eval();
  std::printf("| N | us per decision step (1 thread) |\n|---|---|\n");
  for (int N : {10, 50, 100, 150, 200, 400}) {
    const torch::Tensor obs = torch::randn({N, atrs::rl::kObsDim});
    double best = 1e300;
    for (int r = 0; r < 220; ++r) {
      const auto t0 = std::chrono::steady_clock::now();
      const torch::Tensor a = actor->forward(obs);
      const float sink = a.data_ptr<float>()[0];
      const double us = std::chrono::duration<double, std::micro>(std::chrono::steady_clock::now() - t0).count();
      if (r >= 20) best = std::min(best, us + 0.0 * sink);
    }
    std::printf("| %d | %.1f |\n", N, best);
  }
  return 0;
}
