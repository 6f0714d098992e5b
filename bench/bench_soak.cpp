// Replanner soak: many replanning cycles on one of the paper's maps while the map keeps changing,
// to show a leak (resident memory) or a drift in latency that short runs do not.
//
//   atrs_bench_soak [--map perlin|forest|maze] [--cycles 2000] [--seed 1] [--update-every 4]
//                   [--window 500] [--csv OUT.csv]
//
// The map and the global route are those of `atrs replan` (apps/cmd_replan.cpp): the map of
// MapSettings kind/seed (perlin at density 0.2), the front-end route of the first generator
// instance of the medium class (50-150 m). The vehicle is simulated as there: at cycle k (time
// k * 0.25 s) atrs::Replanner::replan runs from the state of the trajectory being executed
// (ReplannerOptions defaults: horizon 10 m, the tight solver preset; method none, the fixed
// structure, so that no policy file is read), then the active trajectory is executed for one
// period. A lap ends at the route's goal, or after 40 cycles without progress along the route (a
// map change blocked it); the next lap runs the route backwards from where the vehicle stands
// (a new Replanner on the current raw map: the goal of one lap is the start of the next), or, after a
// blocked lap, forwards again from the route's start.
//
// Every `update-every` cycles the map changes through Replanner::update_map, alternately: a random
// box (edges 0.5-2 m, beside the route 3-12 m ahead of the vehicle: its centre 1-3.5 m plus its
// half-diagonal off the route, never within 1.5 m of the vehicle) is set occupied, then, at the next
// change, that box is cleared (with whatever the map had in it), so obstacles do not pile up. The
// same changes go into the raw map the next lap starts from.
//
// Printed: the failed cycles (front end or solve), and per window of `window` cycles the wall-time
// latency of replan() (median, p99, max; nearest-rank) and the CPU time of the planning thread
// (median, p99), and VmRSS of /proc/self/status at the start (map built, before the first cycle),
// after each window, and at the end. Not a test: nothing is asserted; the figures are for
// docs/ROBUSTNESS.md.
#include <time.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <memory>
#include <optional>
#include <random>
#include <stdexcept>
#include <string>
#include <utility>
#include <vector>

#include "atrs/envgen/generator.hpp"
#include "atrs/planner.hpp"
#include "atrs/replanner.hpp"

using namespace atrs;

namespace {

double thread_cpu_ms() {
  timespec ts{};
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
  return 1e3 * static_cast<double>(ts.tv_sec) + 1e-6 * static_cast<double>(ts.tv_nsec);
}

/// VmRSS of this process (kB), from /proc/self/status.
long rss_kb() {
  std::ifstream f("/proc/self/status");
  for (std::string line; std::getline(f, line);)
    if (line.rfind("VmRSS:", 0) == 0) return std::strtol(line.c_str() + 6, nullptr, 10);
  return -1;
}

double percentile(std::vector<double> v, double q) {
  if (v.empty()) return 0.0;
  std::sort(v.begin(), v.end());
  const auto rank = static_cast<std::size_t>(std::ceil(q / 100.0 * static_cast<double>(v.size())));
  return v[std::clamp<std::size_t>(rank, 1, v.size()) - 1];
}

/// Arc length of the point of the polyline nearest to p.
double project(const std::vector<Eigen::Vector3d>& route, const Eigen::Vector3d& p) {
  double best = 1e300, s_best = 0, s = 0;
  for (std::size_t i = 1; i < route.size(); ++i) {
    const Eigen::Vector3d a = route[i - 1], d = route[i] - a;
    const double len = d.norm();
    const double u = len > 0 ? std::clamp((p - a).dot(d) / (len * len), 0.0, 1.0) : 0.0;
    const double dist = (a + u * d - p).norm();
    if (dist < best) best = dist, s_best = s + u * len;
    s += len;
  }
  return s_best;
}

Eigen::Vector3d point_at(const std::vector<Eigen::Vector3d>& route, double s_query) {
  double s = 0;
  for (std::size_t i = 1; i < route.size(); ++i) {
    const double len = (route[i] - route[i - 1]).norm();
    if (s + len >= s_query && len > 0) return route[i - 1] + (s_query - s) / len * (route[i] - route[i - 1]);
    s += len;
  }
  return route.back();
}

double route_length(const std::vector<Eigen::Vector3d>& route) {
  double s = 0;
  for (std::size_t i = 1; i < route.size(); ++i) s += (route[i] - route[i - 1]).norm();
  return s;
}

struct SoakOptions {
  std::string map_kind = "perlin", csv_path;
  int cycles = 2000, update_every = 4, window = 500;
  std::uint64_t seed = 1;
};

/// Parses the command line; false (after printing why) on a bad one.
bool parse(int argc, char** argv, SoakOptions& o) {
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    auto value = [&]() -> std::string {
      if (i + 1 >= argc) throw std::invalid_argument(a + ": missing value");
      return argv[++i];
    };
    if (a == "--map") o.map_kind = value();
    else if (a == "--cycles") o.cycles = std::stoi(value());
    else if (a == "--seed") o.seed = std::stoull(value());
    else if (a == "--update-every") o.update_every = std::stoi(value());
    else if (a == "--window") o.window = std::stoi(value());
    else if (a == "--csv") o.csv_path = value();
    else {
      std::fprintf(stderr, "usage: atrs_bench_soak [--map perlin|forest|maze] [--cycles N] [--seed S] "
                           "[--update-every K] [--window W] [--csv OUT.csv]\n");
      return false;
    }
  }
  if (o.cycles < 1 || o.update_every < 1 || o.window < 1) {
    std::fprintf(stderr, "atrs_bench_soak: --cycles, --update-every and --window must be >= 1\n");
    return false;
  }
  return true;
}

