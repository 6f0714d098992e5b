// Implementation notes beyond maps.hpp:
//  * Random numbers come from a local splitmix64 (no <random> distributions, whose output differs
//    between standard libraries), so a map depends only on its MapSettings.
//  * Parallel loops only write their own output elements, so cells are independent of the
//    OpenMP thread count.
//  * perlin: the threshold is the exact quantile; voxels tied with the threshold value are taken
//    in index order, so exactly round(density * size) voxels are occupied.
//  * maze: seeds are uniform in the x-y rectangle but at least 0.5 * sqrt(area / maze_cells)
//    apart (rejection sampling), which avoids degenerate near-coincident cells. A column (x, y) is
//    wall if d2 - d1 < maze_wall_thickness (d1 <= d2: distances to the two nearest seeds); two
//    cells are adjacent if some wall column has them as its two nearest seeds. An opening is a
//    door over the full height: the pair's wall columns within maze_opening_width / 2 of a point,
//    measured along the shared boundary. The point is the first candidate wall column (clearly
//    away from a third cell, then nearest to the seeds' midpoint where the wall is thinnest) whose
//    slot really joins the two cells' free regions; pairs with no such slot are not adjacent.
//    Finally, free pockets not connected to the largest free region (single-voxel slivers at
//    sharp cell corners; whole cells only in degenerate settings, e.g. an opening narrower than
//    about two voxels) are filled, so every free voxel is reachable.

#include "atrs/envgen/maps.hpp"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <functional>
#include <limits>
#include <map>
#include <numeric>
#include <sstream>
#include <stdexcept>
#include <utility>
#include <vector>

#include <libnoise/noise.h>

#include "atrs/solver/random.hpp"

