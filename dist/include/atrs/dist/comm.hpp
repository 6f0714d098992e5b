#pragma once
// The process group of a distributed run: `mpirun -np K atrs ...` (or `srun`) starts K processes
// ("ranks"); rank 0 gathers the work of all and writes the outputs.
//
// MPI is initialised only when a launcher started the process (OpenMPI's OMPI_COMM_WORLD_SIZE,
// or PMIx/PMI's PMIX_RANK / PMI_RANK, as srun sets them). Started any other way, or without MPI
// in the build, world() is a group of one and every collective is the identity: the
// single-process path does not touch MPI at all.
//
// Collectives move bytes (std::string); callers serialise. Every rank must call the same
// collectives in the same order. A rank that cannot go on should say so in its payload (so rank 0
// can name it and write nothing) rather than leave a collective: abort() is for errors that cannot
// be reported that way, and ends every rank.

#include <string>
#include <vector>

namespace atrs::dist {

class Comm {
 public:
  /// The world group (initialises MPI on first use when launched by mpirun/srun).
  static Comm& world();

  int rank() const { return rank_; }
  int size() const { return size_; }
  bool distributed() const { return size_ > 1; }
  /// Ranks sharing this node (OMPI_COMM_WORLD_LOCAL_SIZE, else size()).
  int local_size() const { return local_size_; }

  /// Threads a rank should use by default: the node's cores shared among its ranks (>= 1).
  int default_threads() const;

  void barrier();
  /// root's `data` on every rank.
  std::string broadcast(const std::string& data, int root = 0);
  /// On root: every rank's `mine`, in rank order; elsewhere: empty.
  std::vector<std::string> gather(const std::string& mine, int root = 0);
  /// Every rank's `mine`, in rank order, on every rank.
  std::vector<std::string> all_gather(const std::string& mine);
  /// Ends every rank of the job with `code` (MPI_Abort); plain exit in a group of one.
  [[noreturn]] void abort(int code);

  /// "rank r/K: " when distributed, "" otherwise (a prefix for messages).
  std::string tag() const;

  Comm(const Comm&) = delete;
  Comm& operator=(const Comm&) = delete;

 private:
  Comm();
  ~Comm();
  int rank_ = 0, size_ = 1, local_size_ = 1;
  bool mpi_ = false;
};

/// True when this process was started by an MPI launcher (the environment says so).
bool launched_by_mpi();

/// The fault-injection hook of the distributed tests: with ATRS_FAULT="R:throw" rank R throws
/// std::runtime_error at the named point; "R:kill" makes it SIGKILL itself. No-op otherwise.
void fault_point(const char* where);

/// Ranks own items i with i % size == rank (round robin keeps the shards' costs alike when the
/// items are ordered by setting).
inline bool owns(int item, const Comm& c) { return item % c.size() == c.rank(); }

}  // namespace atrs::dist
