// envgen: corridors are safe and chained, generation is reproducible, instances survive a JSON
// round trip, and the fixed-structure solver handles generated Map A instances.
#include <catch2/catch.hpp>

#include <nlohmann/json.hpp>

#include "atrs/envgen/generator.hpp"
#include "atrs/solver/cadmm.hpp"
#include "atrs/solver/json_io.hpp"

using namespace atrs;
using namespace atrs::envgen;

namespace {

GeneratorSettings small_settings(MapKind kind, std::uint64_t seed) {
  GeneratorSettings st;
  st.map.kind = kind;
  st.map.seed = seed;
  st.map.size = Eigen::Vector3d(70, 70, 5);
  st.map.forest_cubes = 2500 * 70 * 70 / (200 * 200);  // the paper's cube density on a smaller area
  st.map.maze_cells = 16;
  return st;
}

}  // namespace

TEST_CASE("instance_near_length picks the first draw within 5 %, else the closest within 15 %", "[envgen]") {
  const ProblemGenerator gen(small_settings(MapKind::perlin, 5), 2);
  std::vector<std::optional<GeneratedInstance>> draws;
  for (std::uint64_t i = 0; i < 6; ++i) draws.push_back(gen.generate(i));
  REQUIRE(draws[0]);
  // Oracle: the same rule applied by hand to the draws, for targets near and away from them.
  for (const double target : {draws[0]->length, 1.1 * draws[0]->length, 0.5 * draws[0]->length}) {
    CAPTURE(target);
    std::optional<std::size_t> want;
    for (std::size_t i = 0; i < draws.size(); ++i) {
      if (!draws[i]) continue;
      const double err = std::abs(draws[i]->length - target);
      if (err <= 0.15 * target && (!want || err < std::abs(draws[*want]->length - target))) want = i;
      if (want && std::abs(draws[*want]->length - target) <= 0.05 * target) break;
    }
    std::uint64_t index = 99;
    const auto got = gen.instance_near_length(target, 6, &index);
    REQUIRE(got.has_value() == want.has_value());
    if (want) {
      CHECK(index == *want);
      CHECK(got->length == draws[*want]->length);
    }
  }
}

TEST_CASE("corridors contain their piece, share knots and hold no inflated obstacle centre", "[envgen]") {
  const MapKind kind = GENERATE(MapKind::perlin, MapKind::forest, MapKind::maze);
  CAPTURE(to_string(kind));
  const ProblemGenerator gen(small_settings(kind, 3), 11);
  const VoxelMap& occ = gen.inflated_map();
  // All occupied centres once, then a dense check of every polytope against them.
  std::vector<Eigen::Vector3d> obstacles;
  for (long idx = 0; idx < occ.size(); ++idx)
    if (occ.occupied(idx)) obstacles.push_back(occ.center(idx));
  int checked = 0;
  for (std::uint64_t i = 0; i < 4; ++i) {
    const auto inst = gen.generate(i);
    if (!inst) continue;
    ++checked;
    const Problem& pb = inst->problem;
    CAPTURE(i, pb.num_segments());
    for (int s = 0; s < pb.num_segments(); ++s) {
      const Polytope& P = pb.segments[s].corridor;
      for (int k = 0; k <= 20; ++k) {  // the piece, densely
        const Eigen::Vector3d p = pb.knots[s] + (pb.knots[s + 1] - pb.knots[s]) * (k / 20.0);
        REQUIRE(P.contains(p, 1e-9));
      }
      if (s + 1 < pb.num_segments()) REQUIRE(pb.segments[s + 1].corridor.contains(pb.knots[s + 1], 1e-9));
      // Bounded by the workspace.
      const Eigen::Vector3d outside[2] = {occ.origin() - Eigen::Vector3d::Constant(0.01),
                                          occ.upper() + Eigen::Vector3d::Constant(0.01)};
      for (const Eigen::Vector3d& c : outside) REQUIRE_FALSE(P.contains(c));
      long inside = 0;
      for (const auto& o : obstacles) inside += P.violation(o) < 0 ? 1 : 0;
      REQUIRE(inside == 0);
    }
    REQUIRE(pb.knots.front() == pb.start.p);
    REQUIRE(pb.knots.back() == pb.goal.p);
  }
  CHECK(checked >= 3);
}

