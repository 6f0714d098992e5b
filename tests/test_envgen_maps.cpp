// Map generators (perlin / forest / maze), settings validation and VoxelMap helpers.
#include <catch2/catch.hpp>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <functional>
#include <iterator>
#include <sstream>
#include <stdexcept>
#include <string>
#include <vector>

#include "atrs/envgen/maps.hpp"

using namespace atrs::envgen;

namespace {

MapSettings small_settings(MapKind kind) {
  MapSettings s;
  s.kind = kind;
  s.size = Eigen::Vector3d(60, 60, 5);
  s.forest_cubes = 200;
  s.maze_cells = 20;
  return s;
}

// Fraction of occupied voxels whose +x neighbour is occupied too.
double x_neighbour_correlation(const VoxelMap& m) {
  long occ = 0, both = 0;
  for (int k = 0; k < m.nz(); ++k)
    for (int j = 0; j < m.ny(); ++j)
      for (int i = 0; i + 1 < m.nx(); ++i)
        if (m.occupied(i, j, k)) {
          ++occ;
          both += m.occupied(i + 1, j, k);
        }
  return occ ? static_cast<double>(both) / occ : 0.0;
}

// Size of the 4-connected free region of slice k that contains `start`, and the slice's free count.
std::pair<long, long> slice_reach(const VoxelMap& m, int k) {
  const int nx = m.nx(), ny = m.ny();
  long free_count = 0, start = -1;
  for (long c = 0; c < static_cast<long>(nx) * ny; ++c)
    if (!m.occupied(static_cast<int>(c % nx), static_cast<int>(c / nx), k)) {
      ++free_count;
      if (start < 0) start = c;
    }
  if (start < 0) return {0, 0};
  std::vector<char> seen(static_cast<size_t>(nx) * ny, 0);
  std::vector<long> stack{start};
  seen[start] = 1;
  long reached = 0;
  while (!stack.empty()) {
    const long c = stack.back();
    stack.pop_back();
    ++reached;
    const int i = static_cast<int>(c % nx), j = static_cast<int>(c / nx);
    const int di[4] = {1, -1, 0, 0}, dj[4] = {0, 0, 1, -1};
    for (int q = 0; q < 4; ++q) {
      const int a = i + di[q], b = j + dj[q];
      if (a < 0 || b < 0 || a >= nx || b >= ny) continue;
      const long e = a + static_cast<long>(nx) * b;
      if (seen[e] || m.occupied(a, b, k)) continue;
      seen[e] = 1;
      stack.push_back(e);
    }
  }
  return {reached, free_count};
}

}  // namespace

TEST_CASE("map kind names round trip and unknown names throw", "[envgen][maps]") {
  for (MapKind k : {MapKind::perlin, MapKind::forest, MapKind::maze}) CHECK(map_kind_from_string(to_string(k)) == k);
  CHECK(std::string(to_string(MapKind::forest)) == "forest");
  CHECK_THROWS_AS(map_kind_from_string("foo"), std::invalid_argument);
  CHECK_THROWS_WITH(map_kind_from_string("foo"), Catch::Contains("'foo'") && Catch::Contains("perlin, forest or maze"));
}

TEST_CASE("map grid follows size and resolution", "[envgen][maps]") {
  MapSettings s = small_settings(MapKind::forest);
  s.size = Eigen::Vector3d(10, 6, 3);
  s.resolution = 0.5;
  const VoxelMap m = make_map(s);
  CHECK(m.nx() == 20);
  CHECK(m.ny() == 12);
  CHECK(m.nz() == 6);
  CHECK(m.resolution() == 0.5);
  CHECK(m.origin() == Eigen::Vector3d::Zero());
}

TEST_CASE("full-size perlin map: exact density and spatially correlated obstacles", "[envgen][maps][perlin]") {
  const double density = GENERATE(0.2, 0.3, 0.4);
  CAPTURE(density);
  MapSettings s;  // 200 x 200 x 5 m at 0.25 m
  s.kind = MapKind::perlin;
  s.density = density;
  const VoxelMap m = make_map(s);
  REQUIRE(m.nx() == 800);
  REQUIRE(m.ny() == 800);
  REQUIRE(m.nz() == 20);
  CHECK(std::abs(m.density() - density) < 0.01);
  CHECK(std::abs(m.density() - density) < 1e-3);
  CHECK(m.count_occupied() == std::llround(density * m.size()));  // the quantile threshold is exact
  // White noise would give P(+x neighbour occupied | occupied) = density.
  const double corr = x_neighbour_correlation(m);
  CAPTURE(corr);
  CHECK(corr > density + 0.3);
}

TEST_CASE("perlin density extremes", "[envgen][maps][perlin]") {
  MapSettings s = small_settings(MapKind::perlin);
  s.density = 0;
  CHECK(make_map(s).count_occupied() == 0);
  s.density = 0.9;
  const VoxelMap m = make_map(s);
  CHECK(m.count_occupied() == std::llround(0.9 * m.size()));
}

