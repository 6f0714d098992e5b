// atrs replan: online receding-horizon replanning along a global route through a generated map,
// plus the offline plan of the whole route (TOP vs heuristic vs ATRS). The cycle (steps 1-4 below)
// is atrs::Replanner (planner/include/atrs/replanner.hpp), the simulated executor
// atrs::simulate_replanning (atrs/replan_simulation.hpp), the map, the route, the offline plans
// and the statistics atrs/replan_scenario.hpp; this file parses, calls and writes.
//
// Global route: the front-end path of one ProblemGenerator instance on the map (A* + line-of-sight
// shortening, pieces <= max_piece), the first instance whose route length is within 15 % of
// --route-length. Online, at cycle k (time t_k = k * period) the vehicle is in the state x_k of
// the trajectory it is executing (start: at rest at the route start). The cycle
//   1. projects x_k.p onto the route (arc length s_k, never moving backwards),
//   2. takes the local goal g_k = route(s_k + horizon) (the route's end if closer), passed at --end-speed
//      (at rest at the route's end) along the local path's last piece (--goal-direction path; the
//      route's tangent there can point across the local corridor),
//   3. builds the local problem from x_k (p, v, a) to g_k: local A*, corridors (atrs::build_problem),
//   4. solves it with the chosen method (atrs::Planner),
// and, if the solve succeeds, the vehicle switches to the new trajectory at t_k; otherwise it keeps
// the previous one (a failed cycle). It then executes [t_k, t_k + period]. Latency = wall time of
// steps 1-4, split into A* (with shortening and piece splitting), corridors (with durations),
// solve (setup, iterations, splits) and inference.
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <memory>
#include <numeric>
#include <optional>
#include <sstream>
#include <string>
#include <vector>


#include <nlohmann/json.hpp>

#include "atrs/planner.hpp"
#include "atrs/replan_scenario.hpp"
#include "atrs/replan_simulation.hpp"
#include "atrs/replanner.hpp"
#include "atrs/solver/json_io.hpp"
#include "commands.hpp"

