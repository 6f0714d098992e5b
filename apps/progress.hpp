#pragma once
// A one-line progress bar on stderr shared by the long-running subcommands.
#include <cstdio>

namespace atrs::apps {

inline void progress_bar(int done, int total) {
  const int width = 40;
  const int filled = total > 0 ? done * width / total : width;
  std::fprintf(stderr, "\r  [%.*s%*s] %d/%d", filled, "########################################", width - filled, "",
               done, total);
  if (done == total) std::fprintf(stderr, "\n");
  std::fflush(stderr);
}

}  // namespace atrs::apps
