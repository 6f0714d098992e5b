#include "atrs/dist/comm.hpp"

#include <csignal>
#include <cstdlib>
#include <cstring>
#include <limits>
#include <stdexcept>
#include <thread>

#ifdef ATRS_HAVE_MPI
#include <mpi.h>
#endif

namespace atrs::dist {

namespace {

[[maybe_unused]] int env_int(const char* name, int fallback) {
  const char* v = std::getenv(name);
  if (!v || !*v) return fallback;
  char* end = nullptr;
  const long x = std::strtol(v, &end, 10);
  return end && *end == '\0' && x > 0 && x < 1 << 20 ? static_cast<int>(x) : fallback;
}

#ifdef ATRS_HAVE_MPI
void check(int rc, const char* what) {
  if (rc != MPI_SUCCESS) throw std::runtime_error(std::string("MPI: ") + what + " failed");
}
int to_int(std::size_t n) {
  if (n > static_cast<std::size_t>(std::numeric_limits<int>::max()))
    throw std::runtime_error("MPI: message larger than 2 GiB");
  return static_cast<int>(n);
}
#endif

}  // namespace

bool launched_by_mpi() {
  return std::getenv("OMPI_COMM_WORLD_SIZE") || std::getenv("PMIX_RANK") || std::getenv("PMI_RANK");
}

Comm& Comm::world() {
  static Comm c;
  return c;
}

Comm::Comm() {
#ifdef ATRS_HAVE_MPI
  if (!launched_by_mpi()) return;
  int initialized = 0;
  MPI_Initialized(&initialized);
  if (!initialized) {
    int provided = 0;
    // Threads call no MPI: only the main thread communicates.
    check(MPI_Init_thread(nullptr, nullptr, MPI_THREAD_FUNNELED, &provided), "MPI_Init_thread");
  }
  mpi_ = true;
  MPI_Comm_rank(MPI_COMM_WORLD, &rank_);
  MPI_Comm_size(MPI_COMM_WORLD, &size_);
  local_size_ = env_int("OMPI_COMM_WORLD_LOCAL_SIZE", env_int("SLURM_NTASKS_PER_NODE", size_));
#endif
}

Comm::~Comm() {
#ifdef ATRS_HAVE_MPI
  if (mpi_) {
    int finalized = 0;
    MPI_Finalized(&finalized);
    if (!finalized) MPI_Finalize();
  }
#endif
}

int Comm::default_threads() const {
  const int cores = static_cast<int>(std::max(1u, std::thread::hardware_concurrency()));
  return std::max(1, cores / std::max(1, local_size_));
}

std::string Comm::tag() const {
  return distributed() ? "rank " + std::to_string(rank_) + "/" + std::to_string(size_) + ": " : std::string();
}

void Comm::barrier() {
#ifdef ATRS_HAVE_MPI
  if (mpi_) check(MPI_Barrier(MPI_COMM_WORLD), "MPI_Barrier");
#endif
}

std::string Comm::broadcast(const std::string& data, int root) {
#ifdef ATRS_HAVE_MPI
  if (mpi_ && size_ > 1) {
    unsigned long long n = data.size();
    check(MPI_Bcast(&n, 1, MPI_UNSIGNED_LONG_LONG, root, MPI_COMM_WORLD), "MPI_Bcast");
    std::string out = rank_ == root ? data : std::string(n, '\0');
    check(MPI_Bcast(out.data(), to_int(n), MPI_BYTE, root, MPI_COMM_WORLD), "MPI_Bcast");
    return out;
  }
#endif
  (void)root;
  return data;
}

std::vector<std::string> Comm::gather(const std::string& mine, int root) {
#ifdef ATRS_HAVE_MPI
  if (mpi_ && size_ > 1) {
    // Point to point on a tag of its own, each message received into its own string: no count
    // exchange, no concatenated copy (MPI_Gather + MPI_Gatherv + copies was 50x slower for a
    // 1 MB round here, atrs_bench_dist). Messages of one sender and tag do not overtake, so
    // successive gathers stay in order.
    constexpr int kTag = 0x475;
    if (rank_ != root) {
      check(MPI_Send(mine.data(), to_int(mine.size()), MPI_BYTE, root, kTag, MPI_COMM_WORLD), "MPI_Send");
      return {};
    }
    std::vector<std::string> out(static_cast<std::size_t>(size_));
    out[static_cast<std::size_t>(root)] = mine;
    for (int r = 0; r < size_; ++r) {
      if (r == root) continue;
      MPI_Status status;
      check(MPI_Probe(r, kTag, MPI_COMM_WORLD, &status), "MPI_Probe");
      int n = 0;
      check(MPI_Get_count(&status, MPI_BYTE, &n), "MPI_Get_count");
      std::string& s = out[static_cast<std::size_t>(r)];
      s.resize(static_cast<std::size_t>(n));
      check(MPI_Recv(s.data(), n, MPI_BYTE, r, kTag, MPI_COMM_WORLD, MPI_STATUS_IGNORE), "MPI_Recv");
    }
    return out;
  }
#endif
  (void)root;
  return {mine};
}

std::vector<std::string> Comm::all_gather(const std::string& mine) {
#ifdef ATRS_HAVE_MPI
  if (mpi_ && size_ > 1) {
    int n = to_int(mine.size());
    std::vector<int> counts(size_), displs(size_);
    check(MPI_Allgather(&n, 1, MPI_INT, counts.data(), 1, MPI_INT, MPI_COMM_WORLD), "MPI_Allgather");
    std::size_t total = 0;
    for (int r = 0; r < size_; ++r) {
      displs[r] = to_int(total);
      total += static_cast<std::size_t>(counts[r]);
    }
    std::string all(total, '\0');
    check(MPI_Allgatherv(mine.data(), n, MPI_BYTE, all.data(), counts.data(), displs.data(), MPI_BYTE, MPI_COMM_WORLD),
          "MPI_Allgatherv");
    std::vector<std::string> out;
    for (int r = 0; r < size_; ++r) out.push_back(all.substr(static_cast<std::size_t>(displs[r]), static_cast<std::size_t>(counts[r])));
    return out;
  }
#endif
  return {mine};
}

void Comm::abort(int code) {
#ifdef ATRS_HAVE_MPI
  if (mpi_) MPI_Abort(MPI_COMM_WORLD, code);
#endif
  std::_Exit(code);
}

void fault_point(const char* where) {
  const char* f = std::getenv("ATRS_FAULT");
  if (!f || !*f) return;
  const std::string spec(f);
  const auto colon = spec.find(':');
  if (colon == std::string::npos) return;
  if (std::atoi(spec.substr(0, colon).c_str()) != Comm::world().rank()) return;
  const std::string action = spec.substr(colon + 1);
  if (action == "kill") std::raise(SIGKILL);
  if (action == "throw") throw std::runtime_error(std::string("fault injected at ") + where + " (ATRS_FAULT)");
}

}  // namespace atrs::dist
