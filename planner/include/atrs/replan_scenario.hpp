#pragma once
// What surrounds a replanning run, shared by `atrs replan` and a user's own study: the map and
// the global route (an instance of a generated map, or a point cloud with a start and a goal),
// the offline plan of the whole route by several methods, the statistics of a simulated run
// (atrs::simulate_replanning), and a top view of the map for pictures.
//
//   atrs::ReplanScenario sc = atrs::generated_scenario({});         // Map A, an 85 m route
//   atrs::Replanner replanner(sc.map, sc.route.knots, options);
//   atrs::SimulationResult sim = atrs::simulate_replanning(replanner, start, {80, 0.25});
//   atrs::ReplanStatistics st = atrs::replan_statistics(sim);       // st.latency.median, ...

#include <cstdint>
#include <string>
#include <vector>

#include "atrs/envgen/maps.hpp"
#include "atrs/envgen/point_cloud.hpp"
#include "atrs/planner.hpp"
#include "atrs/replan_simulation.hpp"

namespace atrs {

struct ReplanScenario {
  envgen::VoxelMap raw_map;  ///< occupancy before inflation (for pictures and the density)
  PlanningMap map;           ///< the inflated and clearance maps the replanner plans on
  Problem route;             ///< the global route's front-end problem: route.knots is its polyline
  std::string description;   ///< one line saying what was built, for a log
};

/// The global route of a generated map: the first ProblemGenerator instance within 5 % of
/// route_length, else the closest one within 15 %, out of `draws`.
struct GeneratedRouteSettings {
  envgen::MapKind map = envgen::MapKind::perlin;
  double density = 0.2;      ///< occupied fraction of a perlin map
  std::uint64_t seed = 1;    ///< the map's and the instances' seed
  double route_length = 85;  ///< m
  double max_piece = 4.5;    ///< m, front-end pieces at most this long
  int draws = 40;
};
/// Throws std::runtime_error when no draw is within 15 %.
ReplanScenario generated_scenario(const GeneratedRouteSettings& settings);

/// The global route on a point cloud: the front end's path from start to goal.
struct CloudRouteSettings {
  envgen::CloudMapRequest cloud;  ///< the file and its voxelization (start and goal are kept inside)
  Eigen::Vector3d start = Eigen::Vector3d::Zero(), goal = Eigen::Vector3d::Zero();
  double max_piece = 4.5;         ///< m
};
/// Throws std::invalid_argument naming the caller's field: `fields` for the cloud's sizes,
/// `start_name` / `goal_name` for an end inside an obstacle or without a route.
ReplanScenario cloud_scenario(const CloudRouteSettings& settings, const envgen::CloudMapFields& fields,
                              const std::string& start_name = "start", const std::string& goal_name = "goal");

/// The whole route planned once by each method, with `options` otherwise unchanged.
struct OfflinePlan {
  PlannerMethod method = PlannerMethod::none;
  PlanResult result;
};
std::vector<OfflinePlan> plan_route_offline(const Problem& route, PlannerOptions options,
                                            const std::vector<PlannerMethod>& methods);

/// Median, nearest-rank 99th percentile, mean and maximum of a sample (zeros when empty).
struct SampleStats {
  double median = 0, p99 = 0, mean = 0, max = 0;
};
SampleStats sample_stats(const std::vector<double>& v);

/// Per-cycle statistics of a simulated run (ms), and the flown path's length.
struct ReplanStatistics {
  SampleStats latency, cpu, astar, corridor, solve, inference;
  double executed_length = 0;  ///< m, summed over 200 samples per second of the executed trajectory
};
ReplanStatistics replan_statistics(const SimulationResult& sim);

/// A top view of `map` over the box of `points` grown by `margin` (m), written as a binary PGM:
/// grey 255 x (the fraction of occupied voxels in the column), the first row at the largest y.
struct MapSlice {
  Eigen::Vector2d origin = Eigen::Vector2d::Zero();  ///< m, the first column's and last row's corner
  double resolution = 0;                             ///< m per pixel
  int width = 0, height = 0;
};
/// Throws std::runtime_error when `path` cannot be written.
MapSlice write_map_slice(const std::string& path, const envgen::VoxelMap& map, const std::vector<Eigen::Vector3d>& points,
                         double margin);

}  // namespace atrs
