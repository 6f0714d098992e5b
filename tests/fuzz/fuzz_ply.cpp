// libFuzzer harness: the PLY point-cloud reader (envgen::read_ply) and voxelize on arbitrary
// bytes. Every input must either load or throw an input error (std::invalid_argument); a loaded
// cloud must voxelize into a grid within the voxel cap or be refused the same way, and every
// point inside the grid must land on an occupied voxel. Anything else (a crash, a sanitizer
// report, another exception, a hang) is a bug. Built by scripts/fuzz.sh.
//
// read_ply takes a path: each input is written to one scratch file per process first. The first
// byte also picks the voxelization: the resolution, and whether the cloud's own bounds, explicit
// bounds taken from its first and last points, or the bounding box is used.
#include <unistd.h>

#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <filesystem>
#include <stdexcept>
#include <string>

#include "atrs/envgen/point_cloud.hpp"

namespace {

const std::string& scratch_path() {
  static const std::string path =
      (std::filesystem::temp_directory_path() / ("atrs_fuzz_ply_" + std::to_string(::getpid()) + ".ply")).string();
  return path;
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string& path = scratch_path();
  {
    std::FILE* f = std::fopen(path.c_str(), "wb");
    if (!f) __builtin_trap();
    if (size && std::fwrite(data, 1, size, f) != size) __builtin_trap();
    std::fclose(f);
  }
  atrs::envgen::PointCloud cloud;
  try {
    cloud = atrs::envgen::read_ply(path);
  } catch (const std::invalid_argument&) {
    return 0;
  }
  if (cloud.points.empty()) __builtin_trap();  // read_ply refuses a cloud without points
  for (const auto& p : cloud.points)
    if (!p.allFinite()) __builtin_trap();  // ... and non-finite coordinates
  const std::uint8_t pick = size ? data[0] : 0;
  static const double kResolutions[8] = {0.25, 0.01, 1.0, 10.0, 0.1, 0.005, 0.5, 3.0};  // 0.005: refused
  atrs::envgen::VoxelizeSettings vs;
  vs.resolution = kResolutions[pick & 7];
  vs.max_voxels = 1'000'000;  // the cap logic with fast runs (the default cap allows 400 MB grids)
  if (pick & 8) vs.keep_inside = {cloud.points.front() + Eigen::Vector3d(1, -1, 0.5)};
  if (pick & 16) {
    const Eigen::Vector3d a = cloud.points.front(), b = cloud.points.back();
    vs.bounds = atrs::envgen::Bounds{a.cwiseMin(b) - Eigen::Vector3d::Constant(0.3),
                                     a.cwiseMax(b) + Eigen::Vector3d::Constant(0.3)};
  }
  try {
    const atrs::envgen::VoxelMap map = atrs::envgen::voxelize(cloud, vs);
    if (map.size() <= 0 || map.size() > vs.max_voxels) __builtin_trap();
    for (const auto& p : cloud.points)
      if (map.contains(p) && !map.occupied_at(p)) __builtin_trap();
  } catch (const std::invalid_argument&) {
  }
  return 0;
}
