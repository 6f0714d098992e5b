#include "atrs/envgen/point_cloud.hpp"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <fstream>
#include <iterator>
#include <sstream>
#include <stdexcept>

namespace atrs::envgen {

namespace {

enum class Format { ascii, little, big };

struct Property {
  std::string name, type;
  int size = 0;          // bytes of a scalar property
  bool list = false;     // list property (ASCII only)
};

struct Element {
  std::string name;
  long long count = 0;
  std::vector<Property> props;
};

int type_size(const std::string& t) {
  if (t == "char" || t == "int8" || t == "uchar" || t == "uint8") return 1;
  if (t == "short" || t == "int16" || t == "ushort" || t == "uint16") return 2;
  if (t == "int" || t == "int32" || t == "uint" || t == "uint32" || t == "float" || t == "float32") return 4;
  if (t == "double" || t == "float64") return 8;
  return 0;
}

constexpr long long kMaxVertices = 1'000'000'000;

}  // namespace

namespace {

// One PLY file, read whole: the header, then the vertices in ASCII or binary.
class PlyReader {
 public:
  explicit PlyReader(const std::string& path) : path_(path) {
    std::ifstream in(path, std::ios::binary);
    if (!in) fail("cannot open the file");
    data_.assign(std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>());
    if (data_.empty()) fail("empty file, not a PLY point cloud");
  }

  PointCloud read() {
    parse_header();
    const auto vit = vertex_element();
    // Every vertex takes at least 6 bytes of the body ("0 0 0\n"; 12 in binary): a count the file
    // cannot hold reserves no more than the file can (the truncation is reported below).
    cloud_.points.reserve(
        static_cast<std::size_t>(std::min<long long>(vit->count, static_cast<long long>((data_.size() - pos_) / 6 + 1))));
    if (format_ == Format::ascii) read_ascii(vit);
    else read_binary(vit);
    return std::move(cloud_);
  }

 private:
  using ElementIt = std::vector<Element>::const_iterator;

  [[noreturn]] void fail(const std::string& why) const { throw std::invalid_argument(path_ + ": " + why); }

  bool next_line(std::string& line) {
    if (pos_ >= data_.size()) return false;
    const std::size_t nl = data_.find('\n', pos_);
    const std::size_t end = nl == std::string::npos ? data_.size() : nl;
    line = data_.substr(pos_, end - pos_);
    if (!line.empty() && line.back() == '\r') line.pop_back();
    pos_ = nl == std::string::npos ? data_.size() : nl + 1;
    return true;
  }

  // Header: lines up to "end_header".
  void parse_header() {
    std::string line;
    if (!next_line(line) || line != "ply") fail("not a PLY file (the first line must be 'ply')");
    bool have_format = false, ended = false;
    int line_no = 1;
    while (next_line(line)) {
      ++line_no;
      std::istringstream ls(line);
      std::string word;
      ls >> word;
      const std::string where = "header line " + std::to_string(line_no);
      if (word == "end_header") {
        ended = true;
        break;
      }
      if (word.empty() || word == "obj_info") continue;
      if (word == "comment") {
        atrs_comment(ls, where);
      } else if (word == "format") {
        std::string f, version;
        ls >> f >> version;
        if (f == "ascii") format_ = Format::ascii;
        else if (f == "binary_little_endian") format_ = Format::little;
        else if (f == "binary_big_endian") format_ = Format::big;
        else fail(where + ": unknown format '" + f + "' (ascii, binary_little_endian, binary_big_endian)");
        have_format = true;
      } else if (word == "element") {
        Element e;
        if (!(ls >> e.name >> e.count) || e.count < 0) fail(where + ": 'element NAME COUNT' expected");
        if (e.name == "vertex" && e.count > kMaxVertices)
          fail(where + ": " + std::to_string(e.count) + " vertices, more than the cap of " + std::to_string(kMaxVertices));
        elements_.push_back(e);
      } else if (word == "property") {
        property(ls, where);
      } else {
        fail(where + ": unexpected '" + word + "'");
      }
    }
    if (!ended) fail("truncated header (no 'end_header' line)");
    if (!have_format) fail("the header has no 'format' line");
  }