namespace atrs::apps {

namespace {

struct ReplanOptions {
  std::string map = "perlin";
  double density = 0.2;
  std::uint64_t seed = 1;
  double route_length = 85.0;
  double horizon = 10.0;
  int cycles = 80;
  double period = 0.25;
  std::string method;
  std::string policy;
  std::string config;
  int threads = 1;
  double max_piece = 4.5;
  double rate = 50.0;
  double end_speed = -1;  // < 0: the front end's cruise speed
  double hard_cap_factor = 1.0;
  double min_duration = 0.05;
  std::string goal_direction = "path";
  std::string braking_piece = "on";
  std::string out;
  // --cloud: the user's own map (PLY) and the route's ends
  std::string cloud, start, goal;
  double resolution = 0, robot_radius = 0.3, clearance = 0.5;
};

nlohmann::json vec(const Eigen::Vector3d& v) { return {v.x(), v.y(), v.z()}; }

nlohmann::json plan_summary(const PlanResult& r) {
  return {{"success", r.success},       {"status", to_string(r.status)}, {"iterations", r.iterations},
          {"splits", r.num_splits},     {"segments", r.trajectory.num_segments()},
          {"solve_ms", r.solve_ms},     {"inference_ms", r.inference_ms}, {"total_ms", r.total_ms},
          {"energy", r.trajectory.num_segments() ? r.trajectory.energy() : 0.0},
          {"duration", r.trajectory.total_duration()}};
}

}  // namespace

Command register_replan(CLI::App& app) {
  auto o = std::make_shared<ReplanOptions>();
  app.add_option("--map", o->map, "Map kind")->check(CLI::IsMember({"perlin", "forest", "maze"}));
  app.add_option("--density", o->density, "Occupied fraction of a perlin map, in [0, 0.9]")->check(CLI::Range(0.0, 0.9));
  app.add_option("--seed", o->seed, "Seed of the map and of the route");
  app.add_option("--route-length", o->route_length, "Length of the global route (m), within 15 %")
      ->check(CLI::Range(15.0, 400.0));
  app.add_option("--horizon", o->horizon, "Local planning horizon along the route (m)")->check(CLI::Range(2.0, 100.0));
  app.add_option("--cycles", o->cycles, "Replanning cycles")->check(CLI::Range(1, 100000));
  app.add_option("--period", o->period, "Time executed between two cycles (s)")->check(CLI::Range(0.01, 10.0));
  app.add_option("--method", o->method, "none (TOP), heuristic or atrs (default: atrs)")
      ->check(CLI::IsMember({"none", "top", "heuristic", "atrs"}));
  app.add_option("--policy", o->policy,
                 "TorchScript policy (atrs export; default: the shipped data/models/atrs_policy.pt next to this binary)")
      ->check(CLI::ExistingFile);
  app.add_option("-c,--config", o->config,
                 "Solver settings JSON (default: the tight-duration preset, atrs config --preset tight)")
      ->check(CLI::ExistingFile);
  app.add_option("-t,--threads", o->threads, "Solver threads")->check(CLI::Range(0, 256));
  app.add_option("--max-piece", o->max_piece, "Front-end pieces are at most this long (m)")->check(CLI::Range(0.5, 50.0));
  app.add_option("--rate", o->rate, "Sample rate of executed.csv (Hz)")->check(CLI::Range(1.0, 10000.0));
  app.add_option("--end-speed", o->end_speed,
                 "Speed at a local goal along the route (m/s; default: the cruise speed 0.6 v_max; 0: stop at every "
                 "local goal); lowered so that the vehicle can brake for the route's end")
      ->check(CLI::Range(0.0, 100.0));
  app.add_option("--hard-cap-factor", o->hard_cap_factor,
                 "No split once a local chain has ceil(this * N_max) segments (N_max = ceil(1.5 N_0)); bounds the "
                 "latency (training used 2)")
      ->check(CLI::Range(1.0, 10.0));
  app.add_option("--min-duration", o->min_duration, "Initial duration of a local segment at least this (s)")
      ->check(CLI::Range(0.01, 10.0));
  app.add_option("--goal-direction", o->goal_direction,
                 "Direction of the local goal's velocity: path (the local path's last piece, inside the last "
                 "corridor) or route (the global route's tangent)")
      ->check(CLI::IsMember({"path", "route"}));
  app.add_option("--braking-piece", o->braking_piece,
                 "on: a local path begins with the start's straight stop when that stop leaves the first corridor "
                 "(FrontEndSettings::start_braking_piece); off: the plain A* path")
      ->check(CLI::IsMember({"on", "off"}));
  app.add_option("--cloud", o->cloud, "Replan on this point cloud (PLY) instead of a generated map (with --start, --goal)")
      ->check(CLI::ExistingFile);
  app.add_option("--start", o->start, "With --cloud: the route's start x,y,z");
  app.add_option("--goal", o->goal, "With --cloud: the route's goal x,y,z");
  app.add_option("--resolution", o->resolution, "With --cloud: voxel edge (m; default: the file's atrs comment, else 0.25)");
  app.add_option("--robot-radius", o->robot_radius, "With --cloud: obstacle inflation (m)")->check(CLI::NonNegativeNumber);
  app.add_option("--clearance", o->clearance, "With --cloud: extra clearance A* prefers (m)")->check(CLI::NonNegativeNumber);
  app.add_option("-o,--out", o->out, "Output directory")->required();
  return [o]() {
    if (o->policy.empty()) o->policy = shipped_policy_path();
    if (o->method.empty()) o->method = "atrs";
    if (o->method == "atrs" && o->policy.empty())
      throw std::invalid_argument("--policy: required by --method atrs (no shipped policy next to this binary)");
    // The library's replanning defaults (ReplannerOptions::default_planner_options), then the flags.
    PlannerOptions popt = ReplannerOptions::default_planner_options();
    popt.method = planner_method_from_string(o->method);
    if (popt.method == PlannerMethod::policy) popt.policy_path = o->policy;
    // Solver: the library default (the tight-duration preset, CadmmSettings::tight_durations()) unless -c.
    if (!o->config.empty()) popt.solver = load_settings(o->config);
    popt.threads = o->threads;
    popt.hard_cap_factor = o->hard_cap_factor;
    popt.front_end.duration_floor.min_duration = o->min_duration;
    popt.front_end.max_piece_length = o->max_piece;
    popt.front_end.goal_velocity_along_path = o->goal_direction == "path";
    popt.front_end.start_braking_piece = o->braking_piece == "on";
    Planner planner(popt);
    check_writable_directory(o->out, "--out");  // before any work, like the other commands

    // The map and the global route: a generated map and one of its instances, or (--cloud) the
    // user's point cloud and the front end's path from --start to --goal.
    ReplanScenario sc;
    if (!o->cloud.empty()) {
      if (o->start.empty() || o->goal.empty()) throw std::invalid_argument("--cloud: --start and --goal are required");
      const auto sv = parse_numbers(o->start, 3, "--start"), gv = parse_numbers(o->goal, 3, "--goal");
      CloudRouteSettings cs;
      cs.cloud.path = o->cloud;
      cs.cloud.resolution = o->resolution;
      cs.cloud.robot_radius = o->robot_radius;
      cs.cloud.clearance = o->clearance;
      cs.start = Eigen::Vector3d(sv[0], sv[1], sv[2]);
      cs.goal = Eigen::Vector3d(gv[0], gv[1], gv[2]);
      cs.max_piece = o->max_piece;
      sc = cloud_scenario(cs, kCloudOptionNames, "--start", "--goal");
      sc.route.meta = nlohmann::json({{"cloud", o->cloud}}).dump();
    } else {
      std::fprintf(stderr, "replan: building %s map (seed %llu)...\n", o->map.c_str(),
                   static_cast<unsigned long long>(o->seed));
      sc = generated_scenario({envgen::map_kind_from_string(o->map), o->density, o->seed, o->route_length, o->max_piece});
    }
    std::fprintf(stderr, "replan: %s\n", sc.description.c_str());
    const Problem& global_problem = sc.route;
    const std::vector<Eigen::Vector3d>& route = global_problem.knots;
    double route_length = 0;
    for (size_t i = 1; i < route.size(); ++i) route_length += (route[i] - route[i - 1]).norm();

    namespace fs = std::filesystem;
    fs::create_directories(o->out);
    auto out_path = [&](const char* name) { return (fs::path(o->out) / name).string(); };

    // Offline: the whole route with every method (same solver settings and budget).
    nlohmann::json global;
    global["length_m"] = route_length;
    global["segments"] = global_problem.num_segments();
    {
      PlannerOptions g = popt;
      g.hard_cap_factor = PlannerOptions{}.hard_cap_factor;  // offline: the training setting
      g.policy_path = o->policy;
      std::vector<PlannerMethod> methods{PlannerMethod::none, PlannerMethod::heuristic};
      if (!o->policy.empty()) methods.push_back(PlannerMethod::policy);
      for (const OfflinePlan& op : plan_route_offline(global_problem, g, methods)) {
        const char* name = op.method == PlannerMethod::none ? "top" : op.method == PlannerMethod::policy ? "atrs" : "heuristic";
        global[name] = plan_summary(op.result);
        if (op.method == methods.back()) write_trajectory_json(out_path("global_trajectory.json"), op.result.trajectory);
      }
    }

    // Online: the receding-horizon cycle is atrs::Replanner; the simulated execution stays here.
    ReplannerOptions ropt;
    ropt.planner = popt;
    ropt.horizon = o->horizon;
    ropt.end_speed = o->end_speed;
    Replanner replanner(std::move(sc.map), route, ropt);
    const double end_speed = o->end_speed >= 0 ? o->end_speed
                                                : popt.front_end.speed_factor * popt.front_end.limits.v_max;
    State x0;
    x0.p = route.front();
    nlohmann::json local = nlohmann::json::array();
    std::ostringstream csv;
    csv << "cycle,t,success,front_end,status,segments_initial,segments,splits,iterations,astar_ms,corridor_ms,"
           "solve_ms,inference_ms,total_ms,cpu_ms,route_s,px,py,pz,speed,braking_piece\n";
    auto record = [&](const SimulatedCycle& sc) {
      const ReplanResult& rr = *sc.result;
      const PlanResult& r = rr.plan;
      const State& x = sc.start;
      char row[512];
      std::snprintf(row, sizeof row, "%d,%.4f,%d,%s,%s,%d,%d,%d,%d,%.4f,%.4f,%.4f,%.4f,%.4f,%.4f,%.4f,%.4f,%.4f,%.4f,%.4f,%d\n",
                    sc.cycle, sc.t, rr.success ? 1 : 0, to_string(rr.front_end), to_string(r.status), rr.segments_initial,
                    r.trajectory.num_segments(), r.num_splits, r.iterations, rr.astar_ms, rr.corridor_ms, rr.solve_ms,
                    rr.inference_ms, rr.total_ms, sc.cpu_ms, rr.route_s, x.p.x(), x.p.y(), x.p.z(), x.v.norm(),
                    rr.start_braking ? 1 : 0);
      csv << row;
      nlohmann::json lc = {{"cycle", sc.cycle}, {"t", sc.t}, {"success", rr.success}, {"front_end", to_string(rr.front_end)},
                           {"start", vec(x.p)}, {"local_goal", vec(rr.local_goal.p)}, {"splits", r.num_splits}};
      if (!rr.message.empty()) lc["message"] = rr.message;
      if (rr.start_snapped) lc["start_snapped"] = true;
      if (rr.start_braking) lc["braking_piece"] = true;
      if (rr.front_end == FrontEndStatus::ok && !rr.success) lc["problem"] = nlohmann::json::parse(problem_to_json(rr.problem));
      if (r.trajectory.num_segments() > 0) {
        lc["trajectory"] = nlohmann::json::parse(trajectory_to_json(r.trajectory));
        lc["piece_split"] = r.piece_split;
      }
      local.push_back(std::move(lc));
    };
    const SimulationResult sim = simulate_replanning(replanner, x0, {o->cycles, o->period}, record);
    const ReplanStatistics st = replan_statistics(sim);
    const Trajectory& exec = sim.executed;
    write_trajectory_json(out_path("executed.json"), exec);
    write_trajectory_csv(out_path("executed.csv"), exec, o->rate);
    write_text_file(out_path("cycles.csv"), csv.str());
    write_text_file(out_path("local.json"),
                    nlohmann::json({{"format", "atrs-replan-local/1"}, {"cycles", local}}).dump() + "\n");
    nlohmann::json rj = {{"format", "atrs-replan-route/1"}, {"points", nlohmann::json::array()}};
    for (const auto& q : route) rj["points"].push_back(vec(q));
    const MapSlice slice = write_map_slice(out_path("map.pgm"), sc.raw_map, route, o->horizon);
    rj["map_slice"] = {{"file", "map.pgm"},
                       {"origin", {slice.origin.x(), slice.origin.y()}},
                       {"resolution", slice.resolution},
                       {"width", slice.width},
                       {"height", slice.height},
                       {"value", "fraction of occupied voxels over the map height, 0-255; first row = largest y"}};
    rj["meta"] = nlohmann::json::parse(global_problem.meta);
    write_text_file(out_path("route.json"), rj.dump() + "\n");

    nlohmann::json s;
    s["format"] = "atrs-replan/1";
    s["map"] = o->cloud.empty()
                   ? nlohmann::json{{"kind", o->map}, {"seed", o->seed},
                                    {"density", o->map == "perlin" ? nlohmann::json(o->density) : nlohmann::json(sc.raw_map.density())}}
                   : nlohmann::json{{"kind", "cloud"}, {"file", o->cloud}, {"density", sc.raw_map.density()}};
    s["method"] = o->method;
    s["policy"] = o->policy;
    s["horizon_m"] = o->horizon;
    s["period_s"] = o->period;
    s["end_speed_mps"] = end_speed;
    s["solver_threads"] = o->threads;
    s["hard_cap_factor"] = o->hard_cap_factor;
    s["min_duration_s"] = o->min_duration;
    s["goal_direction"] = o->goal_direction;
    s["braking_piece"] = o->braking_piece == "on";
    s["solver_config"] = o->config.empty() ? std::string("built-in: CadmmSettings::tight_durations()") : o->config;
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
    s["route_length_m"] = route_length;
    s["route_progress_m"] = sim.route_s;
    s["executed_duration_s"] = exec.total_duration();
    s["executed_length_m"] = st.executed_length;
    s["global"] = global;
    s["note"] = "latency = wall time of a cycle (projection, local A*, corridors, solve incl. inference); "
                "p99 is the nearest-rank percentile; latency_cpu_* = CPU time of the planning thread in the cycle "
                "(what the cycle costs without preemption by other processes)";
    write_text_file(out_path("summary.json"), s.dump(2) + "\n");
    std::printf("replan: %d cycles, %d failed, %d splits; latency median %.2f ms, p99 %.2f ms (A* %.2f, corridors "
                "%.2f, solve %.2f, inference %.2f ms median)\n",
                sim.cycles, sim.failed, sim.splits, st.latency.median, st.latency.p99, st.astar.median, st.corridor.median,
                st.solve.median, st.inference.median);
    std::printf("global route %.1f m, %d segments:", route_length, global_problem.num_segments());
    for (const auto& [k, v] : global.items())
      if (v.is_object())
        std::printf(" %s %d iterations (%s, %d splits);", k.c_str(), v["iterations"].get<int>(),
                    v["success"].get<bool>() ? "success" : "no success", v["splits"].get<int>());
    std::printf("\n");
    return 0;
  };
}

}  // namespace atrs::apps
