#include "atrs/replan_simulation.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>

#include <time.h>

namespace atrs {

namespace {

/// CPU time of the calling thread (ms): a cycle's cost without the time other processes took the core.
double thread_cpu_ms() {
  timespec ts{};
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
  return 1e3 * static_cast<double>(ts.tv_sec) + 1e-6 * static_cast<double>(ts.tv_nsec);
}

}  // namespace

double percentile(std::vector<double> v, double q) {
  if (v.empty()) return 0.0;
  std::sort(v.begin(), v.end());
  const auto rank = static_cast<size_t>(std::ceil(q / 100.0 * static_cast<double>(v.size())));
  return v[std::clamp<size_t>(rank, 1, v.size()) - 1];
}

double median(std::vector<double> v) {
  if (v.empty()) return 0.0;
  std::sort(v.begin(), v.end());
  const size_t n = v.size();
  return n % 2 ? v[n / 2] : 0.5 * (v[n / 2 - 1] + v[n / 2]);
}

SimulationResult simulate_replanning(Replanner& replanner, const State& start, const SimulationSettings& st,
                                     const std::function<void(const SimulatedCycle&)>& on_cycle) {
  if (st.cycles < 1) throw std::invalid_argument("simulation.cycles: must be >= 1");
  if (!(st.period > 0 && std::isfinite(st.period))) throw std::invalid_argument("simulation.period: must be finite and > 0");
  SimulationResult out;
  std::vector<TrajectoryPiece> executed;
  State x = start;
  double t = 0;
  for (int c = 0; c < st.cycles; ++c) {
    if (replanner.goal_reached(x)) {
      out.reached_goal = true;
      break;
    }
    const double cpu0 = thread_cpu_ms();
    const ReplanResult rr = replanner.replan(x, t);
    const double cpu = thread_cpu_ms() - cpu0;
    ++out.cycles;
    out.route_s = rr.route_s;
    out.start_clamped += rr.start_clamped ? 1 : 0;
    out.braking_pieces += rr.start_braking ? 1 : 0;
    out.splits += rr.plan.num_splits;
    out.failed += rr.success ? 0 : 1;
    out.latency_ms.push_back(rr.total_ms);
    out.cpu_ms.push_back(cpu);
    out.astar_ms.push_back(rr.astar_ms);
    out.corridor_ms.push_back(rr.corridor_ms);
    out.solve_ms.push_back(rr.solve_ms);
    out.inference_ms.push_back(rr.inference_ms);
    if (on_cycle) on_cycle(SimulatedCycle{c, t, x, &rr, cpu});
    // Execute one period: the active trajectory, then rest at its end (or where the vehicle is).
    const bool has_active = replanner.has_trajectory();
    const Trajectory& active = replanner.trajectory();
    const double active_t0 = replanner.trajectory_start();
    double done = 0;
    if (has_active) {
      const Trajectory part = slice_trajectory(active, t - active_t0, t - active_t0 + st.period);
      for (const auto& p : part.pieces()) executed.push_back(p), done += p.duration;
    }
    if (st.period - done > 1e-9) {
      TrajectoryPiece hold;
      hold.duration = st.period - done;
      hold.coeffs.row(0) = (has_active ? active.position(active.total_duration()) : x.p).transpose();
      executed.push_back(hold);
    }
    t += st.period;
    if (has_active) x = state_at(active, t - active_t0);
  }
  out.executed = Trajectory(executed);
  return out;
}

}  // namespace atrs