TEST_CASE("front end: A* path is free and shortening keeps it free", "[envgen]") {
  const ProblemGenerator gen(small_settings(MapKind::perlin, 5), 2);
  const auto inst = gen.generate(0);
  REQUIRE(inst);
  const auto& raw = inst->astar_path;
  for (size_t i = 1; i < raw.size(); ++i) CHECK(gen.inflated_map().segment_free(raw[i - 1], raw[i]));
  const auto& knots = inst->problem.knots;
  for (size_t i = 1; i < knots.size(); ++i) {
    CHECK(gen.inflated_map().segment_free(knots[i - 1], knots[i]));
    CHECK((knots[i] - knots[i - 1]).norm() <= gen.settings().front_end.max_piece_length + 1e-9);
  }
  CHECK(path_length(knots) <= path_length(raw) + 1e-9);
  CHECK(classify_length(inst->length) == LengthClass::short_);
}

TEST_CASE("A*: the search box, its cover region and the whole-map fallback", "[envgen]") {
  // A wall between start and goal with one gap far above them: no path in the start/goal box.
  VoxelMap map({0, 0, 0}, 0.5, 40, 40, 3);
  for (int k = 0; k < 3; ++k)
    for (int j = 0; j < 32; ++j) map.set(8, j, k, true);  // x in [4, 4.5), y in [0, 16)
  const Eigen::Vector3d a(2, 10, 0.75), b(6, 10, 0.75);
  AStarSettings st;
  st.search_margin = 1.0;
  st.whole_map_fallback = false;
  CHECK_FALSE(astar(map, a, b, st).found);
  // Covering the route around the wall's end (the region known to hold a path) finds it in the box.
  st.cover_lo = {2, 10, 0.75};
  st.cover_hi = {6, 17, 0.75};
  const AStarResult covered = astar(map, a, b, st);
  REQUIRE(covered.found);
  for (size_t i = 1; i < covered.path.size(); ++i) CHECK(map.segment_free(covered.path[i - 1], covered.path[i]));
  CHECK(path_length(covered.path) >= 2 * 6.0 + 0.5);  // up past y = 16 and back down on both sides
  // An empty cover (lo > hi) is ignored; the whole-map fallback finds the same length.
  st.cover_lo = Eigen::Vector3d::Constant(1);
  st.cover_hi = Eigen::Vector3d::Constant(-1);
  CHECK_FALSE(astar(map, a, b, st).found);
  st.whole_map_fallback = true;
  const AStarResult whole = astar(map, a, b, st);
  REQUIRE(whole.found);
  CHECK(path_length(whole.path) == Approx(path_length(covered.path)).epsilon(0.05));
}

