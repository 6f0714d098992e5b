#pragma once
// Internal to atrs_solver (not installed): a fork-join team whose helpers spin between jobs, for
// loops too short to pay for a TBB task each. The knot QP's interior point on a chain of tens of
// segments runs ~30 loops of 1-15 us per iteration; a tbb::parallel_for costs several us to start
// and join, a job here ~0.25 us (docs/BENCHMARKS.md, "Where a polished solve's time goes").
//
// Use: the caller starts serve() on each helper thread (in the solver's arena), calls
// parallel_for() as often as it likes, then stop() and joins the helpers. A job is `chunks` calls
// body(k); the caller and every running helper claim chunks until none is left, so a helper that
// has not started yet (its thread busy elsewhere, the arena smaller than planned) only means the
// caller does more of the work itself: no call waits for a helper that has claimed nothing.
//
// Whether a loop is worth sharing depends on the machine at the moment (an idle second core, a
// busy hyperthread sibling, a host that time-shares the cores), so parallel_for measures it: per
// loop it times the loop run alone and shared, takes the faster and re-times the other now and
// then. The caller must make the result independent of the partition (each range writes only its
// own entries), so that none of this changes a number.
//
// Claims go through one 64-bit word: the job's generation (32 bits), its chunk count and the next
// unclaimed chunk (16 bits each). A helper can only claim a chunk of the current job, and the
// caller publishes the next job only after every claimed chunk has finished, so body_ is never
// read while it is written.

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cstdint>
#include <functional>
#include <thread>
#include <typeinfo>
#include <vector>

#if defined(__x86_64__) || defined(_M_X64) || defined(__i386__)
#include <immintrin.h>
#include <x86intrin.h>
#endif

namespace atrs::detail {

/// A non-owning reference to a callable void(int) (no allocation, unlike std::function): valid
/// while the callable it was made from lives.
class ChunkBody {
 public:
  template <typename F>
  ChunkBody(F& f) : object_(&f), call_([](void* o, int k) { (*static_cast<F*>(o))(k); }) {}  // NOLINT: implicit by design
  void operator()(int k) const { call_(object_, k); }

 private:
  void* object_;
  void (*call_)(void*, int);
};

class SpinTeam {
 public:
  static constexpr int kMaxChunks = 0xffff;
  /// One wait this long (~40 us of pauses; a shared chunk takes 1-10 us): a helper was
  /// descheduled holding a chunk. Or kAbsentRuns jobs in a row that no helper took part in (a
  /// helper that starts late misses ~40): its thread does not get a core. Either way the next
  /// kBackoffCalls loops run on the caller alone, then sharing resumes (a long solve outlives a
  /// passing contention; an idle helper sleeps meanwhile, relax()).
  static constexpr int kStallSpins = 2000, kAbsentRuns = 100, kBackoffCalls = 256;
  /// parallel_for re-times a loop's slower way once in kProbeClose calls while the two times are
  /// within kCloseRatio of each other, once in kProbeFar calls otherwise (a probe runs the slower
  /// way: a clear winner is re-checked rarely).
  static constexpr int kProbeClose = 16, kProbeFar = 128;
  static constexpr double kCloseRatio = 1.25;

