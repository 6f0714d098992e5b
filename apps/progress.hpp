#pragma once
// A one-line progress bar on stderr shared by the long-running subcommands. On a terminal it is
// redrawn in place; when stderr is a file or a pipe (logs, CI) it prints one line per 10 %
// instead of thousands of carriage-return frames. And the signals that ask them to stop.
#include <unistd.h>

#include <csignal>
#include <cstdio>

namespace atrs::apps {

inline void progress_bar(int done, int total) {
  static const bool tty = ::isatty(::fileno(stderr)) != 0;
  if (!tty) {
    const int decile = total > 0 ? done * 10 / total : 10;
    const int before = total > 0 ? (done - 1) * 10 / total : 9;
    if (done == total || decile != before) std::fprintf(stderr, "  %d/%d (%d %%)\n", done, total, decile * 10);
    std::fflush(stderr);
    return;
  }
  const int width = 40;
  const int filled = total > 0 ? done * width / total : width;
  std::fprintf(stderr, "\r  [%.*s%*s] %d/%d", filled, "########################################", width - filled, "",
               done, total);
  if (done == total) std::fprintf(stderr, "\n");
  std::fflush(stderr);
}

/// While alive, SIGINT, SIGTERM and SIGUSR1 call `handler` (which sets the command's stop flag);
/// restore() or the destructor puts the previous handlers back. mpirun turns SIGINT into SIGTERM
/// and, 1 s later, SIGKILL; SIGUSR1 it forwards to every rank as it is, so `kill -USR1 <mpirun>`
/// is the way to stop a distributed run cleanly.
class StopSignals {
 public:
  explicit StopSignals(void (*handler)(int)) {
    for (std::size_t k = 0; k < 3; ++k) previous_[k] = std::signal(kSignals[k], handler);
  }
  ~StopSignals() { restore(); }
  void restore() {
    if (restored_) return;
    for (std::size_t k = 0; k < 3; ++k) std::signal(kSignals[k], previous_[k]);
    restored_ = true;
  }
  StopSignals(const StopSignals&) = delete;
  StopSignals& operator=(const StopSignals&) = delete;

 private:
  static constexpr int kSignals[3] = {SIGINT, SIGTERM, SIGUSR1};
  void (*previous_[3])(int) = {};
  bool restored_ = false;
};

}  // namespace atrs::apps
