// atrs generate: build a map and draw a problem set on it (parallel over instances, OpenMP).
// Under mpirun every rank builds the map and draws its share of the instances (round robin over
// the index); rank 0 gathers them and writes the set. Instance i depends only on the seeds and i,
// so the file is the same whatever the number of ranks.
#include <atomic>
#include <chrono>
#include <csignal>
#include <cstdio>
#include <string>

#include <nlohmann/json.hpp>

#include "atrs/dist/comm.hpp"
#include "atrs/envgen/generator.hpp"
#include "atrs/solver/json_io.hpp"
#include "commands.hpp"
#include "progress.hpp"

namespace atrs::apps {

namespace {

std::atomic<bool> g_interrupted{false};
extern "C" void on_sigint(int) { g_interrupted.store(true); }

struct GenerateOptions {
  std::string map = "perlin";
  double density = 0.2;
  std::string length = "short";
  int count = 10;
  std::uint64_t seed = 1;
  std::uint64_t map_seed = 0;  // 0: same as seed
  double resolution = 0.25;
  double robot_radius = 0.3;
  double speed_factor = 0.6;
  double max_piece = 4.5;
  double min_piece = 1.0;
  double duration_ratio = 0.3;
  std::string out;
  std::string map_out;
};

}  // namespace

Command register_generate(CLI::App& app) {
  auto o = std::make_shared<GenerateOptions>();
  app.add_option("--map", o->map, "Map kind")->check(CLI::IsMember({"perlin", "forest", "maze"}));
  app.add_option("--density", o->density, "Occupied fraction of a perlin map, in [0, 0.9]")->check(CLI::Range(0.0, 0.9));
  app.add_option("--length", o->length, "Path length class")->check(CLI::IsMember({"short", "medium", "long"}));
  app.add_option("--count", o->count, "Number of instances")->check(CLI::Range(1, 100000));
  app.add_option("--seed", o->seed, "Seed of the instances (and of the map unless --map-seed)");
  app.add_option("--map-seed", o->map_seed, "Seed of the map (default: --seed)");
  app.add_option("--resolution", o->resolution, "Voxel size (m)")->check(CLI::Range(0.05, 1.0));
  app.add_option("--robot-radius", o->robot_radius, "Obstacle inflation (m)")->check(CLI::Range(0.0, 5.0));
  app.add_option("--speed-factor", o->speed_factor, "Initial durations: cruise speed as a fraction of v_max")
      ->check(CLI::Range(0.05, 1.0));
  app.add_option("--max-piece", o->max_piece, "Front-end pieces are at most this long (m)")->check(CLI::Range(0.5, 50.0));
  app.add_option("--min-piece", o->min_piece,
                 "Front-end pieces shorter than this (m) are merged or moved away wherever the map allows; 0: off")
      ->check(CLI::Range(0.0, 50.0));
  app.add_option("--duration-ratio", o->duration_ratio,
                 "No initial duration below this fraction of a neighbour's (0: off; with --min-piece 0 this "
                 "reproduces the sets of the front end without short-piece removal)")
      ->check(CLI::Range(0.0, 1.0));
  app.add_option("--out", o->out, "Problem set to write (atrs-problems/1 JSON)")->required();
  app.add_option("--map-out", o->map_out, "Also write the map's occupied voxel centres as binary PLY");
  return [o]() {
    check_writable_file(o->out, "--out");
    if (!o->map_out.empty()) check_writable_file(o->map_out, "--map-out");
    envgen::GeneratorSettings st;
    st.map.kind = envgen::map_kind_from_string(o->map);
    st.map.seed = o->map_seed ? o->map_seed : o->seed;
    st.map.density = o->density;
    st.map.resolution = o->resolution;
    st.robot_radius = o->robot_radius;
    st.front_end.speed_factor = o->speed_factor;
    st.front_end.max_piece_length = o->max_piece;
    st.front_end.min_piece_length = o->min_piece;
    st.front_end.duration_floor.neighbour_ratio = o->duration_ratio;
    st.length = envgen::length_class_from_string(o->length);
    dist::Comm& comm = dist::Comm::world();
    const bool talk = comm.rank() == 0;  // one voice per job
    if (talk)
      std::fprintf(stderr, "generate: building %s map (seed %llu)...\n", o->map.c_str(),
                 static_cast<unsigned long long>(st.map.seed));
    const envgen::ProblemGenerator gen(st, o->seed);
    if (talk)
      std::fprintf(stderr, "generate: map %dx%dx%d voxels, occupied %.4f, inflated %.4f (%.2f s)\n", gen.map().nx(),
                 gen.map().ny(), gen.map().nz(), gen.map().density(), gen.inflated_map().density(), gen.map_time());
    if (!o->map_out.empty() && talk)
      write_file_atomically(o->map_out, [&](const std::string& tmp) { gen.map().write_ply(tmp); });
    g_interrupted.store(false);
    StopSignals stop_signals(on_sigint);
    int failures = 0;
    envgen::StageTimes times;
    const auto t0 = std::chrono::steady_clock::now();
    std::vector<Problem> problems;
    if (!comm.distributed()) {
      const auto instances = gen.generate_set(o->count, progress_bar, &g_interrupted, &failures, &times);
      for (const auto& in : instances) problems.push_back(in.problem);
    } else {
      // This rank's share, as JSON; rank 0 puts the shares back in index order.
      nlohmann::json mine;
      try {
        dist::fault_point("generate");
        const auto share = gen.generate_shard(o->count, comm.rank(), comm.size(),
                                              comm.rank() == 0 ? std::function<void(int, int)>(progress_bar)
                                                               : std::function<void(int, int)>(),
                                              &g_interrupted);
        mine["instances"] = nlohmann::json::array();
        for (const auto& in : share)
          mine["instances"].push_back(in ? nlohmann::json{{"problem", problem_to_json(in->problem)},
                                                          {"astar", in->astar_time}, {"corridor", in->corridor_time}}
                                         : nlohmann::json(nullptr));
        mine["interrupted"] = g_interrupted.load();
      } catch (const std::exception& e) {
        mine = nlohmann::json{{"error", e.what()}};
      }
      const auto shares = comm.gather(mine.dump());
      if (comm.rank() == 0) {
        std::vector<nlohmann::json> parsed;
        for (int r = 0; r < comm.size(); ++r) {
          parsed.push_back(nlohmann::json::parse(shares[static_cast<std::size_t>(r)]));
          if (parsed.back().contains("error"))
            throw std::runtime_error("generate: rank " + std::to_string(r) + " of " + std::to_string(comm.size()) +
                                     " failed (" + parsed.back()["error"].get<std::string>() + "); nothing written");
          if (parsed.back().value("interrupted", false)) g_interrupted.store(true);
        }
        for (int i = 0; i < o->count; ++i) {
          const auto& slot = parsed[static_cast<std::size_t>(i % comm.size())]["instances"][static_cast<std::size_t>(i / comm.size())];
          if (slot.is_null()) {
            ++failures;
            continue;
          }
          problems.push_back(problem_from_json(slot["problem"].get<std::string>()));
          times.astar += slot["astar"].get<double>();
          times.corridor += slot["corridor"].get<double>();
        }
      }
    }
    const double wall = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    stop_signals.restore();
    if (comm.rank() != 0) return g_interrupted.load() ? 130 : 0;
    // An interrupted run keeps what it made, but not under the requested name: scripts that skip a
    // set whose file exists must not take a partial set for the whole one.
    const bool interrupted = g_interrupted.load();
    const std::string path = interrupted ? o->out + ".partial" : o->out;
    save_problem_set(path, problems);
    std::fprintf(stderr,
                 "generate: wrote %zu problems to %s (%d not generated%s); instances %.2f s wall, "
                 "A* %.2f s, corridors %.2f s (CPU, summed)%s\n",
                 problems.size(), path.c_str(), failures,
                 interrupted ? (", interrupted: " + o->out + " not written").c_str() : "", wall,
                 times.astar, times.corridor,
                 comm.distributed() ? (", " + std::to_string(comm.size()) + " ranks").c_str() : "");
    return interrupted ? 130 : 0;
  };
}

const CommandRegistration kGenerateCommand{{"generate", register_generate,
                                       "Generate a map and a problem set on it", 20, true}};
}  // namespace atrs::apps
