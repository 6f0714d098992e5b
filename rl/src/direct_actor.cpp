#include "direct_actor.hpp"

#include <cblas.h>

#include <algorithm>
#include <cmath>
#include <cstddef>

namespace atrs::rl::detail {

namespace {

// z (rows x n) = x (rows x k) w' + b, w row-major (n x k).
void linear(int rows, int k, int n, const float* x, const std::vector<float>& w, const std::vector<float>& b, float* z) {
  for (int r = 0; r < rows; ++r) std::copy(b.begin(), b.end(), z + static_cast<std::size_t>(r) * n);
  cblas_sgemm(CblasRowMajor, CblasNoTrans, CblasTrans, rows, n, k, 1.0f, x, k, w.data(), k, 1.0f, z, n);
}

// In place, per row of n: relu((z - mean) / sqrt(var + 1e-5) * g + o), var biased (torch's
// layer_norm, eps 1e-5). Two passes in float.
void layer_norm_relu(int rows, int n, const std::vector<float>& g, const std::vector<float>& o, float* z) {
  const float* gp = g.data();
  const float* op = o.data();
  for (int r = 0; r < rows; ++r) {
    float* row = z + static_cast<std::size_t>(r) * n;
    // Eight partial sums, so that the reductions vectorize without reassociation flags.
    float acc[8] = {0, 0, 0, 0, 0, 0, 0, 0};
    int j = 0;
    for (; j + 8 <= n; j += 8)
      for (int k = 0; k < 8; ++k) acc[k] += row[j + k];
    float sum = 0;
    for (; j < n; ++j) sum += row[j];
    for (float a : acc) sum += a;
    const float mean = sum / static_cast<float>(n);
    std::fill(acc, acc + 8, 0.0f);
    for (j = 0; j + 8 <= n; j += 8)
      for (int k = 0; k < 8; ++k) acc[k] += (row[j + k] - mean) * (row[j + k] - mean);
    float sq = 0;
    for (; j < n; ++j) sq += (row[j] - mean) * (row[j] - mean);
    for (float a : acc) sq += a;
    const float inv = 1.0f / std::sqrt(sq / static_cast<float>(n) + 1e-5f);
    for (int j = 0; j < n; ++j) row[j] = std::max(0.0f, (row[j] - mean) * inv * gp[j] + op[j]);
  }
}

}  // namespace

bool DirectActor::consistent() const {
  if (in <= 0 || hidden <= 0 || out <= 0) return false;
  const auto h = static_cast<std::size_t>(hidden), i = static_cast<std::size_t>(in), o = static_cast<std::size_t>(out);
  return w0.size() == h * i && b0.size() == h && g1.size() == h && o1.size() == h && w3.size() == h * h &&
         b3.size() == h && g4.size() == h && o4.size() == h && wh.size() == h * o && bh.size() == o;
}

void DirectActor::forward(int rows, const float* x, float* y, std::vector<float>& scratch) const {
  if (rows <= 0) return;
  const std::size_t h = static_cast<std::size_t>(rows) * hidden;
  if (scratch.size() < 2 * h) scratch.resize(2 * h);
  float* h1 = scratch.data();
  float* h2 = scratch.data() + h;
  linear(rows, in, hidden, x, w0, b0, h1);
  layer_norm_relu(rows, hidden, g1, o1, h1);
  linear(rows, hidden, hidden, h1, w3, b3, h2);
  layer_norm_relu(rows, hidden, g4, o4, h2);
  linear(rows, hidden, out, h2, wh, bh, y);
  for (std::size_t i = 0; i < static_cast<std::size_t>(rows) * out; ++i) y[i] = std::tanh(y[i]);
}

}  // namespace atrs::rl::detail
