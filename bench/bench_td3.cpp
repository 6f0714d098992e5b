// Cost of one TD3 update (batch and hidden width of configs/train.json) at 1 and 2 threads.
// Prints a markdown table (median of 30 updates after 5 warm-up updates).
//   atrs_bench_td3 [batch]
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <vector>

#include "atrs/rl/td3.hpp"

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
  std::printf("| threads | batch | ms per update (median) |\n|---|---|---|\n");
  for (int threads : {1, 2}) {
    torch::set_num_threads(threads);
    atrs::rl::Td3Agent agent(st, 1);
    std::vector<double> ms;
    for (int r = 0; r < 35; ++r) {
      const auto batch = atrs::rl::make_batch(buf, buf.sample_indices(static_cast<std::size_t>(st.batch_size), rng));
      const auto t0 = std::chrono::steady_clock::now();
      agent.update(batch);
      if (r >= 5) ms.push_back(std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count());
    }
    std::nth_element(ms.begin(), ms.begin() + ms.size() / 2, ms.end());
    std::printf("| %d | %d | %.2f |\n", threads, st.batch_size, ms[ms.size() / 2]);
  }
  return 0;
}