TEST_CASE("maps are reproducible and depend on the seed", "[envgen][maps]") {
  const MapKind kind = GENERATE(MapKind::perlin, MapKind::forest, MapKind::maze);
  CAPTURE(to_string(kind));
  MapSettings s = small_settings(kind);
  s.seed = 42;
  const VoxelMap a = make_map(s);
  const VoxelMap b = make_map(s);
  CHECK(a.cells() == b.cells());
  CHECK(a.count_occupied() > 0);
  s.seed = 43;
  const VoxelMap c = make_map(s);
  CHECK(c.cells().size() == a.cells().size());
  CHECK(c.cells() != a.cells());
}

TEST_CASE("forest with default settings has a plausible obstacle fraction", "[envgen][maps][forest]") {
  MapSettings s;
  s.kind = MapKind::forest;
  const VoxelMap m = make_map(s);
  CAPTURE(m.density());
  CHECK(m.density() > 0.01);
  CHECK(m.density() < 0.3);
}

TEST_CASE("forest with one cube occupies one box of the cube's size", "[envgen][maps][forest]") {
  MapSettings s;
  s.kind = MapKind::forest;
  s.size = Eigen::Vector3d(20, 20, 20);
  s.forest_cubes = 1;
  s.forest_cube_min = s.forest_cube_max = 1.9;  // 7.6 voxels: 7 or 8 voxel centres per axis
  int interior = 0;
  for (std::uint64_t seed = 1; seed <= 20; ++seed) {
    CAPTURE(seed);
    s.seed = seed;
    const VoxelMap m = make_map(s);
    const long n = m.count_occupied();
    REQUIRE(n > 0);
    Eigen::Vector3i lo(m.nx(), m.ny(), m.nz()), hi(-1, -1, -1);
    for (int k = 0; k < m.nz(); ++k)
      for (int j = 0; j < m.ny(); ++j)
        for (int i = 0; i < m.nx(); ++i)
          if (m.occupied(i, j, k)) {
            lo = lo.cwiseMin(Eigen::Vector3i(i, j, k));
            hi = hi.cwiseMax(Eigen::Vector3i(i, j, k));
          }
    const Eigen::Vector3i ext = hi - lo + Eigen::Vector3i::Ones();
    CHECK(n == static_cast<long>(ext.x()) * ext.y() * ext.z());  // a solid box
    const Eigen::Vector3i dims(m.nx(), m.ny(), m.nz());
    bool inside = true;
    for (int d = 0; d < 3; ++d) {
      CHECK(ext[d] <= 8);
      if (lo[d] > 0 && hi[d] < dims[d] - 1)
        CHECK(ext[d] >= 7);
      else
        inside = false;
    }
    if (inside) {
      ++interior;
      CHECK(n >= 7 * 7 * 7);
      CHECK(n <= 8 * 8 * 8);
    }
  }
  CHECK(interior > 0);
}

TEST_CASE("maze: walls exist and every free voxel of a slice is reachable", "[envgen][maps][maze]") {
  MapSettings s;  // full-size default maze
  s.kind = MapKind::maze;
  const VoxelMap m = make_map(s);
  CAPTURE(m.density());
  CHECK(m.density() > 0.02);
  CHECK(m.density() < 0.5);

  const int k = m.voxel_of(Eigen::Vector3d(1, 1, 2.5)).z();
  const auto [reached, free_count] = slice_reach(m, k);
  CHECK(free_count > 0);
  CHECK(reached == free_count);

  // Walls span the full height: every slice equals the middle one.
  const long slice = static_cast<long>(m.nx()) * m.ny();
  const auto& c = m.cells();
  for (int z = 0; z < m.nz(); ++z)
    CHECK(std::equal(c.begin() + z * slice, c.begin() + (z + 1) * slice, c.begin() + k * slice));

  // It is a maze, not an open field: long straight lines hit walls.
  CHECK_FALSE(m.segment_free(Eigen::Vector3d(0.5, 100, 2.5), Eigen::Vector3d(199.5, 100, 2.5)));
  CHECK_FALSE(m.segment_free(Eigen::Vector3d(100, 0.5, 2.5), Eigen::Vector3d(100, 199.5, 2.5)));
}

TEST_CASE("small mazes are connected too", "[envgen][maps][maze]") {
  MapSettings s = small_settings(MapKind::maze);
  for (std::uint64_t seed = 1; seed <= 5; ++seed) {
    CAPTURE(seed);
    s.seed = seed;
    const VoxelMap m = make_map(s);
    const auto [reached, free_count] = slice_reach(m, m.nz() / 2);
    CHECK(free_count > 0);
    CHECK(reached == free_count);
    CHECK(m.density() > 0.02);
  }
}