TEST_CASE("short pieces: merged or moved wherever the map allows, never through an obstacle", "[envgen]") {
  const MapKind kind = GENERATE(MapKind::perlin, MapKind::forest, MapKind::maze);
  CAPTURE(to_string(kind));
  GeneratorSettings st = small_settings(kind, 7);
  const ProblemGenerator gen(st, 3);
  const double Lmin = st.front_end.min_piece_length;
  REQUIRE(Lmin == 1.0);
  int before = 0, after = 0, instances = 0;
  for (std::uint64_t i = 0; i < 6; ++i) {
    const auto inst = gen.generate(i);
    if (!inst) continue;
    ++instances;
    // The generator's own knots: at least Lmin apart except the pieces meta counts as left.
    const auto& knots = inst->problem.knots;
    const nlohmann::json meta = nlohmann::json::parse(inst->problem.meta);
    CHECK(count_short_pieces(knots, Lmin) == meta["short_pieces"].get<int>());
    // Re-run the front end on the raw A* path on both maps, and against plain shortening.
    bool on_clearance = true;  // A* ran on the clearance map if its path is free there
    for (size_t k = 1; k < inst->astar_path.size(); ++k)
      on_clearance = on_clearance && gen.clearance_map().segment_free(inst->astar_path[k - 1], inst->astar_path[k]);
    const VoxelMap& planning = on_clearance ? gen.clearance_map() : gen.inflated_map();
    const auto plain = shorten_path(planning, inst->astar_path);
    const auto merged = shortened_pieces(planning, gen.inflated_map(), inst->astar_path, Lmin);
    REQUIRE(merged.front() == plain.front());
    REQUIRE(merged.back() == plain.back());
    for (size_t k = 1; k < merged.size(); ++k) REQUIRE(gen.inflated_map().segment_free(merged[k - 1], merged[k]));
    CHECK(merged.size() <= plain.size());
    CHECK(path_length(merged) <= 1.05 * path_length(plain));
    before += count_short_pieces(plain, Lmin);
    after += count_short_pieces(merged, Lmin);
  }
  CHECK(instances >= 4);
  CAPTURE(before, after);
  if (kind != MapKind::forest) CHECK(before > 0);  // plain shortening leaves short pieces (forest: none here)
  CHECK(after <= before / 10);  // measured: 0 left on these maps
}

TEST_CASE("short pieces: fixed end points never move, a lone short piece stays", "[envgen]") {
  const VoxelMap empty(Eigen::Vector3d::Zero(), 0.25, 40, 40, 8);
  // Two points 0.5 m apart: nothing can move.
  const std::vector<Eigen::Vector3d> two{{1, 1, 1}, {1.5, 1, 1}};
  CHECK(merge_short_pieces(empty, two, 1.0) == two);
  CHECK(count_short_pieces(two, 1.0) == 1);
  // On an empty map the short piece's first end point is dropped; the long pieces stay.
  const std::vector<Eigen::Vector3d> bend{{1, 1, 1}, {5, 1, 1}, {5.3, 1.2, 1}, {9, 1, 1}};
  const auto m = merge_short_pieces(empty, bend, 1.0);
  REQUIRE(m.size() == 3);
  CHECK(m[1] == bend[2]);
  CHECK(count_short_pieces(m, 1.0) == 0);
  CHECK(m.front() == bend.front());
  CHECK(m.back() == bend.back());
  // min_length 0 turns it off.
  CHECK(merge_short_pieces(empty, bend, 0.0) == bend);
}

TEST_CASE("duration floor: minimum and ratio to the neighbours' durations before the floor", "[envgen]") {
  std::vector<double> T{2.0, 0.1, 2.5, 0.01, 1.0};
  apply_duration_floor(T, DurationFloor{0.05, 0.3});
  CHECK(T[0] == Approx(2.0));
  CHECK(T[1] == Approx(0.75));  // 0.3 * 2.5
  CHECK(T[2] == Approx(2.5));
  CHECK(T[3] == Approx(0.75));  // 0.3 * 2.5 (the neighbour before the floor)
  CHECK(T[4] == Approx(1.0));
  std::vector<double> U{0.01, 0.01};
  apply_duration_floor(U, DurationFloor{0.05, 0.0});
  CHECK(U[0] == Approx(0.05));
  CHECK_THROWS_WITH(DurationFloor({0.0, 0.3}).validate("generator.duration_floor"),
                    Catch::Contains("generator.duration_floor.min_duration"));
  CHECK_THROWS_WITH(DurationFloor({0.05, 1.5}).validate("x"), Catch::Contains("x.neighbour_ratio"));
  // Generated instances honour it.
  const GeneratorSettings st = small_settings(MapKind::perlin, 5);
  const ProblemGenerator gen(st, 2);
  for (std::uint64_t i = 0; i < 3; ++i) {
    const auto inst = gen.generate(i);
    if (!inst) continue;
    const auto& seg = inst->problem.segments;
    for (size_t k = 0; k < seg.size(); ++k) CHECK(seg[k].duration >= st.front_end.duration_floor.min_duration - 1e-6);
  }
}