namespace atrs::envgen {

namespace {

// Distinct streams per map kind, so that e.g. forest and maze with the same seed are unrelated.
constexpr std::uint64_t kForestStream = 0x666f72657374ULL;  // "forest"
constexpr std::uint64_t kMazeStream = 0x6d617a65ULL;        // "maze"
constexpr std::uint64_t kPerlinStream = 0x7065726c696eULL;  // "perlin"

template <class T>
std::string num(T v) {
  std::ostringstream s;
  s << v;
  return s.str();
}

[[noreturn]] void bad(const std::string& field, const std::string& what) {
  throw std::invalid_argument("map." + field + ": " + what);
}

bool finite(double v) { return std::isfinite(v); }

int axis_count(double extent, double res) { return static_cast<int>(std::lround(extent / res)); }

VoxelMap empty_grid(const MapSettings& s) {
  return VoxelMap(Eigen::Vector3d::Zero(), s.resolution, axis_count(s.size.x(), s.resolution),
                  axis_count(s.size.y(), s.resolution), axis_count(s.size.z(), s.resolution));
}

// ---------------------------------------------------------------------------------------------
// perlin (Map A)

VoxelMap make_perlin(const MapSettings& s) {
  VoxelMap map = empty_grid(s);
  const long n = map.size();
  const long m = std::min<long>(n, std::max<long>(0, std::llround(s.density * static_cast<double>(n))));
  if (m == 0) return map;
  if (m == n) {
    std::fill(map.cells().begin(), map.cells().end(), 1);
    return map;
  }

  noise::module::Perlin perlin;
  // 30 bits: libnoise adds the octave index to the seed, keep that far from int overflow.
  perlin.SetSeed(static_cast<int>(splitmix64_mix(s.seed ^ kPerlinStream) & 0x3fffffffULL));
  perlin.SetFrequency(s.perlin_frequency);
  perlin.SetOctaveCount(s.perlin_octaves);
  perlin.SetPersistence(0.5);
  perlin.SetNoiseQuality(noise::QUALITY_STD);

  const int nx = map.nx(), ny = map.ny(), nz = map.nz();
  const double res = map.resolution();
  std::vector<float> val(static_cast<size_t>(n));
  const long rows = static_cast<long>(ny) * nz;
  // Perlin::GetValue is const and stateless, so one module can be shared by all threads.
#pragma omp parallel for schedule(static)
  for (long r = 0; r < rows; ++r) {
    const int j = static_cast<int>(r % ny), k = static_cast<int>(r / ny);
    const double y = res * (j + 0.5), z = res * (k + 0.5);
    float* out = val.data() + r * nx;
    for (int i = 0; i < nx; ++i) out[i] = static_cast<float>(perlin.GetValue(res * (i + 0.5), y, z));
  }

  // Threshold t = the m-th largest value; occupy v > t, then ties v == t in index order.
  float t;
  {
    std::vector<float> tmp(val);
    std::nth_element(tmp.begin(), tmp.begin() + (m - 1), tmp.end(), std::greater<float>());
    t = tmp[static_cast<size_t>(m - 1)];
  }
  std::uint8_t* cells = map.cells().data();
  long above = 0;
  for (long idx = 0; idx < n; ++idx) {
    const bool occ = val[idx] > t;
    cells[idx] = occ ? 1 : 0;
    above += occ;
  }
  long ties = m - above;  // >= 1 by the choice of t
  for (long idx = 0; idx < n && ties > 0; ++idx)
    if (val[idx] == t) {
      cells[idx] = 1;
      --ties;
    }
  return map;
}

// ---------------------------------------------------------------------------------------------
// forest (Map B)

VoxelMap make_forest(const MapSettings& s) {
  VoxelMap map = empty_grid(s);
  SplitMix64 rng(splitmix64_mix(s.seed) ^ kForestStream);
  const double res = map.resolution();
  const int dims[3] = {map.nx(), map.ny(), map.nz()};
  for (int c = 0; c < s.forest_cubes; ++c) {
    Eigen::Vector3d centre;
    centre.x() = rng.uniform(0.0, s.size.x());
    centre.y() = rng.uniform(0.0, s.size.y());
    centre.z() = rng.uniform(0.0, s.size.z());
    const double edge = rng.uniform(s.forest_cube_min, s.forest_cube_max);
    const Eigen::Vector3d lo = centre.array() - 0.5 * edge, hi = centre.array() + 0.5 * edge;
    // Voxel index ranges (padded by one, then exact test on the centre): lo <= centre < hi.
    int a[3], b[3];
    for (int d = 0; d < 3; ++d) {
      a[d] = std::max(0, static_cast<int>(std::floor(lo[d] / res)) - 1);
      b[d] = std::min(dims[d] - 1, static_cast<int>(std::ceil(hi[d] / res)) + 1);
    }
    auto inside = [&](int d, int i) {
      const double x = res * (i + 0.5);
      return x >= lo[d] && x < hi[d];
    };
    for (int k = a[2]; k <= b[2]; ++k) {
      if (!inside(2, k)) continue;
      for (int j = a[1]; j <= b[1]; ++j) {
        if (!inside(1, j)) continue;
        for (int i = a[0]; i <= b[0]; ++i)
          if (inside(0, i)) map.set(i, j, k, true);
      }
    }
  }
  return map;
}

// ---------------------------------------------------------------------------------------------
// maze (Map C)

struct Column {
  int n1 = -1, n2 = -1;  // nearest and second-nearest seed, n1 < n2 after sorting the pair
  int nearest = -1;      // the nearest seed itself
  double d1 = 0, d2 = 0, d3 = 0;
};

struct DisjointSets {
  std::vector<int> parent;
  explicit DisjointSets(int n) : parent(static_cast<size_t>(n)) { std::iota(parent.begin(), parent.end(), 0); }
  int find(int x) {
    while (parent[x] != x) x = parent[x] = parent[parent[x]];
    return x;
  }
  bool unite(int a, int b) {
    a = find(a);
    b = find(b);
    if (a == b) return false;
    parent[std::max(a, b)] = std::min(a, b);
    return true;
  }
};

template <class T>
void shuffle(std::vector<T>& v, SplitMix64& rng) {
  for (size_t i = v.size(); i > 1; --i) std::swap(v[i - 1], v[static_cast<size_t>(rng.below(i))]);
}

/// 4-connected components of the free (0) columns; returns labels (-1 for walls) and sizes.
int label_free(const std::vector<std::uint8_t>& wall, int nx, int ny, std::vector<int>& label,
               std::vector<long>& sizes) {
  const long n = static_cast<long>(nx) * ny;
  label.assign(static_cast<size_t>(n), -1);
  sizes.clear();
  std::vector<long> stack;
  for (long c0 = 0; c0 < n; ++c0) {
    if (wall[c0] || label[c0] >= 0) continue;
    const int id = static_cast<int>(sizes.size());
    long count = 0;
    label[c0] = id;
    stack.push_back(c0);
    while (!stack.empty()) {
      const long c = stack.back();
      stack.pop_back();
      ++count;
      const int i = static_cast<int>(c % nx), j = static_cast<int>(c / nx);
      const long nb[4] = {i > 0 ? c - 1 : -1, i + 1 < nx ? c + 1 : -1, j > 0 ? c - nx : -1, j + 1 < ny ? c + nx : -1};
      for (long e : nb)
        if (e >= 0 && !wall[e] && label[e] < 0) {
          label[e] = id;
          stack.push_back(e);
        }
    }
    sizes.push_back(count);
  }
  return static_cast<int>(sizes.size());
}

/// Seeds uniform in the rectangle, but at least `dmin` apart (rejection sampling; dmin shrinks if
/// the rectangle is too crowded). Near-coincident seeds would give degenerate, mostly-wall cells.
std::vector<Eigen::Vector2d> maze_seeds(const MapSettings& s, SplitMix64& rng) {
  const int nc = s.maze_cells;
  double dmin = 0.5 * std::sqrt(s.size.x() * s.size.y() / nc);
  std::vector<Eigen::Vector2d> seeds;
  seeds.reserve(static_cast<size_t>(nc));
  int failures = 0;
  while (static_cast<int>(seeds.size()) < nc) {
    const Eigen::Vector2d p(rng.uniform(0.0, s.size.x()), rng.uniform(0.0, s.size.y()));
    bool ok = true;
    for (const auto& q : seeds)
      if ((p - q).squaredNorm() < dmin * dmin) {
        ok = false;
        break;
      }
    if (ok) {
      seeds.push_back(p);
      failures = 0;
    } else if (++failures >= 1000) {
      dmin *= 0.9;
      failures = 0;
    }
  }
  return seeds;
}

// The maze's columns: nearest three seeds of each, the cells' walls, and the helpers below.
struct MazeGrid {
  int nx = 0, ny = 0;
  double res = 0;
  long ncol = 0;
  std::vector<Column> col;
  Eigen::Vector2d centre(long c) const { return Eigen::Vector2d(res * (c % nx + 0.5), res * (c / nx + 0.5)); }
};

// Nearest three seeds of every column (brute force, parallel over rows).
std::vector<Column> nearest_seeds(const MazeGrid& g, const std::vector<Eigen::Vector2d>& seeds) {
  const int nx = g.nx, ny = g.ny, nc = static_cast<int>(seeds.size());
  const double res = g.res;
  std::vector<Column> col(static_cast<size_t>(g.ncol));
  constexpr double inf = std::numeric_limits<double>::infinity();
#pragma omp parallel for schedule(static)
  for (int j = 0; j < ny; ++j) {
    const double y = res * (j + 0.5);
    for (int i = 0; i < nx; ++i) {
      const double x = res * (i + 0.5);
      double e1 = inf, e2 = inf, e3 = inf;
      int i1 = -1, i2 = -1;
      for (int c = 0; c < nc; ++c) {
        const double dx = x - seeds[c].x(), dy = y - seeds[c].y();
        const double e = dx * dx + dy * dy;
        if (e < e3) {
          if (e < e2) {
            e3 = e2;
            if (e < e1) {
              e2 = e1;
              i2 = i1;
              e1 = e;
              i1 = c;
            } else {
              e2 = e;
              i2 = c;
            }
          } else {
            e3 = e;
          }
        }
      }
      Column& o = col[static_cast<size_t>(i + static_cast<long>(nx) * j)];
      o.nearest = i1;
      o.n1 = std::min(i1, i2);
      o.n2 = std::max(i1, i2);
      o.d1 = std::sqrt(e1);
      o.d2 = std::sqrt(e2);
      o.d3 = std::sqrt(e3);  // inf when there are only two seeds
    }
  }
  return col;
}

// Main free component of every cell: the free component holding most of the cell's free columns.
std::vector<int> main_components(const MazeGrid& g, const std::vector<int>& label, int nc) {
  std::vector<int> main_comp(static_cast<size_t>(nc), -1);
  std::map<std::pair<int, int>, long> count;  // (cell, component) -> free columns
  for (long c = 0; c < g.ncol; ++c)
    if (label[c] >= 0) ++count[{g.col[c].nearest, label[c]}];
  std::vector<long> best(static_cast<size_t>(nc), 0);
  for (const auto& kv : count)  // ordered: ties go to the smaller component id
    if (kv.second > best[kv.first.first]) {
      best[kv.first.first] = kv.second;
      main_comp[kv.first.first] = kv.first.second;
    }
  return main_comp;
}

// A candidate opening column of an adjacent pair, best first: clearly away from a third cell,
// then nearest to the seeds' midpoint (thinnest wall), then index.
struct OpeningCandidate {
  bool away;
  double score;
  long c;
  bool operator<(const OpeningCandidate& o) const {
    if (away != o.away) return away;
    if (score != o.score) return score < o.score;
    return c < o.c;
  }
};
using PairCandidates = std::map<std::pair<int, int>, std::vector<OpeningCandidate>>;

// Adjacent pairs (a wall column has them as nearest two seeds) and their candidate columns.
PairCandidates opening_candidates(const MazeGrid& g, const std::vector<std::uint8_t>& wall,
                                  const std::vector<Eigen::Vector2d>& seeds, const MapSettings& s) {
  const double margin = s.maze_opening_width + 2.0 * s.maze_wall_thickness;
  PairCandidates cand;
  for (long c = 0; c < g.ncol; ++c) {
    if (!wall[c]) continue;
    const Column& o = g.col[c];
    const double score = (g.centre(c) - 0.5 * (seeds[o.n1] + seeds[o.n2])).squaredNorm();
    cand[{o.n1, o.n2}].push_back({o.d3 - o.d2 >= margin, score, c});
  }
  return cand;
}

// An opening is a slot through the pair's wall: the pair's wall columns whose coordinate along
// the boundary (the bisector) is within opening_width / 2 of the candidate's. It is accepted if,
// once cleared, it joins the main free components of both cells (4-connected). Returns the
// openable pairs and the columns each would clear.
std::map<std::pair<int, int>, std::vector<long>> find_doors(const MazeGrid& g, PairCandidates& cand,
                                                            const std::vector<int>& label,
                                                            const std::vector<int>& main_comp,
                                                            const std::vector<Eigen::Vector2d>& seeds, const MapSettings& s) {
  const int nx = g.nx, ny = g.ny;
  const double half = 0.5 * s.maze_opening_width;
  std::vector<int> stamp(static_cast<size_t>(g.ncol), 0);
  int generation = 0;
  std::map<std::pair<int, int>, std::vector<long>> door;
  std::vector<long> queue;
  for (auto& kv : cand) {
    const int ca = main_comp[kv.first.first], cb = main_comp[kv.first.second];
    if (ca < 0 || cb < 0) continue;
    const Eigen::Vector2d a = seeds[kv.first.first], b = seeds[kv.first.second], mid = 0.5 * (a + b);
    const Eigen::Vector2d d = b - a;
    const Eigen::Vector2d tangent = d.squaredNorm() > 0 ? Eigen::Vector2d(-d.y(), d.x()).normalized()
                                                        : Eigen::Vector2d(1, 0);
    std::vector<std::pair<double, long>> along;  // (coordinate along the boundary, column)
    along.reserve(kv.second.size());
    for (const OpeningCandidate& k : kv.second) along.emplace_back((g.centre(k.c) - mid).dot(tangent), k.c);
    std::sort(along.begin(), along.end());
    std::sort(kv.second.begin(), kv.second.end());
    const size_t tries = std::min<size_t>(kv.second.size(), 256);
    for (size_t t = 0; t < tries; ++t) {
      const double at = (g.centre(kv.second[t].c) - mid).dot(tangent);
      const auto lo = std::lower_bound(along.begin(), along.end(), std::make_pair(at - half, -1L));
      const auto hi = std::upper_bound(along.begin(), along.end(),
                                       std::make_pair(at + half, std::numeric_limits<long>::max()));
      ++generation;
      for (auto it = lo; it != hi; ++it) stamp[it->second] = generation;
      auto touches = [&](long c, int comp) {
        const int i = static_cast<int>(c % nx), j = static_cast<int>(c / nx);
        return (i > 0 && label[c - 1] == comp) || (i + 1 < nx && label[c + 1] == comp) ||
               (j > 0 && label[c - nx] == comp) || (j + 1 < ny && label[c + nx] == comp);
      };
      // BFS inside the slot from the columns next to cell a's free region.
      queue.clear();
      for (auto it = lo; it != hi; ++it)
        if (touches(it->second, ca)) {
          stamp[it->second] = -generation;  // visited
          queue.push_back(it->second);
        }
      bool joined = false;
      for (size_t q = 0; q < queue.size() && !joined; ++q) {
        const long c = queue[q];
        if (touches(c, cb)) {
          joined = true;
          break;
        }
        const int i = static_cast<int>(c % nx), j = static_cast<int>(c / nx);
        const long nb[4] = {i > 0 ? c - 1 : -1, i + 1 < nx ? c + 1 : -1, j > 0 ? c - nx : -1, j + 1 < ny ? c + nx : -1};
        for (long e : nb)
          if (e >= 0 && stamp[e] == generation) {
            stamp[e] = -generation;
            queue.push_back(e);
          }
      }
      if (joined) {
        std::vector<long>& cells = door[kv.first];
        for (auto it = lo; it != hi; ++it) cells.push_back(it->second);
        break;
      }
    }
  }
  return door;
}

VoxelMap make_maze(const MapSettings& s) {
  VoxelMap map = empty_grid(s);
  SplitMix64 rng(splitmix64_mix(s.seed) ^ kMazeStream);
  const int nx = map.nx(), ny = map.ny(), nz = map.nz();
  const int nc = s.maze_cells;
  const std::vector<Eigen::Vector2d> seeds = maze_seeds(s, rng);
  MazeGrid g;
  g.nx = nx;
  g.ny = ny;
  g.res = map.resolution();
  g.ncol = static_cast<long>(nx) * ny;
  g.col = nearest_seeds(g, seeds);
  const long ncol = g.ncol;
  std::vector<std::uint8_t> wall(static_cast<size_t>(ncol), 0);
  for (long c = 0; c < ncol; ++c) wall[c] = (g.col[c].d2 - g.col[c].d1) < s.maze_wall_thickness;
  std::vector<int> label;
  std::vector<long> sizes;
  label_free(wall, nx, ny, label, sizes);
  const std::vector<int> main_comp = main_components(g, label, nc);
  PairCandidates cand = opening_candidates(g, wall, seeds, s);
  const std::map<std::pair<int, int>, std::vector<long>> door = find_doors(g, cand, label, main_comp, seeds, s);

  // Random spanning tree (randomized Kruskal) plus extra random adjacent pairs.
  std::vector<std::pair<int, int>> edges;
  edges.reserve(door.size());
  for (const auto& kv : door) edges.push_back(kv.first);  // sorted: deterministic start
  shuffle(edges, rng);
  DisjointSets sets(nc);
  std::vector<std::pair<int, int>> open, rest;
  for (const auto& e : edges) (sets.unite(e.first, e.second) ? open : rest).push_back(e);
  const size_t extra = std::min(
      rest.size(), static_cast<size_t>(std::llround(s.maze_extra_openings * static_cast<double>(open.size()))));
  open.insert(open.end(), rest.begin(), rest.begin() + static_cast<long>(extra));

  // Carve the openings: doors over the full height (the walls are extruded below).
  for (const auto& e : open)
    for (long c : door.at(e)) wall[c] = 0;

  // Free pockets not connected to the largest free region (digitization slivers at sharp cell
  // corners, in degenerate settings whole cells) become wall, so every free voxel is reachable.
  const int ncomp = label_free(wall, nx, ny, label, sizes);
  if (ncomp > 1) {
    const int keep = static_cast<int>(std::max_element(sizes.begin(), sizes.end()) - sizes.begin());
    for (long c = 0; c < ncol; ++c)
      if (label[c] >= 0 && label[c] != keep) wall[c] = 1;
  }

  // Extrude the walls over the full height.
  std::uint8_t* cells = map.cells().data();
  for (int k = 0; k < nz; ++k) std::memcpy(cells + k * ncol, wall.data(), static_cast<size_t>(ncol));
  return map;
}

}  // namespace

const char* to_string(MapKind k) {
  switch (k) {
    case MapKind::perlin: return "perlin";
    case MapKind::forest: return "forest";
    case MapKind::maze: return "maze";
  }
  return "unknown";
}

MapKind map_kind_from_string(const std::string& s) {
  if (s == "perlin") return MapKind::perlin;
  if (s == "forest") return MapKind::forest;
  if (s == "maze") return MapKind::maze;
  throw std::invalid_argument("map kind '" + s + "': expected perlin, forest or maze");
}

void MapSettings::validate() const {
  if (kind != MapKind::perlin && kind != MapKind::forest && kind != MapKind::maze)
    bad("kind", "expected perlin, forest or maze");
  if (!(finite(resolution) && resolution >= 0.05 && resolution <= 1.0))
    bad("resolution", "must be in [0.05, 1] (got " + num(resolution) + ")");
  for (int d = 0; d < 3; ++d) {
    if (!(finite(size[d]) && size[d] > 0))
      bad("size", "components must be finite and > 0 (got " + num(size[d]) + ")");
    const double cnt = size[d] / resolution;
    if (!(cnt >= 0.5))
      bad("size", "component " + num(size[d]) + " is smaller than one voxel of edge " + num(resolution));
    if (!(cnt <= 100000.0)) bad("size", "component " + num(size[d]) + " gives more than 100000 voxels");
  }
  check_voxel_count(std::max(1.0, std::round(size.x() / resolution)), std::max(1.0, std::round(size.y() / resolution)),
                    std::max(1.0, std::round(size.z() / resolution)), "map.size");
  if (!(finite(density) && density >= 0.0 && density <= 0.9))
    bad("density", "must be in [0, 0.9] (got " + num(density) + ")");
  if (!(finite(perlin_frequency) && perlin_frequency > 0))
    bad("perlin_frequency", "must be finite and > 0 (got " + num(perlin_frequency) + ")");
  if (perlin_octaves < 1 || perlin_octaves > noise::module::PERLIN_MAX_OCTAVE)
    bad("perlin_octaves",
        "must be in [1, " + num(noise::module::PERLIN_MAX_OCTAVE) + "] (got " + num(perlin_octaves) + ")");
  if (forest_cubes < 0 || forest_cubes > kMaxForestCubes)
    bad("forest_cubes", "must be in [0, " + num(kMaxForestCubes) + "] (got " + num(forest_cubes) + ")");
  if (!(finite(forest_cube_min) && forest_cube_min > 0))
    bad("forest_cube_min", "must be finite and > 0 (got " + num(forest_cube_min) + ")");
  if (!(finite(forest_cube_max) && forest_cube_max >= forest_cube_min))
    bad("forest_cube_max", "must be finite and >= forest_cube_min (got " + num(forest_cube_max) + ")");
  if (maze_cells < 2 || maze_cells > kMaxMazeCells)
    bad("maze_cells", "must be in [2, " + num(kMaxMazeCells) + "] (got " + num(maze_cells) + ")");
  if (!(finite(maze_wall_thickness) && maze_wall_thickness > 0))
    bad("maze_wall_thickness", "must be finite and > 0 (got " + num(maze_wall_thickness) + ")");
  if (!(finite(maze_opening_width) && maze_opening_width > 0))
    bad("maze_opening_width", "must be finite and > 0 (got " + num(maze_opening_width) + ")");
  if (!(finite(maze_extra_openings) && maze_extra_openings >= 0 && maze_extra_openings <= 1))
    bad("maze_extra_openings", "must be in [0, 1] (got " + num(maze_extra_openings) + ")");
}

VoxelMap make_map(const MapSettings& settings) {
  settings.validate();
  switch (settings.kind) {
    case MapKind::perlin: return make_perlin(settings);
    case MapKind::forest: return make_forest(settings);
    case MapKind::maze: return make_maze(settings);
  }
  throw std::invalid_argument("map.kind: expected perlin, forest or maze");
}

}  // namespace atrs::envgen