  /// body(begin, end) over a partition of [0, count) into contiguous ranges, or over [0, count)
  /// at once: whichever has been faster per index for this loop (known by the type of `body`,
  /// one per call site; the times are kept per calling thread, from team to team). Shared, the
  /// range is split into one range per participant (the caller and the helpers it started);
  /// with one helper the split adapts: after each shared run it moves half-way to the split that
  /// would have ended both sides at once, from their rates in that run (the helper's including
  /// its delay in picking the job up). Alone for kBackoffCalls loops after a stall. body must not
  /// throw.
  void parallel_for(int count, int participants, const std::function<void(int, int)>& body) {
    if (count <= 0) return;
    participants = std::min({participants, count, kMaxChunks});
    if (participants <= 1 || backoff_ > 0) {
      if (backoff_ > 0) --backoff_;
      body(0, count);
      return;
    }
    Loop& loop = loop_of(body.target_type());
    // Time it alone twice, shared twice, then the faster, and now and then the other.
    const bool faster_shared = loop.shared_ticks < loop.alone_ticks;
    const double ratio = faster_shared ? loop.alone_ticks / loop.shared_ticks : loop.shared_ticks / loop.alone_ticks;
    const int probe_every = ratio < kCloseRatio ? kProbeClose : kProbeFar;
    const bool shared = loop.calls < 4 ? loop.calls >= 2 : (loop.calls % probe_every == 0) != faster_shared;
    ++loop.calls;
    const std::uint64_t t0 = ticks();
    if (!shared) {
      body(0, count);
      record(loop.alone_ticks, ticks() - t0, count);
      return;
    }
    if (participants > 2) {
      auto chunk = [&](int k) {
        body(static_cast<int>(static_cast<long long>(count) * k / participants),
             static_cast<int>(static_cast<long long>(count) * (k + 1) / participants));
      };
      run(participants, chunk);
    } else {
      const int split = std::clamp(static_cast<int>(loop.share * count + 0.5), 1, count - 1);
      auto half = [&](int k) { k == 0 ? body(0, split) : body(split, count); };
      run(2, half);
      if (last_helped_) {
        // Each side's rate over this run (the helper's with its delay in picking the job up):
        // the split that would have ended both at once, half-way there.
        const double tc = static_cast<double>(caller_done_ - t0);
        const double th = static_cast<double>(helper_done_.load(std::memory_order_relaxed) - t0);
        if (tc > 0 && th > 0) {
          const double rc = split / tc, rh = (count - split) / th;
          loop.share = std::clamp(0.5 * loop.share + 0.5 * rc / (rc + rh), 0.1, 0.9);
        }
      }
    }
    if (backoff_ != kBackoffCalls) record(loop.shared_ticks, ticks() - t0, count);  // not a stalled run's time
  }

  /// body(k) for every k in [0, chunks), chunks <= kMaxChunks, on the caller and the helpers;
  /// returns when all have finished: the number of pauses the caller waited for the helpers'
  /// chunks after its own (0: they were done first). Chunk 0 is always the caller's. body must
  /// not throw.
  int run(int chunks, ChunkBody body) {
    if (chunks <= 0) return 0;
    body_ = &body;
    done_.store(0, std::memory_order_relaxed);
    ++generation_;
    word_.store(pack(generation_, static_cast<std::uint32_t>(chunks), 1), std::memory_order_release);
    body(0);
    int mine = 1, k = 0;
    while (claim(generation_, k)) {
      body(k);
      ++mine;
    }
    caller_done_ = ticks();
    int spins = 0;
    for (; done_.load(std::memory_order_acquire) + mine < chunks; ++spins) relax(spins);
    last_helped_ = mine < chunks;
    absent_ = last_helped_ ? 0 : absent_ + 1;
    if (spins > kStallSpins || absent_ >= kAbsentRuns) {
      backoff_ = kBackoffCalls;
      absent_ = 0;
    }
    return spins;
  }

  /// Whether the team runs its loops alone for now (after a stall, kBackoffCalls).
  bool backing_off() const { return backoff_ > 0; }

  /// A helper's loop: claims chunks of the current job until stop().
  void serve() {
    int spins = 0;
    std::uint32_t seen = generation_of(word_.load(std::memory_order_acquire));
    while (!stop_.load(std::memory_order_acquire)) {
      const std::uint64_t w = word_.load(std::memory_order_acquire);
      int k = 0;
      if (next_of(w) < chunks_of(w) && claim(generation_of(w), k)) {
        do {
          (*body_)(k);
          helper_done_.store(ticks(), std::memory_order_relaxed);
          done_.fetch_add(1, std::memory_order_release);
        } while (claim(generation_of(w), k));
        spins = 0;
        continue;
      }
      // Jobs still coming (even ones the caller finished alone): keep spinning; yield and sleep
      // only once the caller has published nothing for a while.
      if (generation_of(w) != seen) {
        seen = generation_of(w);
        spins = 0;
      }
      relax(spins++);
    }
  }

