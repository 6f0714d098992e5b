#include "replan_output.hpp"

#include <cstdio>

#include "atrs/solver/json_io.hpp"

namespace atrs::apps {

namespace {

nlohmann::json vec(const Eigen::Vector3d& v) { return {v.x(), v.y(), v.z()}; }

double route_length(const std::vector<Eigen::Vector3d>& p) {
  double len = 0;
  for (size_t i = 1; i < p.size(); ++i) len += (p[i] - p[i - 1]).norm();
  return len;
}

}  // namespace

CycleLog::CycleLog() {
  csv_ << "cycle,t,success,front_end,status,segments_initial,segments,splits,iterations,astar_ms,corridor_ms,"
          "solve_ms,inference_ms,total_ms,cpu_ms,route_s,px,py,pz,speed,braking_piece\n";
}

void CycleLog::record(const SimulatedCycle& cycle) {
    const ReplanResult& rr = *cycle.result;
    const PlanResult& r = rr.plan;
    const State& x = cycle.start;
    char row[512];
    std::snprintf(row, sizeof row, "%d,%.4f,%d,%s,%s,%d,%d,%d,%d,%.4f,%.4f,%.4f,%.4f,%.4f,%.4f,%.4f,%.4f,%.4f,%.4f,%.4f,%d\n",
                  cycle.cycle, cycle.t, rr.success ? 1 : 0, to_string(rr.front_end), to_string(r.status), rr.segments_initial,
                  r.trajectory.num_segments(), r.num_splits, r.iterations, rr.astar_ms, rr.corridor_ms, rr.solve_ms,
                  rr.inference_ms, rr.total_ms, cycle.cpu_ms, rr.route_s, x.p.x(), x.p.y(), x.p.z(), x.v.norm(),
                  rr.start_braking ? 1 : 0);
    csv_ << row;
    nlohmann::json lc = {{"cycle", cycle.cycle}, {"t", cycle.t}, {"success", rr.success}, {"front_end", to_string(rr.front_end)},
                         {"start", vec(x.p)}, {"local_goal", vec(rr.local_goal.p)}, {"splits", r.num_splits}};
    if (!rr.message.empty()) lc["message"] = rr.message;
    if (rr.start_snapped) lc["start_snapped"] = true;
    if (rr.start_braking) lc["braking_piece"] = true;
    if (rr.front_end == FrontEndStatus::ok && !rr.success) lc["problem"] = nlohmann::json::parse(problem_to_json(rr.problem));
    if (r.trajectory.num_segments() > 0) {
      lc["trajectory"] = nlohmann::json::parse(trajectory_to_json(r.trajectory));
      lc["piece_split"] = r.piece_split;
    }
    local_.push_back(std::move(lc));
  }

nlohmann::json plan_summary(const PlanResult& r) {
  return {{"success", r.success},       {"status", to_string(r.status)}, {"iterations", r.iterations},
          {"splits", r.num_splits},     {"segments", r.trajectory.num_segments()},
          {"solve_ms", r.solve_ms},     {"inference_ms", r.inference_ms}, {"total_ms", r.total_ms},
          {"energy", r.trajectory.num_segments() ? r.trajectory.energy() : 0.0},
          {"duration", r.trajectory.total_duration()}};
}

nlohmann::json route_json(const ReplanScenario& scenario, const MapSlice& slice) {
  nlohmann::json rj = {{"format", "atrs-replan-route/1"}, {"points", nlohmann::json::array()}};
  for (const auto& q : scenario.route.knots) rj["points"].push_back(vec(q));
  rj["map_slice"] = {{"file", "map.pgm"},
                     {"origin", {slice.origin.x(), slice.origin.y()}},
                     {"resolution", slice.resolution},
                     {"width", slice.width},
                     {"height", slice.height},
                     {"value", "fraction of occupied voxels over the map height, 0-255; first row = largest y"}};
  rj["meta"] = nlohmann::json::parse(scenario.route.meta);
  return rj;
}

nlohmann::json replan_summary(const ReplanOptions& o, const ReplanScenario& scenario, double end_speed,
                              const SimulationResult& sim, const ReplanStatistics& st, const nlohmann::json& global) {
  const Trajectory& exec = sim.executed;
  nlohmann::json s;
  s["format"] = "atrs-replan/1";
  s["map"] = o.cloud.empty()
                 ? nlohmann::json{{"kind", o.map}, {"seed", o.seed},
                                  {"density", o.map == "perlin" ? nlohmann::json(o.density) : nlohmann::json(scenario.raw_map.density())}}
                 : nlohmann::json{{"kind", "cloud"}, {"file", o.cloud}, {"density", scenario.raw_map.density()}};
  s["method"] = o.method;
  s["policy"] = o.policy;
  s["horizon_m"] = o.horizon;
  s["period_s"] = o.period;
  s["end_speed_mps"] = end_speed;
  s["solver_threads"] = o.threads;
  s["hard_cap_factor"] = o.hard_cap_factor;
  s["min_duration_s"] = o.min_duration;
  s["goal_direction"] = o.goal_direction;
  s["braking_piece"] = o.braking_piece == "on";
  s["solver_config"] = o.config.empty() ? std::string("built-in: CadmmSettings::tight_durations()") : o.config;
  s["cycles"] = sim.cycles;
  s["failed_cycles"] = sim.failed;
  s["splits"] = sim.splits;
  s["start_state_clamped"] = sim.start_clamped;
  s["braking_piece_cycles"] = sim.braking_pieces;
  s["reached_goal"] = sim.reached_goal;
  s["latency_ms_median"] = st.latency.median;
  s["latency_ms_p99"] = st.latency.p99;
  s["latency_ms_mean"] = st.latency.mean;
  s["latency_ms_max"] = st.latency.max;
  s["latency_cpu_ms_median"] = st.cpu.median;
  s["latency_cpu_ms_p99"] = st.cpu.p99;
  s["stage_ms_median"] = {{"astar", st.astar.median},
                          {"corridor", st.corridor.median},
                          {"solve", st.solve.median},
                          {"inference", st.inference.median}};
  s["stage_ms_p99"] = {{"astar", st.astar.p99}, {"corridor", st.corridor.p99}, {"solve", st.solve.p99}, {"inference", st.inference.p99}};
  s["route_length_m"] = route_length(scenario.route.knots);
  s["route_progress_m"] = sim.route_s;
  s["executed_duration_s"] = exec.total_duration();
  s["executed_length_m"] = st.executed_length;
  s["global"] = global;
  s["note"] = "latency = wall time of a cycle (projection, local A*, corridors, solve incl. inference); "
              "p99 is the nearest-rank percentile; latency_cpu_* = CPU time of the planning thread in the cycle "
              "(what the cycle costs without preemption by other processes)";
  return s;
}

}  // namespace atrs::apps
