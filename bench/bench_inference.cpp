// Batched actor inference per decision step: the observations of all N segments, one forward
// pass. Prints a markdown table (best of 200 runs after 20 warm-up runs, one thread) with three
// evaluations of the same actor: the torch module (one (N, 11) tensor), the exported TorchScript
// file through TorchScriptPolicy::act (observation packing included) with forward(), and the same
// file with the direct path (PolicyEvaluation::direct, BLAS without the dispatcher).
//   atrs_bench_inference
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <functional>
#include <string>
#include <vector>

#include "atrs/rl/networks.hpp"
#include "atrs/rl/torchscript_policy.hpp"

namespace {

double best_us(const std::function<float()>& f) {
  double best = 1e300;
  float sink = 0;
  for (int r = 0; r < 220; ++r) {
    const auto t0 = std::chrono::steady_clock::now();
    sink += f();
    const double us = std::chrono::duration<double, std::micro>(std::chrono::steady_clock::now() - t0).count();
    if (r >= 20) best = std::min(best, us);
  }
  return best + 0.0 * sink;
}

}  // namespace

int main() {
  atrs::rl::set_network_threads(1);
  torch::manual_seed(0);
  atrs::rl::Actor actor;
  actor->eval();
  const std::string path =
      (std::filesystem::temp_directory_path() / ("atrs_bench_inference_" + std::to_string(::getpid()) + ".pt")).string();
  atrs::rl::save_actor_torchscript(actor, path, "atrs_bench_inference");
  atrs::rl::TorchScriptPolicy scripted(path, atrs::rl::PolicyEvaluation::torchscript);
  atrs::rl::TorchScriptPolicy direct(path);
  std::filesystem::remove(path);
  std::printf("direct path taken: %s\n\n", direct.direct() ? "yes" : "no (fell back to forward())");
  std::printf("| N | module forward (us) | TorchScriptPolicy, forward() (us) | TorchScriptPolicy, direct (us) |\n|---|---|---|---|\n");
  for (int N : {10, 25, 50, 100, 150, 200, 400}) {
    const torch::Tensor obs = torch::randn({N, atrs::rl::kObsDim});
    std::vector<atrs::rl::Observation> o(static_cast<std::size_t>(N));
    for (int i = 0; i < N; ++i)
      for (int d = 0; d < atrs::rl::kObsDim; ++d) o[static_cast<std::size_t>(i)][static_cast<std::size_t>(d)] = obs[i][d].item<float>();
    const double module_us = best_us([&] {
      c10::InferenceMode inference;
      return actor->forward(obs).data_ptr<float>()[0];
    });
    const double scripted_us = best_us([&] { return scripted.act(o)[0][0]; });
    const double direct_us = best_us([&] { return direct.act(o)[0][0]; });
    std::printf("| %d | %.1f | %.1f | %.1f |\n", N, module_us, scripted_us, direct_us);
  }
  return 0;
}