  /// Ends every serve() (after the last job).
  void stop() { stop_.store(true, std::memory_order_release); }


 private:
  struct Loop {
    const std::type_info* type = nullptr;
    int calls = 0;
    double share = 0.5;                        // the caller's share of a two-way split
    double alone_ticks = 0, shared_ticks = 0;  // smoothed times (ticks()) per index each way
  };
  static Loop& loop_of(const std::type_info& type) {
    static thread_local std::vector<Loop> loops;  // a handful of call sites
    for (Loop& loop : loops)
      if (*loop.type == type) return loop;
    loops.push_back(Loop{&type});
    return loops.back();
  }
  // Smooths in one call's time per index; an outlier (an interrupt, a page fault) counts at most
  // 4 times the current estimate.
  static void record(double& smoothed, std::uint64_t t, int count) {
    const double per_index = static_cast<double>(t) / count;
    smoothed = smoothed == 0 ? per_index : 0.75 * smoothed + 0.25 * std::min(per_index, 4.0 * smoothed);
  }
  static std::uint64_t ticks() {
#if defined(__x86_64__) || defined(_M_X64) || defined(__i386__)
    return __rdtsc();
#else
    return static_cast<std::uint64_t>(std::chrono::steady_clock::now().time_since_epoch().count());
#endif
  }

  static std::uint64_t pack(std::uint32_t generation, std::uint32_t chunks, std::uint32_t next) {
    return (static_cast<std::uint64_t>(generation) << 32) | (static_cast<std::uint64_t>(chunks) << 16) | next;
  }
  static std::uint32_t generation_of(std::uint64_t w) { return static_cast<std::uint32_t>(w >> 32); }
  static std::uint32_t chunks_of(std::uint64_t w) { return static_cast<std::uint32_t>((w >> 16) & 0xffff); }
  static std::uint32_t next_of(std::uint64_t w) { return static_cast<std::uint32_t>(w & 0xffff); }

  // Claims the next chunk of job `generation`; false when that job has none left (or is over).
  bool claim(std::uint32_t generation, int& k) {
    std::uint64_t w = word_.load(std::memory_order_acquire);
    while (generation_of(w) == generation && next_of(w) < chunks_of(w)) {
      if (word_.compare_exchange_weak(w, w + 1, std::memory_order_acq_rel, std::memory_order_acquire)) {
        k = static_cast<int>(next_of(w));
        return true;
      }
    }
    return false;
  }

  // Busy-waits a little, then yields the core, then sleeps (a helper whose loops all run alone).
  static void relax(int spins) {
    if (spins < 4096) {
#if defined(__x86_64__) || defined(_M_X64) || defined(__i386__)
      _mm_pause();
#endif
    } else if (spins < 16384) {
      std::this_thread::yield();
    } else {
      std::this_thread::sleep_for(std::chrono::microseconds(20));
    }
  }

  std::atomic<std::uint64_t> word_{0};
  std::atomic<int> done_{0};
  std::atomic<std::uint64_t> helper_done_{0};  // ticks() when a helper last finished a chunk
  std::atomic<bool> stop_{false};
  const ChunkBody* body_ = nullptr;  // the current job's (see the header comment)
  // The caller's only:
  std::uint32_t generation_ = 0;
  std::uint64_t caller_done_ = 0;               // ticks() when the caller ran out of chunks
  bool last_helped_ = false;                    // a helper took a chunk of the last job
  int absent_ = 0;                              // jobs in a row without a helper
  int backoff_ = 0;                             // loops still to run alone after a stall
};

}  // namespace atrs::detail
