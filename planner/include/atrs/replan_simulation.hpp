#pragma once
// Closed-loop replanning in simulation: an atrs::Replanner called once per period along its route,
// the vehicle executing each cycle's trajectory exactly for one period (perfect tracking; at rest
// where no trajectory is active), with the cycles' latencies. `atrs replan` is this loop plus its
// files; a user's own executor replaces only the execution step.
//
//   atrs::Replanner replanner(map, route, options);
//   atrs::SimulationResult r = atrs::simulate_replanning(replanner, start, {80, 0.25});
//   // r.executed: the flown trajectory; r.latency_ms: one wall time per cycle
//
// Std and Eigen types only, like planner.hpp.

#include <functional>
#include <vector>

#include "atrs/replanner.hpp"

namespace atrs {

struct SimulationSettings {
  int cycles = 80;       ///< replanning cycles at most (fewer if the goal is reached), >= 1
  double period = 0.25;  ///< (s) time executed between two cycles, > 0
};

/// One cycle as the loop saw it, before its period is executed.
struct SimulatedCycle {
  int cycle = 0;
  double t = 0;          ///< (s) simulation time at the cycle's start
  State start;           ///< the vehicle's state then (the replanner's start)
  const ReplanResult* result = nullptr;
  double cpu_ms = 0;     ///< CPU time of the calling thread in Replanner::replan
};

struct SimulationResult {
  Trajectory executed;   ///< what the vehicle flew, one piece or more per period
  int cycles = 0;        ///< cycles run
  int failed = 0;        ///< cycles without success
  int splits = 0;        ///< splits over all cycles
  int start_clamped = 0, braking_pieces = 0;  ///< cycles with ReplanResult::start_clamped / start_braking
  bool reached_goal = false;
  double route_s = 0;    ///< (m) progress along the route at the last cycle
  /// Per cycle (ms): wall time of Replanner::replan, the calling thread's CPU time in it, and its stages.
  std::vector<double> latency_ms, cpu_ms, astar_ms, corridor_ms, solve_ms, inference_ms;
};

/// Runs the loop from `start` at t = 0; `on_cycle`, if set, sees every cycle. Throws
/// std::invalid_argument naming a bad setting.
SimulationResult simulate_replanning(Replanner& replanner, const State& start, const SimulationSettings& settings,
                                     const std::function<void(const SimulatedCycle&)>& on_cycle = {});

/// Nearest-rank percentile, q in [0, 100] (0 for an empty sample).
double percentile(std::vector<double> v, double q);
/// Median (0 for an empty sample).
double median(std::vector<double> v);

}  // namespace atrs