TEST_CASE("initial durations follow the trapezoidal profile", "[envgen]") {
  // 20 m straight line, cruise v = 0.5 * 4 = 2 m/s, a = 0.5 * 2 = 1 m/s^2. Rest to rest: 2 m
  // accelerating (2 s), 16 m cruise (8 s), 2 m braking (2 s).
  std::vector<Eigen::Vector3d> knots;
  for (int i = 0; i <= 10; ++i) knots.emplace_back(2.0 * i, 0, 1);
  FrontEndSettings st;
  st.limits = {4.0, 2.0};
  st.speed_factor = 0.5;
  st.accel_factor = 0.5;
  const auto total = [](const std::vector<double>& T) {
    double sum = 0;
    for (double t : T) sum += t;
    return sum;
  };
  const std::vector<double> T = initial_durations(knots, 0.0, 0.0, st);
  CHECK(total(T) == Approx(12.0).epsilon(1e-12));
  CHECK(T[0] == Approx(2.0));      // first 2 m: accelerating, t = sqrt(2 s / a)
  CHECK(T[5] == Approx(1.0));      // cruise: 2 m at 2 m/s
  CHECK(T[9] == Approx(T[0]));     // symmetric
  // In motion at the cruise speed: all cruise; then braking to rest over the last 2 m (2 s).
  const std::vector<double> cruise = initial_durations(knots, 2.0, 2.0, st);
  for (double t : cruise) CHECK(t == Approx(1.0).epsilon(1e-12));
  const std::vector<double> braking = initial_durations(knots, 2.0, 0.0, st);
  CHECK(total(braking) == Approx(11.0).epsilon(1e-12));
  CHECK(braking[9] == Approx(2.0));
  // Starting faster than the cruise speed (4 m/s): braking to 2 m/s over (16 - 4) / 2 = 6 m,
  // in (4 - 2) / 1 = 2 s; the first 2 m piece takes 2 (2 - sqrt(3)) s (v^2 = 16 - 2 s).
  const std::vector<double> fast = initial_durations(knots, 4.0, 2.0, st);
  CHECK(fast[0] == Approx(2.0 * (2.0 - std::sqrt(3.0))).epsilon(1e-12));
  CHECK(total(fast) == Approx(2.0 + 14.0 / 2.0).epsilon(1e-12));
  // Too short for the cruise speed: the triangular profile, vp = sqrt(a S) = 2 m/s over 4 m.
  const std::vector<Eigen::Vector3d> two = {{0, 0, 1}, {2, 0, 1}, {4, 0, 1}};
  st.speed_factor = 1.0;  // cruise 4 m/s, not reached
  const std::vector<double> tri = initial_durations(two, 0.0, 0.0, st);
  CHECK(tri[0] == Approx(2.0).epsilon(1e-12));
  CHECK(tri[1] == Approx(2.0).epsilon(1e-12));
}

TEST_CASE("same seed gives byte-identical problem sets, JSON round trip, meta fields", "[envgen][io]") {
  GeneratorSettings st = small_settings(MapKind::forest, 9);
  const std::string a = problem_set_to_json([&] {
    std::vector<Problem> v;
    for (auto& in : ProblemGenerator(st, 4).generate_set(3)) v.push_back(in.problem);
    return v;
  }());
  const std::string b = problem_set_to_json([&] {
    std::vector<Problem> v;
    for (auto& in : ProblemGenerator(st, 4).generate_set(3)) v.push_back(in.problem);
    return v;
  }());
  CHECK(a == b);
  const std::vector<Problem> back = problem_set_from_json(a);
  REQUIRE(back.size() == 3);
  CHECK(problem_set_to_json(back) == a);
  const nlohmann::json meta = nlohmann::json::parse(back[0].meta);
  CHECK(meta["map"]["kind"] == "forest");
  CHECK(meta["map"]["seed"] == 9);
  CHECK(meta["map"]["resolution"] == 0.25);
  CHECK(meta["map"]["size"].size() == 3);
  CHECK(meta["length_class"] == "short");
  CHECK(meta["length_m"].get<double>() <= 50.0);
  // A different instance seed gives a different set.
  std::vector<Problem> other;
  for (auto& in : ProblemGenerator(st, 5).generate_set(3)) other.push_back(in.problem);
  CHECK(problem_set_to_json(other) != a);
}

