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
#include <cstdio>
#include <filesystem>
#include <memory>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "atrs/planner.hpp"
#include "atrs/replan_scenario.hpp"
#include "atrs/replan_simulation.hpp"
#include "atrs/replanner.hpp"
#include "atrs/solver/json_io.hpp"
#include "commands.hpp"
#include "replan_output.hpp"

namespace atrs::apps {

namespace {

void add_replan_options(CLI::App& app, const std::shared_ptr<ReplanOptions>& o) {
  app.add_option("--map", o->map, "Map kind")->check(CLI::IsMember({"perlin", "forest", "maze"}));
  app.add_option("--density", o->density, "Occupied fraction of a perlin map, in [0, 0.9]")->check(CLI::Range(0.0, 0.9));
  app.add_option("--seed", o->seed, "Seed of the map and of the route");
  app.add_option("--route-length", o->route_length, "Length of the global route (m), within 15 %")
      ->check(CLI::Range(15.0, 400.0));
  app.add_option("--horizon", o->horizon, "Local planning horizon along the route (m)")->check(CLI::Range(2.0, 100.0));
  app.add_option("--cycles", o->cycles, "Replanning cycles")->check(CLI::Range(1, 100000));
  app.add_option("--period", o->period, "Time executed between two cycles (s)")->check(CLI::Range(0.01, 10.0));
  app.add_option("--method", o->method, "none (TOP), heuristic, rule or atrs (default: atrs)")
      ->check(CLI::IsMember({"none", "top", "heuristic", "rule", "atrs"}));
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
}

}  // namespace

Command register_replan(CLI::App& app) {
  auto o = std::make_shared<ReplanOptions>();
  add_replan_options(app, o);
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
    CycleLog log;
    const SimulationResult sim = simulate_replanning(replanner, x0, {o->cycles, o->period},
                                                     [&log](const SimulatedCycle& c) { log.record(c); });
    const ReplanStatistics st = replan_statistics(sim);
    const Trajectory& exec = sim.executed;
    write_trajectory_json(out_path("executed.json"), exec);
    write_trajectory_csv(out_path("executed.csv"), exec, o->rate);
    write_text_file(out_path("cycles.csv"), log.csv());
    write_text_file(out_path("local.json"), log.local().dump() + "\n");
    const MapSlice slice = write_map_slice(out_path("map.pgm"), sc.raw_map, route, o->horizon);
    write_text_file(out_path("route.json"), route_json(sc, slice).dump() + "\n");
    const nlohmann::json s = replan_summary(*o, sc, end_speed, sim, st, global);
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

const CommandRegistration kReplanCommand{{"replan", register_replan,
                                       "Receding-horizon replanning along a global route through a generated map", 60, false}};
}  // namespace atrs::apps
