// The two engines a distributed run could use, on the messages distributed training sends:
// MPI (Debian's OpenMPI, through atrs::dist::Comm, what ATRS uses) and LibTorch's c10d process
// group with Gloo (in Debian's LibTorch; needs libgloo-dev's headers). Run under the launcher:
//
//   mpirun -np 2 build/bench/atrs_bench_dist [repeats]
//
// Gloo takes its rank and size from OpenMPI's environment and meets through a FileStore in the
// temporary directory
// (c10d has no launcher of its own outside Python's torchrun). Messages:
//   - the actor's weights (hidden 256, float32), broadcast from rank 0 every round;
//   - a round's transitions from an actor, 1 000 and 10 000 of them (sizeof(Transition) bytes
//     each), gathered on rank 0;
//   - an 8-byte broadcast (latency).
// Prints the median over `repeats` (default 200) of each, in microseconds and MB/s, on rank 0.
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <string>
#include <vector>

#include "atrs/dist/comm.hpp"
#include "atrs/rl/networks.hpp"
#include "atrs/rl/replay_buffer.hpp"

#ifdef ATRS_BENCH_GLOO
#include <torch/csrc/distributed/c10d/FileStore.hpp>
#include <torch/csrc/distributed/c10d/ProcessGroupGloo.hpp>
#endif

namespace {

using Clock = std::chrono::steady_clock;

template <class F>
double median_us(int repeats, F&& f) {
  std::vector<double> t;
  for (int i = 0; i < repeats; ++i) {
    const auto t0 = Clock::now();
    f();
    t.push_back(std::chrono::duration<double, std::micro>(Clock::now() - t0).count());
  }
  std::sort(t.begin(), t.end());
  return t[t.size() / 2];
}

void report(const char* engine, const char* what, std::size_t bytes, double us) {
  std::printf("%-5s %-34s %10zu B %10.1f us %9.1f MB/s\n", engine, what, bytes, us, us > 0 ? bytes / us : 0.0);
}

}  // namespace

int main(int argc, char** argv) {
  const int repeats = argc > 1 ? std::max(5, std::atoi(argv[1])) : 200;
  atrs::dist::Comm& comm = atrs::dist::Comm::world();
  if (!comm.distributed()) {
    std::fprintf(stderr, "atrs_bench_dist: run it under mpirun -np 2 (or more)\n");
    return 2;
  }
  std::int64_t n_weights = 0;
  {
    atrs::rl::Actor actor(256);
    for (const auto& p : actor->parameters()) n_weights += p.numel();
  }
  const std::size_t weight_bytes = static_cast<std::size_t>(n_weights) * sizeof(float);
  const std::size_t tr = sizeof(atrs::rl::Transition);
  if (comm.rank() == 0)
    std::printf("ranks %d, actor weights %lld floats, transition %zu B, median of %d\n", comm.size(),
                static_cast<long long>(n_weights), tr, repeats);

  // MPI.
  {
    const std::string weights(weight_bytes, 'w'), small(8, 's');
    comm.barrier();
    const double w = median_us(repeats, [&] { comm.broadcast(weights); });
    const double l = median_us(repeats, [&] { comm.broadcast(small); });
    double g[2];
    for (int k = 0; k < 2; ++k) {
      const std::string round(comm.rank() == 0 ? 0 : (k ? 10000 : 1000) * tr, 't');
      g[k] = median_us(repeats, [&] { comm.gather(round); });
    }
    if (comm.rank() == 0) {
      report("mpi", "broadcast actor weights", weight_bytes, w);
      report("mpi", "gather 1000 transitions per actor", 1000 * tr * (comm.size() - 1), g[0]);
      report("mpi", "gather 10000 transitions per actor", 10000 * tr * (comm.size() - 1), g[1]);
      report("mpi", "broadcast 8 bytes", 8, l);
    }
  }

#ifdef ATRS_BENCH_GLOO
  // c10d / Gloo over loopback TCP.
  {
    const char* job = std::getenv("OMPI_MCA_ess_base_jobid");
    const std::string path =
        (std::filesystem::temp_directory_path() / ("atrs_bench_dist_store_" + std::string(job ? job : "0"))).string();
    if (comm.rank() == 0) std::remove(path.c_str());
    comm.barrier();
    auto store = c10::make_intrusive<c10d::FileStore>(path, comm.size());
    auto opts = c10d::ProcessGroupGloo::Options::create();
    opts->devices.push_back(c10d::ProcessGroupGloo::createDeviceForHostname("127.0.0.1"));
    const auto t0 = Clock::now();
    auto pg = c10::make_intrusive<c10d::ProcessGroupGloo>(store, comm.rank(), comm.size(), opts);
    const double setup = std::chrono::duration<double, std::milli>(Clock::now() - t0).count();
    std::vector<at::Tensor> weights{torch::zeros({static_cast<std::int64_t>(weight_bytes)}, torch::kUInt8)};
    std::vector<at::Tensor> small{torch::zeros({8}, torch::kUInt8)};
    pg->barrier()->wait();
    const double w = median_us(repeats, [&] { pg->broadcast(weights)->wait(); });
    const double l = median_us(repeats, [&] { pg->broadcast(small)->wait(); });
    double g[2];
    for (int k = 0; k < 2; ++k) {
      // Gloo's gather needs equal sizes: every rank sends a round (rank 0's is not counted).
      const std::int64_t n = static_cast<std::int64_t>((k ? 10000 : 1000) * tr);
      std::vector<at::Tensor> in{torch::zeros({n}, torch::kUInt8)};
      std::vector<std::vector<at::Tensor>> out(comm.rank() == 0 ? 1 : 0);
      if (comm.rank() == 0)
        for (int r = 0; r < comm.size(); ++r) out[0].push_back(torch::zeros({n}, torch::kUInt8));
      c10d::GatherOptions go;
      go.rootRank = 0;
      g[k] = median_us(repeats, [&] { pg->gather(out, in, go)->wait(); });
    }
    if (comm.rank() == 0) {
      std::printf("gloo  process group set-up %.1f ms\n", setup);
      report("gloo", "broadcast actor weights", weight_bytes, w);
      report("gloo", "gather 1000 transitions per actor", 1000 * tr * (comm.size() - 1), g[0]);
      report("gloo", "gather 10000 transitions per actor", 10000 * tr * (comm.size() - 1), g[1]);
      report("gloo", "broadcast 8 bytes", 8, l);
      std::remove(path.c_str());
    }
  }
#else
  if (comm.rank() == 0) std::printf("gloo  not built (libgloo-dev's headers were not found)\n");
#endif
  return 0;
}