/// The map changes of the header comment: alternately a random box set occupied beside the route
/// ahead of the vehicle, then that box cleared again, in the Replanner and in the raw map the next
/// lap starts from.
class MapChanger {
 public:
  MapChanger(std::uint64_t seed, envgen::VoxelMap& raw) : rng_(seed * 7919 + 17), raw_(raw) {}
  void change(Replanner& replanner, const std::vector<Eigen::Vector3d>& route, double length, const Eigen::Vector3d& at) {
    Eigen::Vector3d lo, hi;
    bool occupied;
    if (pending_) {
      lo = pending_->first, hi = pending_->second, occupied = false;
      pending_.reset();
    } else {
      const double s_here = project(route, at);
      const Eigen::Vector3d half(0.25 + 0.75 * unit_(rng_), 0.25 + 0.75 * unit_(rng_), 0.25 + 0.75 * unit_(rng_));
      const double angle = 2 * M_PI * unit_(rng_), off = 1.0 + half.head<2>().norm() + 2.5 * unit_(rng_);
      const Eigen::Vector3d centre = point_at(route, std::min(length, s_here + 3.0 + 9.0 * unit_(rng_))) +
                                     Eigen::Vector3d(off * std::cos(angle), off * std::sin(angle), 2 * unit_(rng_) - 1);
      lo = centre - half, hi = centre + half, occupied = true;
    }
    const Eigen::Vector3d near = at.cwiseMax(lo).cwiseMin(hi);  // the box's point nearest to the vehicle
    if (occupied && (near - at).norm() < 1.5) return;
    if (occupied) pending_ = std::make_pair(lo, hi);
    replanner.update_map(lo, hi, occupied);
    // The same change in the raw map (voxels whose centres lie in the box).
    for (int k = 0; k < raw_.nz(); ++k)
      for (int j = 0; j < raw_.ny(); ++j) {
        const Eigen::Vector3d cj = raw_.center(0, j, k);
        if (cj.y() < lo.y() || cj.y() > hi.y() || cj.z() < lo.z() || cj.z() > hi.z()) continue;
        for (int i = 0; i < raw_.nx(); ++i) {
          const double cx = raw_.center(i, j, k).x();
          if (cx >= lo.x() && cx <= hi.x()) raw_.set(i, j, k, occupied);
        }
      }
    (occupied ? set_ : cleared_)++;
  }
  int boxes_set() const { return set_; }
  int boxes_cleared() const { return cleared_; }

 private:
  std::mt19937_64 rng_;
  std::uniform_real_distribution<double> unit_{0.0, 1.0};
  envgen::VoxelMap& raw_;
  std::optional<std::pair<Eigen::Vector3d, Eigen::Vector3d>> pending_;  // the box set last, cleared next
  int set_ = 0, cleared_ = 0;
};

/// One table row: the latency and CPU figures of the last n cycles.
void print_window(const std::vector<double>& lat, const std::vector<double>& cpu, std::size_t n, int last_cycle,
                  int failed) {
  const std::vector<double> lw(lat.end() - static_cast<long>(n), lat.end()), cw(cpu.end() - static_cast<long>(n), cpu.end());
  std::printf("| %zu-%d | %d | %.2f | %.2f | %.2f | %.2f | %.2f | %ld |\n", lat.size() - n + 1, last_cycle, failed,
              percentile(lw, 50), percentile(lw, 99), percentile(lw, 100), percentile(cw, 50), percentile(cw, 99),
              rss_kb());
  std::fflush(stdout);
}

/// The failed cycles, runs of consecutive ones as a-b.
void print_failed(const std::vector<int>& failed_cycles) {
  std::printf("failed cycles:");
  for (std::size_t i = 0; i < failed_cycles.size();) {
    std::size_t j = i;
    while (j + 1 < failed_cycles.size() && failed_cycles[j + 1] == failed_cycles[j] + 1) ++j;
    if (j == i) std::printf(" %d", failed_cycles[i]);
    else std::printf(" %d-%d", failed_cycles[i], failed_cycles[j]);
    i = j + 1;
  }
  std::printf("%s\n", failed_cycles.empty() ? " none" : "");
}

}  // namespace

