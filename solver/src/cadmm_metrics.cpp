// CadmmSolver::segment_metrics: the per-segment solver state the re-splitting policy reads.
#include "cadmm_impl.hpp"

namespace atrs {

const std::vector<SegmentMetrics>& CadmmSolver::segment_metrics() const {
  const Impl& I = *impl_;
  if (I.metrics_valid) return I.metrics;
  const int n = I.N();
  const int H = I.st.history_length;
  I.metrics.resize(n);
  for (int i = 0; i < n; ++i) {
    const SegmentData& d = I.data[i];
    SegmentMetrics& m = I.metrics[i];
    m.primal_residual = std::sqrt(d.left2 + d.right2);
    m.constraint_residual = std::sqrt(d.constraint2);
    m.dual_residual = std::sqrt(d.dual2);
    m.epsilon = d.left2 + d.right2 + d.dual2;
    m.dual_norm = d.unorm;
    m.energy = d.energy;
    m.duration = I.models[i].T;
    m.left_residual = std::sqrt(d.left2);
    m.right_residual = std::sqrt(d.right2);
    m.corridor_multiplier = I.info.rho.corridor * d.wc.cwiseMax(0.0).sum();
    const BallRows &vel = d.ball[kVelocityFamily], &acc = d.ball[kAccelerationFamily];
    const double v_radius = I.radius[kVelocityFamily], a_radius = I.radius[kAccelerationFamily];
    m.velocity_multiplier = I.info.rho.velocity * vel.w.rowwise().norm().sum();
    m.acceleration_multiplier = I.info.rho.acceleration * acc.w.rowwise().norm().sum();
    m.peak_speed_ratio = vel.g.rowwise().norm().maxCoeff() / v_radius;
    m.peak_acceleration_ratio = acc.g.rowwise().norm().maxCoeff() / a_radius;
    // zt rows 0 and 3: the positions of the segment's copies of its knots z_{i-1}, z_i (m).
    m.mean_speed_ratio = (I.zt[i].row(3) - I.zt[i].row(0)).norm() / m.duration / (v_radius / I.Tc);
    m.speed_up_time = (v_radius / I.Tc) / (a_radius / (I.Tc * I.Tc));
    m.log_epsilon_history.resize(H);
    for (int h = 0; h < H; ++h) m.log_epsilon_history[h] = I.history[i][(I.history_head + h) % H];
  }
  I.metrics_valid = true;
  return I.metrics;
}

}  // namespace atrs
