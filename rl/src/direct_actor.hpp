#pragma once
// The exported actor's forward pass without LibTorch's dispatcher (internal to atrs_rl): the
// same arithmetic as the TorchScript forward() of torchscript_policy.cpp,
//   h1 = relu(LN(W0 x + b0)), h2 = relu(LN(W3 h1 + b3)), y = tanh(Wh h2 + bh)
// (LN: layer norm over the hidden units, biased variance, eps 1e-5, then gain and offset; Wh the
// four heads gate, ratio, bias, inflation stacked), in float32, with the three products as
// BLAS sgemm calls. At the batch sizes of a decision step (N = 4-60 segments) LibTorch spends more
// on dispatch (~40 us per forward) than on the arithmetic; this path does not.
#include <vector>

namespace atrs::rl::detail {

struct DirectActor {
  int in = 0, hidden = 0, out = 0;
  // Row-major weights as stored by torch (out x in) and the biases, layer-norm gains and offsets.
  std::vector<float> w0, b0, g1, o1, w3, b3, g4, o4, wh, bh;
  /// Whether the sizes fit together.
  bool consistent() const;
  /// y (rows x out) = forward(x (rows x in)); scratch is resized as needed.
  void forward(int rows, const float* x, float* y, std::vector<float>& scratch) const;
};

}  // namespace atrs::rl::detail
