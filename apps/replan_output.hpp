#pragma once
// The files `atrs replan` writes (docs/FORMATS.md): cycles.csv and local.json per cycle, route.json,
// summary.json. Internal to apps/; the run itself is cmd_replan.cpp.

#include <cstdint>
#include <sstream>
#include <string>

#include <nlohmann/json.hpp>

#include "atrs/replan_scenario.hpp"
#include "atrs/replan_simulation.hpp"

namespace atrs::apps {

/// atrs replan's command line (cmd_replan.cpp registers and documents each flag).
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

/// One row of cycles.csv and one entry of local.json per cycle.
class CycleLog {
 public:
  CycleLog();
  void record(const SimulatedCycle& cycle);
  std::string csv() const { return csv_.str(); }
  nlohmann::json local() const { return {{"format", "atrs-replan-local/1"}, {"cycles", local_}}; }

 private:
  std::ostringstream csv_;
  nlohmann::json local_ = nlohmann::json::array();
};

/// A plan's summary in summary.json's "global".
nlohmann::json plan_summary(const PlanResult& r);
/// route.json: the route's points, the map slice written beside it, the route problem's meta.
nlohmann::json route_json(const ReplanScenario& scenario, const MapSlice& slice);
/// summary.json: the options, the run's counts and statistics, the offline plans (`global`).
nlohmann::json replan_summary(const ReplanOptions& o, const ReplanScenario& scenario, double end_speed,
                              const SimulationResult& sim, const ReplanStatistics& st, const nlohmann::json& global);

}  // namespace atrs::apps
