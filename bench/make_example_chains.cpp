// Writes the bundled example problem set data/examples/chains.json: synthetic zig-zag corridor
// chains (tests/support/synthetic.hpp) of 6, 12 and 20 segments.
//   atrs_make_example_chains OUT.json
#include <cstdio>

#include "atrs/solver/json_io.hpp"
#include "support/synthetic.hpp"

int main(int argc, char** argv) {
  if (argc != 2) {
    std::fprintf(stderr, "usage: %s OUT.json\n", argv[0]);
    return 1;
  }
  std::vector<atrs::Problem> problems;
  int seed = 1;
  for (int n : {6, 10, 16}) {
    atrs::testing::ChainOptions opt;
    opt.segments = n;
    opt.seed = static_cast<std::uint64_t>(seed++);
    opt.half_width = 0.8;
    opt.speed = 2.0;
    atrs::Problem pb = atrs::testing::make_chain(opt);
    pb.meta = R"({"map": {"kind": "synthetic-chain"}, "seed": )" + std::to_string(opt.seed) + "}";
    problems.push_back(pb);
  }
  atrs::save_problem_set(argv[1], problems);
  return 0;
}