  // "comment atrs bounds x0 y0 z0 x1 y1 z1 resolution r": the map's extent and voxel edge.
  void atrs_comment(std::istringstream& ls, const std::string& where) {
    std::string tag;
    ls >> tag;
    if (tag != "atrs") return;
    for (std::string key; ls >> key;) {
      if (key == "bounds") {
        Bounds b;
        if (!(ls >> b.lo.x() >> b.lo.y() >> b.lo.z() >> b.hi.x() >> b.hi.y() >> b.hi.z()) ||
            !(b.hi.array() > b.lo.array()).all() || !b.lo.allFinite() || !b.hi.allFinite())
          fail(where + ": 'comment atrs bounds' needs six finite numbers x0 y0 z0 x1 y1 z1 with x1 > x0, ...");
        cloud_.bounds = b;
      } else if (key == "resolution") {
        double r = 0;
        if (!(ls >> r) || !(r > 0) || !std::isfinite(r)) fail(where + ": 'resolution' needs a positive number");
        cloud_.resolution = r;
      }
    }
  }

  void property(std::istringstream& ls, const std::string& where) {
    if (elements_.empty()) fail(where + ": property before any element");
    Property p;
    ls >> p.type;
    if (p.type == "list") {
      std::string count_type, item_type;
      ls >> count_type >> item_type >> p.name;
      if (!type_size(count_type) || !type_size(item_type)) fail(where + ": unknown list property type");
      p.list = true;
    } else {
      ls >> p.name;
      p.size = type_size(p.type);
      if (!p.size) fail(where + ": unknown property type '" + p.type + "'");
    }
    if (p.name.empty()) fail(where + ": property without a name");
    elements_.back().props.push_back(p);
  }

  // The vertex element, with float or double x, y, z (their positions in ix_, iy_, iz_).
  ElementIt vertex_element() {
    const auto vit = std::find_if(elements_.cbegin(), elements_.cend(), [](const Element& e) { return e.name == "vertex"; });
    if (vit == elements_.cend()) fail("no 'vertex' element: not a point cloud");
    for (int k = 0; k < static_cast<int>(vit->props.size()); ++k) {
      const Property& p = vit->props[static_cast<std::size_t>(k)];
      if (p.name == "x") ix_ = k;
      if (p.name == "y") iy_ = k;
      if (p.name == "z") iz_ = k;
    }
    if (ix_ < 0 || iy_ < 0 || iz_ < 0) fail("the vertex element needs properties x, y and z");
    for (int k : {ix_, iy_, iz_}) {
      const Property& p = vit->props[static_cast<std::size_t>(k)];
      if (p.list || (p.type != "float" && p.type != "float32" && p.type != "double" && p.type != "float64"))
        fail("vertex property " + p.name + " must be float or double (it is " + p.type + ")");
    }
    if (vit->count == 0) fail("the cloud has no points (element vertex 0)");
    return vit;
  }

  void add(const Eigen::Vector3d& v, long long k) {
    if (!v.allFinite()) fail("vertex " + std::to_string(k) + ": non-finite coordinate (NaN or infinity)");
    cloud_.points.push_back(v);
  }

