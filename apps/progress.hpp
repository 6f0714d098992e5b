#pragma once
// A one-line progress bar on stderr shared by the long-running subcommands. On a terminal it is
// redrawn in place; when stderr is a file or a pipe (logs, CI) it prints one line per 10 %
// instead of thousands of carriage-return frames.
#include <unistd.h>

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

}  // namespace atrs::apps
