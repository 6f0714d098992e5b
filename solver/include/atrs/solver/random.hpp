#pragma once
// SplitMix64: a tiny, fully specified PRNG. Used wherever ATRS promises "same seed, same output on
// any machine" (std:: distributions differ between standard libraries).

#include <algorithm>
#include <cmath>
#include <cstdint>

namespace atrs {

/// The SplitMix64 finalizer: a strong 64-bit mix, also handy to derive independent seeds.
inline std::uint64_t splitmix64_mix(std::uint64_t z) {
  z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ULL;
  z = (z ^ (z >> 27)) * 0x94d049bb133111ebULL;
  return z ^ (z >> 31);
}

class SplitMix64 {
 public:
  explicit SplitMix64(std::uint64_t seed) : state_(seed) {}
  std::uint64_t next() {
    state_ += 0x9e3779b97f4a7c15ULL;
    return splitmix64_mix(state_);
  }
  /// Uniform in [0, 1) with 53 random bits.
  double uniform01() { return static_cast<double>(next() >> 11) * 0x1.0p-53; }
  double uniform(double a, double b) { return a + (b - a) * uniform01(); }
  /// Uniform integer in [0, n), n > 0 (bias negligible for n far below 2^53).
  std::uint64_t below(std::uint64_t n) {
    return std::min<std::uint64_t>(n - 1, static_cast<std::uint64_t>(uniform01() * static_cast<double>(n)));
  }
  /// Standard normal (Box-Muller, one value per call; two uniforms consumed).
  double normal() {
    const double u1 = 1.0 - uniform01();  // (0, 1]
    const double u2 = uniform01();
    return std::sqrt(-2.0 * std::log(u1)) * std::cos(6.283185307179586 * u2);
  }
  /// The whole generator state (checkpoints save and restore it).
  std::uint64_t state() const { return state_; }
  void set_state(std::uint64_t s) { state_ = s; }

 private:
  std::uint64_t state_;
};

}  // namespace atrs
