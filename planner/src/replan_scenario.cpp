#include "atrs/replan_scenario.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <numeric>
#include <optional>
#include <stdexcept>

#include "atrs/envgen/generator.hpp"

namespace atrs {

ReplanScenario generated_scenario(const GeneratedRouteSettings& s) {
  envgen::GeneratorSettings gs;
  gs.map.kind = s.map;
  gs.map.seed = s.seed;
  gs.map.density = s.density;
  gs.front_end.max_piece_length = s.max_piece;
  gs.length = envgen::classify_length(s.route_length);
  if (gs.length == envgen::LengthClass::short_) gs.min_start_goal_distance = std::min(10.0, 0.6 * s.route_length);
  const envgen::ProblemGenerator gen(gs, s.seed);
  ReplanScenario out;
  out.map = PlanningMap{gen.inflated_map(), gen.clearance_map()};
  out.raw_map = gen.map();
  std::uint64_t index = 0;
  const std::optional<envgen::GeneratedInstance> inst = gen.instance_near_length(s.route_length, s.draws, &index);
  if (!inst)
    throw std::runtime_error("no route within 15 % of the route length " + std::to_string(s.route_length) + " m in " +
                             std::to_string(s.draws) + " draws");
  out.route = inst->problem;
  char line[160];
  std::snprintf(line, sizeof line, "route %.1f m, %d segments (instance %llu); map %.2f s", inst->length,
                inst->problem.num_segments(), static_cast<unsigned long long>(index), gen.map_time());
  out.description = line;
  return out;
}

ReplanScenario cloud_scenario(const CloudRouteSettings& s, const envgen::CloudMapFields& fields,
                              const std::string& start_name, const std::string& goal_name) {
  envgen::CloudMapRequest req = s.cloud;
  req.keep_inside = {s.start, s.goal};
  envgen::CloudMap cm = envgen::load_cloud_map(req, fields);  // sizes checked before anything is allocated
  ReplanScenario out;
  out.raw_map = std::move(cm.raw);
  for (const auto& [name, q] : {std::pair<const std::string&, Eigen::Vector3d>{start_name, s.start}, {goal_name, s.goal}})
    if (out.raw_map.occupied_at(q)) throw std::invalid_argument(name + ": lies inside an obstacle of the map");
  out.map = PlanningMap::from_raw(out.raw_map, req.robot_radius, req.clearance);
  State s0, g0;
  s0.p = s.start;
  g0.p = s.goal;
  FrontEndSettings route_fe;  // the global route: the front end's defaults (no local A* box)
  route_fe.max_piece_length = s.max_piece;
  const FrontEndResult fe = build_problem(out.map, s0, g0, route_fe);
  if (fe.status != FrontEndStatus::ok)
    throw std::invalid_argument(start_name + "/" + goal_name + ": no global route on " + req.path + " (" +
                                to_string(fe.status) + (fe.message.empty() ? "" : ": " + fe.message) + ")");
  out.route = fe.problem;
  out.description = "cloud " + req.path + ", " + std::to_string(cm.points) + " points, route " +
                    std::to_string(out.route.num_segments()) + " segments";
  return out;
}

std::vector<OfflinePlan> plan_route_offline(const Problem& route, PlannerOptions options,
                                            const std::vector<PlannerMethod>& methods) {
  std::vector<OfflinePlan> out;
  const std::string policy = options.policy_path;
  for (const PlannerMethod m : methods) {
    options.method = m;
    options.policy_path = m == PlannerMethod::policy ? policy : "";
    Planner planner(options);
    out.push_back({m, planner.plan(route)});
  }
  return out;
}

SampleStats sample_stats(const std::vector<double>& v) {
  SampleStats s;
  s.median = median(v);
  s.p99 = percentile(v, 99);
  s.max = percentile(v, 100);
  s.mean = v.empty() ? 0.0 : std::accumulate(v.begin(), v.end(), 0.0) / static_cast<double>(v.size());
  return s;
}

ReplanStatistics replan_statistics(const SimulationResult& sim) {
  ReplanStatistics st;
  st.latency = sample_stats(sim.latency_ms);
  st.cpu = sample_stats(sim.cpu_ms);
  st.astar = sample_stats(sim.astar_ms);
  st.corridor = sample_stats(sim.corridor_ms);
  st.solve = sample_stats(sim.solve_ms);
  st.inference = sample_stats(sim.inference_ms);
  const Trajectory& exec = sim.executed;
  const int steps = 200 * static_cast<int>(std::ceil(exec.total_duration()));
  for (int k = 1; k <= steps; ++k) {
    const double dt = exec.total_duration() / steps;
    st.executed_length += (exec.position(k * dt) - exec.position((k - 1) * dt)).norm();
  }
  return st;
}

MapSlice write_map_slice(const std::string& path, const envgen::VoxelMap& map, const std::vector<Eigen::Vector3d>& points,
                         double margin) {
  if (points.empty()) throw std::invalid_argument("write_map_slice: no points");
  Eigen::Vector3d lo = points.front(), hi = points.front();
  for (const auto& q : points) lo = lo.cwiseMin(q), hi = hi.cwiseMax(q);
  const Eigen::Vector3i a = map.voxel_of(lo - Eigen::Vector3d::Constant(margin)).cwiseMax(Eigen::Vector3i::Zero());
  const Eigen::Vector3i b = map.voxel_of(hi + Eigen::Vector3d::Constant(margin))
                                .cwiseMin(Eigen::Vector3i(map.nx() - 1, map.ny() - 1, map.nz() - 1));
  const int w = b.x() - a.x() + 1, h = b.y() - a.y() + 1;
  std::vector<unsigned char> img(static_cast<size_t>(w) * static_cast<size_t>(h));
  for (int j = 0; j < h; ++j)
    for (int i = 0; i < w; ++i) {
      int occ = 0;
      for (int k = 0; k < map.nz(); ++k) occ += map.occupied(a.x() + i, a.y() + j, k) ? 1 : 0;
      img[static_cast<size_t>(h - 1 - j) * static_cast<size_t>(w) + static_cast<size_t>(i)] =
          static_cast<unsigned char>(255 * occ / std::max(1, map.nz()));
    }
  std::ofstream f(path, std::ios::binary | std::ios::trunc);
  if (!f) throw std::runtime_error(path + ": cannot open for writing");
  f << "P5\n" << w << ' ' << h << "\n255\n";
  f.write(reinterpret_cast<const char*>(img.data()), static_cast<std::streamsize>(img.size()));
  if (!f) throw std::runtime_error(path + ": write failed");
  const Eigen::Vector3d origin = map.origin() + map.resolution() * a.cast<double>();
  MapSlice out;
  out.origin = origin.head<2>();
  out.resolution = map.resolution();
  out.width = w;
  out.height = h;
  return out;
}

}  // namespace atrs
