// Cost of one TD3 update (batch and hidden width of configs/train.json) for LibTorch and OpenBLAS
// thread counts of 1 and 2.
// Prints a markdown table (median of 30 updates after 5 warm-up updates), then, on one LibTorch and
// one OpenBLAS thread (what training uses), where an update's time goes: building the batch
// tensors from the buffer (host copies), and the update with bootstrapped targets (three target
// networks) against all-terminal batches (counterfactual credit: y = r, no target networks).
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
  std::printf("\n| batch kind (1 + 1 threads, batch %d) | make_batch ms | update ms (median) |\n|---|---|---|\n", st.batch_size);
  atrs::rl::set_network_threads(1);
  torch::set_num_threads(1);
  for (const bool terminal : {false, true}) {
    atrs::rl::ReplayBuffer b2(4096);
    for (std::size_t k = 0; k < buf.size(); ++k) {
      atrs::rl::Transition t = buf.at(k);
      t.done = terminal;
      b2.push(t);
    }
    atrs::rl::Td3Agent agent(st, 1);
    std::vector<double> up, mk;
    for (int r = 0; r < 35; ++r) {
      const auto t0 = std::chrono::steady_clock::now();
      const auto batch = atrs::rl::make_batch(b2, b2.sample_indices(static_cast<std::size_t>(st.batch_size), rng));
      const auto t1 = std::chrono::steady_clock::now();
      agent.update(batch);
      if (r >= 5) {
        mk.push_back(std::chrono::duration<double, std::milli>(t1 - t0).count());
        up.push_back(std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t1).count());
      }
    }
    std::nth_element(mk.begin(), mk.begin() + mk.size() / 2, mk.end());
    std::nth_element(up.begin(), up.begin() + up.size() / 2, up.end());
    std::printf("| %s | %.3f | %.2f |\n", terminal ? "all terminal (counterfactual credit)" : "bootstrapped (TD targets)",
                mk[mk.size() / 2], up[up.size() / 2]);
  }
  return 0;
}