TEST_CASE("generator settings are validated with the field named", "[envgen][errors]") {
  GeneratorSettings st;
  st.robot_radius = -1;
  CHECK_THROWS_WITH(st.validate(), Catch::Contains("generator.robot_radius"));
  st = GeneratorSettings{};
  st.map.density = 2;
  CHECK_THROWS_WITH(ProblemGenerator(st), Catch::Contains("map.density"));
  // The front end's fields: one validation with the planner's (FrontEndSettings::validate).
  st = GeneratorSettings{};
  st.front_end.min_piece_length = st.front_end.max_piece_length;
  CHECK_THROWS_WITH(st.validate(), Catch::Contains("generator.min_piece_length"));
  st.front_end = FrontEndSettings{};
  st.front_end.corridor.box_margin = 0;
  CHECK_THROWS_WITH(st.validate(), Catch::Contains("generator.corridor.box_margin"));
  CHECK_THROWS_WITH(st.front_end.validate("planner.front_end"), Catch::Contains("planner.front_end.corridor.box_margin"));
  CHECK_THROWS_WITH(length_class_from_string("tiny"), Catch::Contains("short, medium or long"));
}

TEST_CASE("the fixed-structure solver on 50 short Map A instances at density 0.2", "[envgen][solver]") {
  GeneratorSettings st;  // full 200 m x 200 m x 5 m perlin map, density 0.2
  const ProblemGenerator gen(st, 1);
  const auto set = gen.generate_set(50);
  REQUIRE(set.size() == 50);
  int ok = 0;
  for (const auto& in : set) ok += solve_problem(in.problem).success ? 1 : 0;
  // The target: at least 95 % (48 of 50; measured 48/50 with the default settings, adaptive rho
  // on, docs/BENCHMARKS.md). The energies of these solves are checked against tight references in
  // the penalty benchmark and against Ipopt in test_oracles.
  CAPTURE(ok);
  CHECK(ok >= 48);
}

// ---------------------------------------------------------------------------------------------
// Point clouds (PLY) and voxelization: the user's own map.

#include <unistd.h>

#include <algorithm>
#include <cstring>
#include <filesystem>
#include <fstream>

#include "atrs/envgen/maps.hpp"
#include "atrs/envgen/point_cloud.hpp"

namespace {

std::filesystem::path cloud_dir() {
  const auto d = std::filesystem::temp_directory_path() / ("atrs_clouds_" + std::to_string(::getpid()));
  std::filesystem::create_directories(d);
  return d;
}

}  // namespace

