// Synthetic zig-zag corridor chains (tests/support/synthetic.hpp) as a problem set.
//   atrs_make_example_chains OUT.json
//     the bundled example set data/examples/chains.json: 6, 10 and 16 segments
//   atrs_make_example_chains OUT.json --segments 5,10,20,... [--seeds S]
//     S chains (seeds 1..S, default 4) per segment count: the synthetic part of the iterations-vs-N
//     figure (docs/BENCHMARKS.md). Pieces of 4 m +- 30 % at 2 m/s: no short, stiff segment.
#include <cstdio>
#include <sstream>
#include <string>
#include <vector>

#include "atrs/solver/json_io.hpp"
#include "support/synthetic.hpp"

int main(int argc, char** argv) {
  if (argc != 2 && argc != 4 && argc != 6) {
    std::fprintf(stderr, "usage: %s OUT.json [--segments N1,N2,... [--seeds S]]\n", argv[0]);
    return 1;
  }
  std::vector<atrs::Problem> problems;
  auto add = [&](int n, std::uint64_t seed, double half_width) {
    atrs::testing::ChainOptions opt;
    opt.segments = n;
    opt.seed = seed;
    opt.half_width = half_width;
    opt.speed = 2.0;
    atrs::Problem pb = atrs::testing::make_chain(opt);
    pb.meta = R"({"map": {"kind": "synthetic-chain"}, "seed": )" + std::to_string(opt.seed) + "}";
    problems.push_back(pb);
  };
  try {
    if (argc == 2) {
      int seed = 1;
      for (int n : {6, 10, 16}) add(n, static_cast<std::uint64_t>(seed++), 0.8);
    } else {
      if (std::string(argv[2]) != "--segments") throw std::invalid_argument("expected --segments");
      int seeds = 4;
      if (argc == 6) {
        if (std::string(argv[4]) != "--seeds") throw std::invalid_argument("expected --seeds");
        seeds = std::stoi(argv[5]);
        if (seeds < 1) throw std::invalid_argument("--seeds: must be >= 1");
      }
      std::stringstream list(argv[3]);
      for (std::string item; std::getline(list, item, ',');) {
        const int n = std::stoi(item);
        if (n < 1 || n > 100000) throw std::invalid_argument("--segments: " + item + " out of [1, 100000]");
        for (int s = 1; s <= seeds; ++s) add(n, static_cast<std::uint64_t>(s), 0.8);
      }
    }
    atrs::save_problem_set(argv[1], problems);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "atrs_make_example_chains: %s\n", e.what());
    return 1;
  }
  return 0;
}
