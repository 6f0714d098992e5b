#pragma once
// Fixed-capacity ring buffer of per-agent transitions (s_i, a_i, r_i, s'_i, done), shared by all
// agents and environments (paper: buffer 4e4). Torch-free; the trainer copies sampled batches
// into tensors. Sampling is uniform with replacement from SplitMix64, so a seed fixes it.

#include <cstdint>
#include <stdexcept>
#include <vector>

#include "atrs/rl/env.hpp"
#include "atrs/solver/random.hpp"

namespace atrs::rl {

struct Transition {
  Observation obs{};
  Action action{};
  float reward = 0.0f;
  Observation next_obs{};
  bool done = false;
};

class ReplayBuffer {
 public:
  explicit ReplayBuffer(std::size_t capacity) : data_(capacity) {
    if (capacity == 0) throw std::invalid_argument("ReplayBuffer: capacity must be positive");
  }
  std::size_t capacity() const { return data_.size(); }
  std::size_t size() const { return size_; }
  /// Total transitions ever pushed (the oldest are overwritten once size() == capacity()).
  std::uint64_t pushed() const { return pushed_; }

  void push(const Transition& t) {
    data_[head_] = t;
    head_ = (head_ + 1) % data_.size();
    size_ = std::min(size_ + 1, data_.size());
    ++pushed_;
  }
  /// i-th stored transition, 0 = oldest.
  const Transition& at(std::size_t i) const {
    if (i >= size_) throw std::out_of_range("ReplayBuffer::at");
    return data_[(head_ + data_.size() - size_ + i) % data_.size()];
  }
  /// `batch` indices (for at()) drawn uniformly with replacement.
  std::vector<std::size_t> sample_indices(std::size_t batch, SplitMix64& rng) const {
    if (size_ == 0) throw std::logic_error("ReplayBuffer::sample_indices: buffer is empty");
    std::vector<std::size_t> idx(batch);
    for (auto& i : idx) i = static_cast<std::size_t>(rng.below(size_));
    return idx;
  }

 private:
  std::vector<Transition> data_;
  std::size_t head_ = 0, size_ = 0;
  std::uint64_t pushed_ = 0;
};

}  // namespace atrs::rl