  void read_ascii(ElementIt vit) {
    std::string line;
    // Elements before the vertices: skip their lines.
    for (auto e = elements_.cbegin(); e != vit; ++e)
      for (long long k = 0; k < e->count; ++k)
        if (!next_line(line)) fail("truncated: element " + e->name + " has fewer than " + std::to_string(e->count) + " lines");
    for (long long k = 0; k < vit->count; ++k) {
      if (!next_line(line))
        fail("truncated: " + std::to_string(vit->count) + " vertices declared, " + std::to_string(k) + " found");
      std::istringstream ls(line);
      Eigen::Vector3d v;
      for (int j = 0; j < static_cast<int>(vit->props.size()); ++j) {
        const Property& p = vit->props[static_cast<std::size_t>(j)];
        std::string tok;
        if (p.list) {
          long n = 0;
          if (!(ls >> n) || n < 0) fail("vertex " + std::to_string(k) + ": bad list count");
          for (long q = 0; q < n; ++q)
            if (!(ls >> tok)) fail("vertex " + std::to_string(k) + ": fewer list entries than its count");
          continue;
        }
        if (!(ls >> tok)) fail("vertex " + std::to_string(k) + ": fewer values than properties");
        if (j == ix_ || j == iy_ || j == iz_) {
          char* end = nullptr;
          const double val = std::strtod(tok.c_str(), &end);
          if (end == tok.c_str() || *end != '\0') fail("vertex " + std::to_string(k) + ": '" + tok + "' is not a number");
          (j == ix_ ? v.x() : j == iy_ ? v.y() : v.z()) = val;
        }
      }
      add(v, k);
    }
  }

  static long long stride(const Element& e) {
    long long s = 0;
    for (const Property& p : e.props) s += p.size;
    return s;
  }

  double scalar(const char* p, const Property& prop) const {
    char b[8];
    std::memcpy(b, p, static_cast<std::size_t>(prop.size));
    if (format_ == Format::big) std::reverse(b, b + prop.size);
    if (prop.size == 4) {
      float f;
      std::memcpy(&f, b, 4);
      return static_cast<double>(f);
    }
    double d;
    std::memcpy(&d, b, 8);
    return d;
  }

  // Binary: every element before the vertices must have fixed-size properties.
  void read_binary(ElementIt vit) {
    for (auto e = elements_.cbegin(); e <= vit; ++e)
      for (const Property& p : e->props)
        if (p.list) fail("binary element " + e->name + " has a list property before the vertices (not supported)");
    // The byte count in floating point: element counts of any size cannot overflow it.
    const long long have = static_cast<long long>(data_.size() - pos_);
    const long long vs = stride(*vit);
    double need = 0;
    for (auto e = elements_.cbegin(); e <= vit; ++e) need += static_cast<double>(stride(*e)) * static_cast<double>(e->count);
    if (static_cast<double>(have) < need) {
      std::ostringstream why;
      why.precision(20);
      why << "truncated: " << vit->count << " vertices of " << vs << " bytes need " << need
          << " bytes after the header, the file has " << have;
      fail(why.str());
    }
    long long skip = 0;  // exact now: at most `have`
    for (auto e = elements_.cbegin(); e != vit; ++e) skip += stride(*e) * e->count;
    std::vector<long long> offset(vit->props.size());
    long long o = 0;
    for (std::size_t j = 0; j < vit->props.size(); ++j) offset[j] = o, o += vit->props[j].size;
    const auto at = [&](const char* row, int j) {
      return scalar(row + offset[static_cast<std::size_t>(j)], vit->props[static_cast<std::size_t>(j)]);
    };
    const char* base = data_.data() + pos_ + skip;
    for (long long k = 0; k < vit->count; ++k) {
      const char* row = base + k * vs;
      add(Eigen::Vector3d(at(row, ix_), at(row, iy_), at(row, iz_)), k);
    }
  }

