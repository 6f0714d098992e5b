#include "atrs/envgen/astar.hpp"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>
#include <queue>
#include <stdexcept>

namespace atrs::envgen {

namespace {

struct Box {
  Eigen::Vector3i lo, hi;  // inclusive voxel bounds
  int sx() const { return hi.x() - lo.x() + 1; }
  int sy() const { return hi.y() - lo.y() + 1; }
  int sz() const { return hi.z() - lo.z() + 1; }
  long size() const { return static_cast<long>(sx()) * sy() * sz(); }
  long local(const Eigen::Vector3i& v) const {
    return (v.x() - lo.x()) + static_cast<long>(sx()) * ((v.y() - lo.y()) + static_cast<long>(sy()) * (v.z() - lo.z()));
  }
  Eigen::Vector3i voxel(long l) const {
    const int i = static_cast<int>(l % sx());
    const int j = static_cast<int>((l / sx()) % sy());
    const int k = static_cast<int>(l / (static_cast<long>(sx()) * sy()));
    return lo + Eigen::Vector3i(i, j, k);
  }
  bool inside(const Eigen::Vector3i& v) const { return (v.array() >= lo.array()).all() && (v.array() <= hi.array()).all(); }
};

AStarResult search(const VoxelMap& map, const Eigen::Vector3d& start, const Eigen::Vector3d& goal,
                   const AStarSettings& st, const Box& box) {
  AStarResult res;
  const Eigen::Vector3i s = map.voxel_of(start), g = map.voxel_of(goal);
  const long n = box.size();
  std::vector<float> cost(static_cast<size_t>(n), std::numeric_limits<float>::infinity());
  std::vector<std::int32_t> parent(static_cast<size_t>(n), -1);
  std::vector<std::uint8_t> closed(static_cast<size_t>(n), 0);
  struct Node {
    float f;
    std::int32_t id;
    bool operator<(const Node& o) const { return f > o.f || (f == o.f && id > o.id); }  // min-heap, deterministic ties
  };
  std::priority_queue<Node> open;
  auto h = [&](const Eigen::Vector3i& v) {
    return static_cast<float>(st.heuristic_weight * (v - g).cast<double>().norm());
  };
  const long s_id = box.local(s), g_id = box.local(g);
  cost[s_id] = 0;
  open.push({h(s), static_cast<std::int32_t>(s_id)});
  static const float kStep[4] = {0.f, 1.f, std::sqrt(2.f), std::sqrt(3.f)};
  const float bound = static_cast<float>(st.max_length / map.resolution());  // in voxel units
  // The 26 neighbours in a fixed order (dk, dj, di from -1 to 1, x fastest), with their offsets
  // in the box's and the map's linear indices: only a node on the box's boundary needs the
  // per-neighbour bounds test.
  struct Neighbour {
    Eigen::Vector3i d;
    long box_off, map_off;
    float step;
  };
  std::vector<Neighbour> nb;
  nb.reserve(26);
  for (int dk = -1; dk <= 1; ++dk)
    for (int dj = -1; dj <= 1; ++dj)
      for (int di = -1; di <= 1; ++di) {
        const int m = std::abs(di) + std::abs(dj) + std::abs(dk);
        if (m == 0) continue;
        nb.push_back({Eigen::Vector3i(di, dj, dk), di + static_cast<long>(box.sx()) * (dj + static_cast<long>(box.sy()) * dk),
                      di + static_cast<long>(map.nx()) * (dj + static_cast<long>(map.ny()) * dk), kStep[m]});
      }
  const std::vector<std::uint8_t>& cells = map.cells();
  while (!open.empty()) {
    const Node cur = open.top();
    open.pop();
    if (closed[cur.id]) continue;
    closed[cur.id] = 1;
    if (++res.expansions > st.max_expansions) return res;
    if (cur.id == g_id) break;
    const Eigen::Vector3i v = box.voxel(cur.id);
    const long v_map = map.index(v.x(), v.y(), v.z());
    const bool interior = (v.array() > box.lo.array()).all() && (v.array() < box.hi.array()).all();
    const float c_cur = cost[cur.id];
    for (const Neighbour& n : nb) {
      if (!interior && !box.inside(v + n.d)) continue;
      if (cells[static_cast<size_t>(v_map + n.map_off)] != 0) continue;
      const long id = cur.id + n.box_off;
      if (closed[id]) continue;
      const float c = c_cur + n.step;
      if (!(c < cost[id])) continue;  // before the bound test: the two commute, and h is computed once
      const Eigen::Vector3i w = v + n.d;
      const float hw = h(w);
      // g + (unweighted) h is a lower bound of any path through w: prune beyond max_length.
      if (bound > 0 && c + hw / static_cast<float>(st.heuristic_weight) > bound) continue;
      cost[id] = c;
      parent[id] = cur.id;
      open.push({c + hw, static_cast<std::int32_t>(id)});
    }
  }
  if (!closed[g_id]) return res;
  std::vector<Eigen::Vector3d> rev;
  for (long id = parent[g_id]; id >= 0 && id != s_id; id = parent[id]) {
    const Eigen::Vector3i v = box.voxel(id);
    rev.push_back(map.center(v.x(), v.y(), v.z()));
  }
  res.path.push_back(start);
  res.path.insert(res.path.end(), rev.rbegin(), rev.rend());
  res.path.push_back(goal);
  res.found = true;
  return res;
}

}  // namespace

AStarResult astar(const VoxelMap& map, const Eigen::Vector3d& start, const Eigen::Vector3d& goal,
                  const AStarSettings& st) {
  if (map.occupied_at(start) || map.occupied_at(goal)) return {};
  const Eigen::Vector3i s = map.voxel_of(start), g = map.voxel_of(goal);
  const Eigen::Vector3i dims(map.nx() - 1, map.ny() - 1, map.nz() - 1);
  const int m = static_cast<int>(std::ceil(std::min(st.search_margin / map.resolution(), 1e8)));
  Eigen::Vector3i lo = s.cwiseMin(g), hi = s.cwiseMax(g);
  if ((st.cover_lo.array() <= st.cover_hi.array()).all()) {
    lo = lo.cwiseMin(map.voxel_of(st.cover_lo));
    hi = hi.cwiseMax(map.voxel_of(st.cover_hi));
  }
  Box box{(lo.array() - m).max(0).matrix(), (hi.array() + m).min(dims.array()).matrix()};
  AStarResult r = search(map, start, goal, st, box);
  if (r.found || !st.whole_map_fallback) return r;
  const Box whole{Eigen::Vector3i::Zero(), dims};
  if (whole.size() == box.size()) return r;
  const long used = r.expansions;
  r = search(map, start, goal, st, whole);
  r.expansions += used;
  return r;
}

std::vector<Eigen::Vector3d> shorten_path(const VoxelMap& map, const std::vector<Eigen::Vector3d>& path) {
  if (path.size() <= 2) return path;
  std::vector<Eigen::Vector3d> out{path.front()};
  size_t i = 0;
  while (i + 1 < path.size()) {
    size_t j = path.size() - 1;
    while (j > i + 1 && !map.segment_free(path[i], path[j])) --j;
    out.push_back(path[j]);
    i = j;
  }
  return out;
}

std::vector<Eigen::Vector3d> split_long_pieces(const std::vector<Eigen::Vector3d>& path, double max_length) {
  if (path.empty()) return path;
  std::vector<Eigen::Vector3d> out{path.front()};
  for (size_t i = 1; i < path.size(); ++i) {
    const Eigen::Vector3d a = path[i - 1], b = path[i];
    const int parts = std::max(1, static_cast<int>(std::ceil((b - a).norm() / max_length - 1e-9)));
    for (int p = 1; p <= parts; ++p) out.push_back(a + (b - a) * (static_cast<double>(p) / parts));
  }
  return out;
}

namespace {

// Closest points of the lines a0 + s (a1 - a0) and b0 + t (b1 - b0); false if (nearly) parallel.
bool line_meeting_point(const Eigen::Vector3d& a0, const Eigen::Vector3d& a1, const Eigen::Vector3d& b0,
                        const Eigen::Vector3d& b1, Eigen::Vector3d& out) {
  const Eigen::Vector3d u = a1 - a0, v = b1 - b0, w = a0 - b0;
  const double a = u.dot(u), b = u.dot(v), c = v.dot(v), d = u.dot(w), e = v.dot(w);
  const double den = a * c - b * b;
  if (!(den > 1e-12 * a * c)) return false;
  const double s = (b * e - c * d) / den, t = (a * e - b * d) / den;
  // Only past the ends the lines share with the short piece (s >= 1 on a, t >= 1 on b): the point
  // must extend both neighbours, not fold back onto them.
  if (s < 1.0 || t < 1.0) return false;
  out = 0.5 * ((a0 + s * u) + (b0 + t * v));
  return true;
}

}  // namespace

std::vector<Eigen::Vector3d> merge_short_pieces(const VoxelMap& map, std::vector<Eigen::Vector3d> path,
                                                double min_length) {
  if (!(min_length > 0)) return path;
  auto len = [&](size_t i) { return (path[i + 1] - path[i]).norm(); };  // piece i: path[i] - path[i+1]
  const double h = map.resolution();
  // Bounded: every move removes a vertex or a short piece, so at most 2 n moves happen.
  for (size_t guard = 0; guard < 4 * path.size() + 4; ++guard) {
    bool moved = false;
    for (size_t k = 0; k + 1 < path.size() && !moved; ++k) {
      if (len(k) >= min_length || path.size() <= 2) continue;
      const size_t n = path.size();
      const bool a_interior = k >= 1, b_interior = k + 2 < n;  // path[k], path[k+1]
      // 1. Drop an end point.
      if (a_interior && map.segment_free(path[k - 1], path[k + 1])) {
        path.erase(path.begin() + static_cast<long>(k));
        moved = true;
        break;
      }
      if (b_interior && map.segment_free(path[k], path[k + 2])) {
        path.erase(path.begin() + static_cast<long>(k + 1));
        moved = true;
        break;
      }
      // 2. Replace both end points by one point q.
      if (a_interior && b_interior) {
        const Eigen::Vector3d P = path[k - 1], Q = path[k + 2], a = path[k], b = path[k + 1];
        std::vector<Eigen::Vector3d> cand;
        Eigen::Vector3d meet;
        if (line_meeting_point(P, a, Q, b, meet) && (meet - 0.5 * (a + b)).norm() <= 2.0 * min_length)
          cand.push_back(meet);
        for (double t : {0.5, 0.25, 0.75, 0.0, 1.0}) cand.push_back(a + t * (b - a));
        const Eigen::Vector3d m = 0.5 * (a + b);
        for (int dx = -2; dx <= 2; ++dx)
          for (int dy = -2; dy <= 2; ++dy)
            for (int dz = -1; dz <= 1; ++dz)
              if (dx || dy || dz) cand.push_back(m + 0.5 * h * Eigen::Vector3d(dx, dy, dz));
        double best = 1e300;
        Eigen::Vector3d best_q;
        for (const Eigen::Vector3d& q : cand) {
          const double cost = (q - P).norm() + (Q - q).norm();
          if (cost < best && !map.occupied_at(q) && map.segment_free(P, q) && map.segment_free(q, Q))
            best = cost, best_q = q;
        }
        if (best < 1e300) {
          path[k] = best_q;
          path.erase(path.begin() + static_cast<long>(k + 1));
          moved = true;
          break;
        }
      }
      // 3. Slide an end point along its other piece.
      auto slide = [&](size_t fixed, size_t mover, size_t far) {
        const Eigen::Vector3d F = path[fixed], M = path[mover], R = path[far];
        const Eigen::Vector3d d = R - M;
        const double Ld = d.norm();
        if (Ld < 2 * min_length) return false;
        // Smallest t in (0, 1) with |F - (M + t d)| >= min_length, on a grid of 1/16 of the piece.
        for (int i = 1; i <= 16; ++i) {
          const double t = i / 16.0;
          const Eigen::Vector3d M2 = M + t * d;
          if ((R - M2).norm() < min_length) return false;
          if ((M2 - F).norm() < min_length) continue;
          if (!map.segment_free(F, M2)) return false;
          path[mover] = M2;
          return true;
        }
        return false;
      };
      if (b_interior && slide(k, k + 1, k + 2)) moved = true;
      else if (a_interior && slide(k + 1, k, k - 1)) moved = true;
    }
    if (!moved) break;
  }
  return path;
}

int count_short_pieces(const std::vector<Eigen::Vector3d>& path, double min_length) {
  int c = 0;
  for (size_t i = 1; i < path.size(); ++i) c += (path[i] - path[i - 1]).norm() < min_length;
  return c;
}

std::vector<Eigen::Vector3d> shortened_pieces(const VoxelMap& planning, const VoxelMap& fallback,
                                              const std::vector<Eigen::Vector3d>& astar_path, double min_length) {
  std::vector<Eigen::Vector3d> p = merge_short_pieces(planning, shorten_path(planning, astar_path), min_length);
  if (&fallback != &planning && count_short_pieces(p, min_length) > 0) p = merge_short_pieces(fallback, p, min_length);
  return p;
}

void DurationFloor::validate(const std::string& prefix) const {
  if (!(min_duration > 0 && std::isfinite(min_duration)))
    throw std::invalid_argument(prefix + ".min_duration: must be positive and finite");
  if (!(neighbour_ratio >= 0 && neighbour_ratio <= 1))
    throw std::invalid_argument(prefix + ".neighbour_ratio: must be in [0, 1]");
}

void apply_duration_floor(std::vector<double>& T, const DurationFloor& floor) {
  const std::vector<double> T0 = T;
  for (size_t i = 0; i < T.size(); ++i) {
    double lo = floor.min_duration;
    if (i > 0) lo = std::max(lo, floor.neighbour_ratio * T0[i - 1]);
    if (i + 1 < T.size()) lo = std::max(lo, floor.neighbour_ratio * T0[i + 1]);
    T[i] = std::max(T[i], lo);
  }
}

double path_length(const std::vector<Eigen::Vector3d>& path) {
  double L = 0;
  for (size_t i = 1; i < path.size(); ++i) L += (path[i] - path[i - 1]).norm();
  return L;
}

}  // namespace atrs::envgen
