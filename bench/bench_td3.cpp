// Cost of one TD3 update (batch and hidden width of configs/train.json) for LibTorch and OpenBLAS
// thread counts of 1 and 2.
// Prints a markdown table (median of 30 updates after 5 warm-up updates).
//   atrs_bench_td3 [batch]
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <vector>

#include <string>

#include "atrs/rl/td3.hpp"
#include "atrs/rl/torchscript_policy.hpp"

int main(int argc, char** argv) {
  atrs::rl::Td3Settings st;
  if (argc > 1) st.batch_size = std::atoi(argv[1]);
  atrs::rl::ReplayBuffer buf(4096);
  atrs::SplitMix64 rng(3);
  for (int k = 0; k < 4096; ++k) {
    atrs::rl::Transition t;
    for (auto& v : t.obs) v = static_cast<float>(rng.uniform(-3, 3));
    for (auto& v : t.action) v = static_cast<float>(rng.uniform(-1, 1));
    for (auto& v : t.next_obs) v = static_cast<float>(rng.uniform(-3, 3));
    t.reward = static_cast<float>(rng.uniform(-1, 1));
    buf.push(t);
  }
  std::printf("| LibTorch threads | OpenBLAS threads | batch | ms per update (median) |\n|---|---|---|---|\n");
  struct Config {
    int torch_threads, blas_threads;  // blas 0: OpenBLAS's default (all cores)
  };
  for (const Config c : {Config{1, 1}, Config{1, 0}, Config{2, 0}, Config{2, 1}}) {
    atrs::rl::set_network_threads(c.blas_threads > 0 ? c.blas_threads : 2);
    torch::set_num_threads(c.torch_threads);
    atrs::rl::Td3Agent agent(st, 1);
    std::vector<double> ms;
    for (int r = 0; r < 35; ++r) {
      const auto batch = atrs::rl::make_batch(buf, buf.sample_indices(static_cast<std::size_t>(st.batch_size), rng));
      const auto t0 = std::chrono::steady_clock::now();
      agent.update(batch);
      if (r >= 5) ms.push_back(std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count());
    }
    std::nth_element(ms.begin(), ms.begin() + ms.size() / 2, ms.end());
    std::printf("| %d | %s | %d | %.2f |\n", c.torch_threads, c.blas_threads > 0 ? std::to_string(c.blas_threads).c_str() : "default (2)",
                st.batch_size, ms[ms.size() / 2]);
  }
  return 0;
}