TEST_CASE("write_ply then read_ply and voxelize rebuild the map voxel for voxel", "[envgen][ply]") {
  MapSettings ms;
  ms.kind = MapKind::perlin;
  ms.size = Eigen::Vector3d(30, 20, 4);
  ms.density = 0.2;
  ms.seed = 5;
  const VoxelMap map = make_map(ms);
  REQUIRE(map.count_occupied() > 100);
  const auto path = (cloud_dir() / "m.ply").string();
  map.write_ply(path);
  const PointCloud cloud = read_ply(path);
  CHECK(static_cast<long>(cloud.points.size()) == map.count_occupied());
  REQUIRE(cloud.bounds);
  REQUIRE(cloud.resolution);
  CHECK(*cloud.resolution == map.resolution());
  VoxelizeSettings vs;
  vs.resolution = *cloud.resolution;
  const VoxelMap back = voxelize(cloud, vs);
  CHECK(back.nx() == map.nx());
  CHECK(back.ny() == map.ny());
  CHECK(back.nz() == map.nz());
  CHECK(back.origin().isApprox(map.origin()));
  CHECK(back.cells() == map.cells());
  // Without the bounds comment the default box is the cloud's (snapped to the grid): the occupied
  // voxels land on the same world positions.
  PointCloud bare = cloud;
  bare.bounds.reset();
  const VoxelMap boxed = voxelize(bare, vs);
  long same = 0;
  for (long idx = 0; idx < boxed.size(); ++idx)
    if (boxed.occupied(idx)) same += map.occupied_at(boxed.center(idx)) ? 1 : 0;
  CHECK(same == map.count_occupied());
  CHECK(boxed.count_occupied() == map.count_occupied());
}

TEST_CASE("read_ply: ascii with extra properties and faces, big-endian doubles", "[envgen][ply]") {
  const auto dir = cloud_dir();
  {
    std::ofstream f(dir / "a.ply");
    f << "ply\nformat ascii 1.0\ncomment exported by a tool\nelement vertex 3\nproperty float x\nproperty float y\n"
         "property float z\nproperty float nx\nproperty uchar red\nelement face 1\nproperty list uchar int vertex_indices\n"
         "end_header\n1.5 2 3 0 255\n-4 5.25 6 1 0\n7 8 9e-1 0 12\n3 0 1 2\n";
  }
  const PointCloud a = read_ply((dir / "a.ply").string());
  REQUIRE(a.points.size() == 3);
  CHECK(a.points[0] == Eigen::Vector3d(1.5, 2, 3));
  CHECK(a.points[1] == Eigen::Vector3d(-4, 5.25, 6));
  CHECK(a.points[2] == Eigen::Vector3d(7, 8, 0.9));
  CHECK_FALSE(a.bounds);
  {
    std::ofstream f(dir / "b.ply", std::ios::binary);
    f << "ply\r\nformat binary_big_endian 1.0\r\nelement vertex 2\r\nproperty int id\r\nproperty double x\r\n"
         "property double y\r\nproperty double z\r\nend_header\r\n";
    auto put = [&](const void* p, int n) {
      char b[8];
      std::memcpy(b, p, static_cast<std::size_t>(n));
      std::reverse(b, b + n);
      f.write(b, n);
    };
    for (int k = 0; k < 2; ++k) {
      const int id = k;
      put(&id, 4);
      for (double v : {0.125 + k, -2.5, 1e3}) put(&v, 8);
    }
  }
  const PointCloud b = read_ply((dir / "b.ply").string());
  REQUIRE(b.points.size() == 2);
  CHECK(b.points[1] == Eigen::Vector3d(1.125, -2.5, 1e3));
  // Voxelization: the default box holds the points and the points to keep inside.
  VoxelizeSettings vs;
  vs.resolution = 0.5;
  vs.keep_inside = {Eigen::Vector3d(10, 10, 10)};
  const VoxelMap m = voxelize(a, vs);
  CHECK(m.count_occupied() == 3);
  for (const auto& p : a.points) CHECK(m.occupied_at(p));
  CHECK(m.contains(Eigen::Vector3d(10, 10, 10)));
  CHECK_FALSE(m.occupied_at(Eigen::Vector3d(10, 10, 10)));
  vs.resolution = 0.001;
  CHECK_THROWS_WITH(voxelize(a, vs), Catch::Contains("resolution"));
  vs.resolution = 0.5;
  vs.bounds = Bounds{Eigen::Vector3d(0, 0, 0), Eigen::Vector3d(-1, 1, 1)};
  CHECK_THROWS_WITH(voxelize(a, vs), Catch::Contains("bounds"));
  std::filesystem::remove_all(dir);
}
