#include "atrs/envgen/astar.hpp"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>
#include <queue>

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
  while (!open.empty()) {
    const Node cur = open.top();
    open.pop();
    if (closed[cur.id]) continue;
    closed[cur.id] = 1;
    if (++res.expansions > st.max_expansions) return res;
    if (cur.id == g_id) break;
    const Eigen::Vector3i v = box.voxel(cur.id);
    for (int dk = -1; dk <= 1; ++dk)
      for (int dj = -1; dj <= 1; ++dj)
        for (int di = -1; di <= 1; ++di) {
          const int m = std::abs(di) + std::abs(dj) + std::abs(dk);
          if (m == 0) continue;
          const Eigen::Vector3i w = v + Eigen::Vector3i(di, dj, dk);
          if (!box.inside(w) || map.occupied(w.x(), w.y(), w.z())) continue;
          const long id = box.local(w);
          if (closed[id]) continue;
          const float c = cost[cur.id] + kStep[m];
          // g + (unweighted) h is a lower bound of any path through w: prune beyond max_length.
          if (bound > 0 && c + h(w) / static_cast<float>(st.heuristic_weight) > bound) continue;
          if (c < cost[id]) {
            cost[id] = c;
            parent[id] = cur.id;
            open.push({c + h(w), static_cast<std::int32_t>(id)});
          }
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
  const int m = static_cast<int>(std::ceil(st.search_margin / map.resolution()));
  Box box{(s.cwiseMin(g).array() - m).max(0).matrix(), (s.cwiseMax(g).array() + m).min(dims.array()).matrix()};
  AStarResult r = search(map, start, goal, st, box);
  if (r.found) return r;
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

double path_length(const std::vector<Eigen::Vector3d>& path) {
  double L = 0;
  for (size_t i = 1; i < path.size(); ++i) L += (path[i] - path[i - 1]).norm();
  return L;
}

}  // namespace atrs::envgen