int main(int argc, char** argv) {
  SoakOptions o;
  if (!parse(argc, argv, o)) return 2;
  const long rss_process = rss_kb();

  envgen::GeneratorSettings gs;
  gs.map.kind = envgen::map_kind_from_string(o.map_kind);
  gs.map.seed = o.seed;
  gs.map.density = 0.2;
  gs.length = envgen::LengthClass::medium;
  const auto t_map = std::chrono::steady_clock::now();
  std::optional<envgen::GeneratedInstance> inst;
  envgen::VoxelMap raw;
  {
    const envgen::ProblemGenerator gen(gs, o.seed);
    for (std::uint64_t i = 0; i < 40 && !inst; ++i) inst = gen.generate(i);
    raw = gen.map();
  }
  if (!inst) {
    std::fprintf(stderr, "atrs_bench_soak: no medium route on the %s map in 40 draws\n", o.map_kind.c_str());
    return 1;
  }
  const std::vector<Eigen::Vector3d> forward = inst->problem.knots;
  const std::vector<Eigen::Vector3d> backward(forward.rbegin(), forward.rend());
  const double length = route_length(forward);
  ReplannerOptions ropt;
  ropt.planner.method = PlannerMethod::none;
  const double period = 0.25;

  std::vector<Eigen::Vector3d> route = forward;
  auto replanner = std::make_unique<Replanner>(raw, route, ropt);
  const double setup_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t_map).count();
  const long rss_start = rss_kb();
  std::printf("soak: map %s (seed %llu), route %.1f m, %d segments; map, route and Replanner %.1f s; "
              "VmRSS %ld kB at process start, %ld kB before the first cycle\n",
              o.map_kind.c_str(), static_cast<unsigned long long>(o.seed), length, inst->problem.num_segments(), setup_s,
              rss_process, rss_start);

  MapChanger changes(o.seed, raw);
  std::FILE* csv = o.csv_path.empty() ? nullptr : std::fopen(o.csv_path.c_str(), "w");
  if (!o.csv_path.empty() && !csv) {
    std::fprintf(stderr, "atrs_bench_soak: cannot write %s\n", o.csv_path.c_str());
    return 1;
  }
  if (csv) std::fprintf(csv, "cycle,lap,success,front_end,status,total_ms,cpu_ms,route_s,rss_kb\n");

  State x;
  x.p = route.front();
  double t = 0, best_s = 0;
  int lap = 0, since_progress = 0, failed = 0, window_failed = 0, laps_done = 0, laps_blocked = 0;
  std::vector<double> lat, cpu;
  std::vector<int> failed_cycles;
  std::printf("| cycles | failed | latency median (ms) | p99 (ms) | max (ms) | CPU median (ms) | CPU p99 (ms) | VmRSS after (kB) |\n");
  std::printf("|---|---|---|---|---|---|---|---|\n");
  std::fflush(stdout);
  for (int c = 0; c < o.cycles; ++c) {
    if (c > 0 && c % o.update_every == 0) changes.change(*replanner, route, length, x.p);
    const double cpu0 = thread_cpu_ms();
    const ReplanResult rr = replanner->replan(x, t);
    cpu.push_back(thread_cpu_ms() - cpu0);
    lat.push_back(rr.total_ms);
    if (!rr.success) {
      ++failed;
      ++window_failed;
      failed_cycles.push_back(c);
    }
    // Execute one period of the active trajectory (at rest at its end, or where the vehicle is).
    t += period;
    if (replanner->has_trajectory()) x = state_at(replanner->trajectory(), t - replanner->trajectory_start());
    if (csv)
      std::fprintf(csv, "%d,%d,%d,%s,%s,%.4f,%.4f,%.3f,%ld\n", c, lap, rr.success ? 1 : 0, to_string(rr.front_end),
                   to_string(rr.plan.status), rr.total_ms, cpu.back(), rr.route_s, rss_kb());
    if (rr.route_s > best_s + 0.05) best_s = rr.route_s, since_progress = 0;
    else ++since_progress;
    const bool reached = replanner->goal_reached(x);
    if (reached || since_progress >= 40) {
      // Next lap: backwards from the goal, or (blocked) forwards again from the start.
      ++lap;
      if (reached) {
        ++laps_done;
        route = route.front() == forward.front() ? backward : forward;
      } else {
        ++laps_blocked;
        route = forward;
      }
      x = State{};
      x.p = route.front();
      t = 0;
      best_s = 0;
      since_progress = 0;
      replanner.reset();
      replanner = std::make_unique<Replanner>(raw, route, ropt);
    }
    if ((c + 1) % o.window == 0 || c + 1 == o.cycles) {
      print_window(lat, cpu, lat.size() % o.window ? lat.size() % o.window : static_cast<std::size_t>(o.window), c + 1,
                   window_failed);
      window_failed = 0;
    }
  }
  if (csv) std::fclose(csv);
  std::printf("soak: %d cycles, %d failed, %d laps to the goal, %d blocked laps restarted, %d boxes set, %d cleared; "
              "VmRSS %ld kB before the first cycle, %ld kB at the end\n",
              o.cycles, failed, laps_done, laps_blocked, changes.boxes_set(), changes.boxes_cleared(), rss_start,
              rss_kb());
  print_failed(failed_cycles);
  return 0;
}