TEST_CASE("map settings validation names the bad field", "[envgen][maps]") {
  struct Case {
    const char* field;
    std::function<void(MapSettings&)> spoil;
  };
  const std::vector<Case> cases = {
      {"map.size", [](MapSettings& s) { s.size.y() = 0; }},
      {"map.size", [](MapSettings& s) { s.size.x() = std::nan(""); }},
      {"map.size", [](MapSettings& s) { s.size.z() = HUGE_VAL; }},
      {"map.resolution", [](MapSettings& s) { s.resolution = 0; }},
      {"map.resolution", [](MapSettings& s) { s.resolution = 1.5; }},
      {"map.density", [](MapSettings& s) { s.density = 1.5; }},
      {"map.density", [](MapSettings& s) { s.density = -0.1; }},
      {"map.perlin_octaves", [](MapSettings& s) { s.perlin_octaves = 0; }},
      {"map.perlin_frequency", [](MapSettings& s) { s.perlin_frequency = 0; }},
      {"map.forest_cubes", [](MapSettings& s) { s.forest_cubes = -1; }},
      {"map.forest_cube_min", [](MapSettings& s) { s.forest_cube_min = 0; }},
      {"map.forest_cube_max", [](MapSettings& s) { s.forest_cube_max = 0.5 * s.forest_cube_min; }},
      {"map.maze_cells", [](MapSettings& s) { s.maze_cells = 1; }},
      {"map.maze_wall_thickness", [](MapSettings& s) { s.maze_wall_thickness = 0; }},
      {"map.maze_opening_width", [](MapSettings& s) { s.maze_opening_width = -1; }},
      {"map.maze_extra_openings", [](MapSettings& s) { s.maze_extra_openings = 1.5; }},
  };
  CHECK_NOTHROW(MapSettings().validate());
  for (const Case& c : cases) {
    CAPTURE(c.field);
    MapSettings s;
    c.spoil(s);
    CHECK_THROWS_AS(s.validate(), std::invalid_argument);
    CHECK_THROWS_WITH(s.validate(), Catch::StartsWith(std::string(c.field) + ":"));
    CHECK_THROWS_WITH(make_map(s), Catch::StartsWith(std::string(c.field) + ":"));
  }
  // Boundaries are accepted.
  MapSettings ok;
  ok.resolution = 1.0;
  ok.density = 0.9;
  ok.forest_cubes = 0;
  ok.forest_cube_max = ok.forest_cube_min;
  ok.maze_cells = 2;
  ok.maze_extra_openings = 1.0;
  CHECK_NOTHROW(ok.validate());
}

TEST_CASE("inflating a single voxel gives the discrete ball", "[envgen][voxelmap]") {
  const double res = 0.25, radius = 0.5;
  VoxelMap m(Eigen::Vector3d(-1, 2, 0.5), res, 11, 11, 11);
  m.set(5, 5, 5, true);
  const VoxelMap inf = m.inflated(radius);
  const Eigen::Vector3d c0 = m.center(5, 5, 5);
  long expected = 0;
  bool same = true;
  for (int k = 0; k < m.nz(); ++k)
    for (int j = 0; j < m.ny(); ++j)
      for (int i = 0; i < m.nx(); ++i) {
        const bool in_ball = (m.center(i, j, k) - c0).norm() <= radius + 1e-9;
        expected += in_ball;
        same = same && (inf.occupied(i, j, k) == in_ball);
      }
  CHECK(expected == 33);  // 1 + 6 + 12 + 8 + 6 lattice points with |d|^2 <= 4
  CHECK(inf.count_occupied() == expected);
  CHECK(same);
  CHECK(m.count_occupied() == 1);  // the original is untouched
}

TEST_CASE("write_ply writes a binary point cloud of the occupied voxels", "[envgen][voxelmap]") {
  MapSettings s = small_settings(MapKind::forest);
  s.size = Eigen::Vector3d(20, 20, 5);
  s.forest_cubes = 20;
  const VoxelMap m = make_map(s);
  const long n = m.count_occupied();
  REQUIRE(n > 0);

  const auto stamp = std::chrono::steady_clock::now().time_since_epoch().count();
  const std::filesystem::path path =
      std::filesystem::temp_directory_path() / ("atrs_test_envgen_maps_" + std::to_string(stamp) + ".ply");
  m.write_ply(path.string());
  std::ifstream in(path, std::ios::binary);
  REQUIRE(in);
  const std::string data((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  in.close();
  std::filesystem::remove(path);

  const std::string end = "end_header\n";
  const size_t pos = data.find(end);
  REQUIRE(pos != std::string::npos);
  const std::string header = data.substr(0, pos + end.size());
  CHECK(header.rfind("ply\nformat binary_little_endian 1.0\n", 0) == 0);
  CHECK(header.find("element vertex " + std::to_string(n) + "\n") != std::string::npos);
  CHECK(data.size() == header.size() + 12 * static_cast<size_t>(n));

  // The first vertex is the centre of the first occupied voxel in storage order.
  long first = 0;
  while (!m.occupied(first)) ++first;
  float xyz[3];
  REQUIRE(data.size() >= header.size() + 12);
  std::copy(data.begin() + static_cast<long>(header.size()), data.begin() + static_cast<long>(header.size()) + 12,
            reinterpret_cast<char*>(xyz));
  const Eigen::Vector3d c = m.center(first);
  CHECK(xyz[0] == Approx(c.x()));
  CHECK(xyz[1] == Approx(c.y()));
  CHECK(xyz[2] == Approx(c.z()));
}