  std::string path_, data_;
  std::size_t pos_ = 0;
  Format format_ = Format::ascii;
  std::vector<Element> elements_;
  PointCloud cloud_;
  int ix_ = -1, iy_ = -1, iz_ = -1;
};

}  // namespace

PointCloud read_ply(const std::string& path) { return PlyReader(path).read(); }

void check_resolution(double resolution, const std::string& field) {
  if (!(resolution >= kMinResolution && resolution <= kMaxResolution)) {
    std::ostringstream s;
    s << field << ": must be in [" << kMinResolution << ", " << kMaxResolution << "] m (got " << resolution << ")";
    throw std::invalid_argument(s.str());
  }
}

Eigen::Vector3i check_grid(const Bounds& b, double resolution, const std::string& field, long long max_voxels) {
  if (!b.lo.allFinite() || !b.hi.allFinite() || !(b.hi.array() > b.lo.array()).all())
    throw std::invalid_argument(field + ": need x0 < x1, y0 < y1, z0 < z1, all finite");
  // Counts in floating point: huge bounds cannot overflow the product (voxel_map.hpp).
  double cells[3];
  for (int d = 0; d < 3; ++d) cells[d] = std::max(1.0, std::ceil((b.hi[d] - b.lo[d]) / resolution - 1e-6));
  check_voxel_count(cells[0], cells[1], cells[2], field, std::min(max_voxels, kMaxVoxels));
  return Eigen::Vector3i(static_cast<int>(cells[0]), static_cast<int>(cells[1]), static_cast<int>(cells[2]));
}

VoxelMap voxelize(const PointCloud& cloud, const VoxelizeSettings& st) {
  const double res = st.resolution;
  check_resolution(res, "resolution");
  Bounds b;
  if (st.bounds || cloud.bounds) {
    b = st.bounds ? *st.bounds : *cloud.bounds;
  } else {
    if (cloud.points.empty()) throw std::invalid_argument("bounds: an empty cloud needs explicit bounds");
    b.lo = b.hi = cloud.points.front();
    for (const auto& p : cloud.points) b.lo = b.lo.cwiseMin(p), b.hi = b.hi.cwiseMax(p);
    b.lo.array() -= 0.5 * res;
    b.hi.array() += 0.5 * res;
    for (const auto& p : st.keep_inside) {
      b.lo = b.lo.cwiseMin(p - Eigen::Vector3d::Constant(res));
      b.hi = b.hi.cwiseMax(p + Eigen::Vector3d::Constant(res));
    }
    // Snap outward to the resolution grid (with a little slack for float32 coordinates).
    for (int d = 0; d < 3; ++d) {
      b.lo[d] = std::floor(b.lo[d] / res + 1e-6) * res;
      b.hi[d] = std::ceil(b.hi[d] / res - 1e-6) * res;
    }
  }
  // The bounds are the field at fault when given, else the resolution (the cloud's own extent).
  const Eigen::Vector3i n = check_grid(b, res, st.bounds || cloud.bounds ? "bounds" : "resolution", st.max_voxels);
  VoxelMap map(b.lo, res, n.x(), n.y(), n.z());
  for (const auto& p : cloud.points) {
    const Eigen::Vector3i v = map.voxel_of(p);
    if (map.in_bounds(v.x(), v.y(), v.z())) map.set(v.x(), v.y(), v.z(), true);
  }
  return map;
}

CloudMap load_cloud_map(const CloudMapRequest& r, const CloudMapFields& f) {
  if (r.resolution != 0) check_resolution(r.resolution, f.resolution);  // 0: the file's, else 0.25
  if (r.bounds && r.resolution != 0) check_grid(*r.bounds, r.resolution, f.bounds);
  const PointCloud cloud = read_ply(r.path);
  VoxelizeSettings vs;
  vs.resolution = r.resolution > 0 ? r.resolution : cloud.resolution.value_or(0.25);
  vs.bounds = r.bounds;
  vs.keep_inside = r.keep_inside;
  check_resolution(vs.resolution, r.resolution > 0 ? f.resolution : r.path + ": resolution");
  if (r.bounds) check_grid(*r.bounds, vs.resolution, f.bounds);
  check_inflation_radius(r.robot_radius, vs.resolution, f.robot_radius);
  check_inflation_radius(r.clearance, vs.resolution, f.clearance);
  CloudMap out;
  out.points = cloud.points.size();
  try {  // what is left to refuse is the file's: its bounds comment or its extent
    out.raw = voxelize(cloud, vs);
  } catch (const std::invalid_argument& e) {
    throw std::invalid_argument(r.path + ": " + e.what());
  }
  return out;
}

}  // namespace atrs::envgen
