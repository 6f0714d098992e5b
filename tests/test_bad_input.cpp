// Bad input through the real `atrs` binary: every file of the corpus tests/data/bad/ (listed with
// its command and the expected field in MANIFEST.tsv), absurd sizes generated on the fly (and the
// grid caps behind them, in the library as well), and command-line errors. Each must end with exit status 2 and, for files, exactly one line on
// stderr that names the file and the field: never a crash (signal), a hang or a second line. And an
// interrupted generate, which must not leave a partial set under the requested name.
#include <catch2/catch.hpp>

#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include <cmath>
#include <functional>
#include <stdexcept>

#include "atrs/envgen/maps.hpp"
#include "atrs/envgen/point_cloud.hpp"
#include "support/files.hpp"

namespace fs = std::filesystem;

namespace {

const fs::path kBad = fs::path(ATRS_SOURCE_DIR) / "tests" / "data" / "bad";

struct Outcome {
  int status = -1;  ///< exit status; 128 + signal when the tool crashed
  std::string out, err;
};

using atrs::testing::slurp;

fs::path scratch(const std::string& name) {
  const fs::path d = fs::temp_directory_path() / ("atrs_bad_" + name + "_" + std::to_string(::getpid()));
  fs::remove_all(d);
  fs::create_directories(d);
  return d;
}

/// Runs `atrs args` with a 300 s watchdog (a hang fails with status 124), after the shell
/// commands `prefix` (e.g. resource limits).
Outcome run_atrs(const std::string& args, const fs::path& dir, const std::string& prefix = "") {
  const fs::path out = dir / "stdout.txt", err = dir / "stderr.txt";
  const std::string cmd = prefix + "timeout 300 " + std::string(ATRS_BINARY) + " " + args + " >" + out.string() + " 2>" +
                          err.string();
  const int rc = std::system(cmd.c_str());
  Outcome o;
  o.status = WIFEXITED(rc) ? WEXITSTATUS(rc) : 128 + WTERMSIG(rc);
  o.out = slurp(out);
  o.err = slurp(err);
  return o;
}

std::string replace_all(std::string s, const std::string& from, const std::string& to) {
  for (auto p = s.find(from); p != std::string::npos; p = s.find(from, p + to.size())) s.replace(p, from.size(), to);
  return s;
}

int lines(const std::string& s) {
  int n = 0;
  for (char c : s) n += c == '\n';
  return n + (!s.empty() && s.back() != '\n');
}

}  // namespace

TEST_CASE("every file of the bad-input corpus gives exit 2 and one line naming the file and field",
          "[cli][errors][bad]") {
  std::ifstream manifest(kBad / "MANIFEST.tsv");
  REQUIRE(manifest);
  struct Case {
    std::string file, args, expect;
  };
  std::vector<Case> cases;
  for (std::string line; std::getline(manifest, line);) {
    if (line.empty() || line[0] == '#') continue;
    std::stringstream ss(line);
    Case c;
    std::getline(ss, c.file, '\t');
    std::getline(ss, c.args, '\t');
    std::getline(ss, c.expect, '\t');
    cases.push_back(c);
  }
  REQUIRE(cases.size() >= 40);
  const fs::path dir = scratch("corpus");
  int n = 0;
  for (const Case& c : cases) {
    const std::string file = (kBad / c.file).string();
    const fs::path out = dir / ("out" + std::to_string(n++));
    std::string args = replace_all(c.args, "{f}", file);
    args = replace_all(args, "{good}", (kBad / "good_problems.json").string());
    args = replace_all(args, "{out}", out.string());
    const Outcome o = run_atrs(args, dir);
    CAPTURE(c.file, args, o.err);
    CHECK(o.status == 2);
    CHECK(lines(o.err) == 1);
    CHECK(o.err.rfind("atrs: error: ", 0) == 0);
    CHECK(o.err.find(file) != std::string::npos);
    CHECK(o.err.find(c.expect) != std::string::npos);
  }
  fs::remove_all(dir);
}

TEST_CASE("absurd sizes are refused by their cap before anything is allocated", "[cli][errors][bad]") {
  const fs::path dir = scratch("sizes");
  const std::string good = slurp(kBad / "good_problems.json");
  struct Case {
    std::string name, from, to, expect;
  };
  // Elements are placeholders: the count is checked before any element is read.
  std::string ten_million(2 * 10000000, '0');
  for (std::size_t k = 1; k < ten_million.size(); k += 2) ten_million[k] = ',';
  ten_million.pop_back();
  std::string million_rows;
  million_rows.reserve(10 * 1000000);
  for (int r = 0; r < 1000000; ++r) million_rows += r ? ",[0,0,1,9]" : "[0,0,1,9]";
  const auto seg0 = good.find("\"corridor\": [");
  REQUIRE(seg0 != std::string::npos);
  const std::vector<std::pair<std::string, std::string>> files = {
      {"segments_1e7.json",
       replace_all(good, "\"segments\": [", "\"segments\": [" + ten_million + "], \"unused\": [")},
      {"halfspaces_1e6.json", good.substr(0, seg0) + "\"corridor\": [" + million_rows + "," + good.substr(seg0 + 13)},
      {"knots_1e7.json", replace_all(good, "\"knots\": [", "\"knots\": [" + ten_million + "], \"unused\": [")},
  };
  const std::vector<std::string> expect = {"problems[0].segments: 10000000 segments, more than the cap of 100000",
                                           "problems[0].segments[0].corridor: 1000006 rows, more than the cap of 1000",
                                           "problems[0].knots: 10000000 knots, more than the cap of 100001"};
  for (std::size_t k = 0; k < files.size(); ++k) {
    const fs::path f = dir / files[k].first;
    std::ofstream(f, std::ios::binary) << files[k].second;
    const Outcome o = run_atrs("plan --problems " + f.string(), dir);
    CAPTURE(files[k].first, o.err.substr(0, 300));
    CHECK(o.status == 2);
    CHECK(lines(o.err) == 1);
    CHECK(o.err.find(f.string()) != std::string::npos);
    CHECK(o.err.find(expect[k]) != std::string::npos);
  }
  // A file beyond the input cap is refused by its size, unread (a sparse file: no disk used).
  const fs::path huge = dir / "huge.json";
  std::ofstream(huge).put('{');
  fs::resize_file(huge, (256LL << 20) + 1);
  const Outcome o = run_atrs("plan --problems " + huge.string(), dir);
  CHECK(o.status == 2);
  CHECK(o.err.find("more than the cap of") != std::string::npos);
  fs::remove_all(dir);
}

TEST_CASE("grid sizes from the command line are held to the caps before anything is allocated",
          "[cli][errors][bad]") {
  // A two-point cloud that plans fine; each flag below alone makes the grid or the inflation
  // absurd. Before the caps, --bounds of 2e6 m gave std::bad_alloc and exit 1.
  const fs::path dir = scratch("grid_caps");
  const fs::path cloud = dir / "two_points.ply";
  std::ofstream(cloud) << "ply\nformat ascii 1.0\nelement vertex 2\nproperty float x\nproperty float y\n"
                          "property float z\nend_header\n0 0 0\n4 4 2\n";
  const std::string plan = "plan --map " + cloud.string() + " --start 1,1,1 --goal 3,3,1 ";
  const std::string replan = "replan --cloud " + cloud.string() + " --start 1,1,1 --goal 3,3,1 --out " +
                             (dir / "replan").string() + " ";
  struct Case {
    std::string args, expect;
  };
  const std::vector<Case> cases = {
      {plan + "--bounds -1e6,-1e6,-1e6,1e6,1e6,1e6",
       "--bounds: the grid would have 5.12e+20 voxels (8000000 x 8000000 x 8000000), more than the cap of 400000000"},
      {plan + "--bounds -1e300,-1e300,-1e300,1e300,1e300,1e300", "--bounds: the grid would have inf voxels"},
      {plan + "--bounds 0,0,0,100,100,100 --resolution 0.01", "--bounds: the grid would have 1000000000000 voxels"},
      {plan + "--bounds 0,0,0,-1,5,5", "--bounds: need x0 < x1"},
      {plan + "--resolution 0.001", "--resolution: must be in [0.01, 10] m (got 0.001)"},
      {plan + "--resolution -1", "--resolution: must be in [0.01, 10] m (got -1)"},
      {plan + "--robot-radius 1e6", "--robot-radius: 1e+06 m is 4000000 voxels of edge 0.25 m, more than the cap of 128"},
      {plan + "--clearance 40", "--clearance: 40 m is 160 voxels"},
      {replan + "--resolution 0.001", "--resolution: must be in [0.01, 10] m"},
      {replan + "--robot-radius 1e6", "--robot-radius: 1e+06 m is 4000000 voxels"},
      {replan + "--clearance 1e6", "--clearance: 1e+06 m is 4000000 voxels"},
  };
  for (const Case& c : cases) {
    const Outcome o = run_atrs(c.args, dir);
    CAPTURE(c.args, o.err);
    CHECK(o.status == 2);
    CHECK(lines(o.err) == 1);
    CHECK(o.err.rfind("atrs: error: ", 0) == 0);
    CHECK(o.err.find(c.expect) != std::string::npos);
  }
  // Within the caps the same cloud plans (the checks refuse sizes, not the command).
  const Outcome ok = run_atrs(plan + "--bounds -1,-1,-1,5,5,3 --resolution 0.25", dir);
  CAPTURE(ok.out, ok.err);
  CHECK(ok.status == 0);
  CHECK(ok.out.find("24 x 24 x 16 voxels") != std::string::npos);
  fs::remove_all(dir);
}

TEST_CASE("the map and voxel caps hold in the library: no overflow, no allocation beyond them", "[envgen][errors][bad]") {
  using namespace atrs::envgen;
  auto message = [](const std::function<void()>& f) -> std::string {
    try {
      f();
    } catch (const std::invalid_argument& e) {
      return e.what();
    }
    return "(no std::invalid_argument)";
  };
  // The product of three axis counts that overflows 64 bits is still over the cap.
  CHECK_THAT(message([] { check_voxel_count(3e6, 3e6, 3e6, "grid"); }),
             Catch::StartsWith("grid: the grid would have 2.7e+19 voxels"));
  CHECK_NOTHROW(check_voxel_count(1000, 1000, 400, "grid"));
  CHECK_THAT(message([] { check_voxel_count(1000, 1000, 401, "grid"); }), Catch::Contains("more than the cap of 400000000"));
  CHECK_THAT(message([] { VoxelMap(Eigen::Vector3d::Zero(), 0.1, 1 << 20, 1 << 20, 1 << 20); }),
             Catch::StartsWith("VoxelMap: the grid would have"));
  // Explicit bounds go through the same cap as a cloud's own extent.
  PointCloud cloud;
  cloud.points = {Eigen::Vector3d(1, 1, 1)};
  VoxelizeSettings vs;
  vs.bounds = Bounds{Eigen::Vector3d::Constant(-1e6), Eigen::Vector3d::Constant(1e6)};
  CHECK_THAT(message([&] { voxelize(cloud, vs); }), Catch::StartsWith("bounds: the grid would have 5.12e+20 voxels"));
  vs.bounds.reset();
  cloud.points.push_back(Eigen::Vector3d::Constant(2e6));
  CHECK_THAT(message([&] { voxelize(cloud, vs); }), Catch::StartsWith("resolution: the grid would have"));
  // Map settings: the grid, the cube and the cell counts.
  MapSettings ms;
  ms.size = Eigen::Vector3d(20000, 20000, 50);
  CHECK_THAT(message([&] { ms.validate(); }), Catch::StartsWith("map.size: the grid would have 1280000000000 voxels (80000 x 80000 x 200)"));
  ms = MapSettings{};
  ms.forest_cubes = kMaxForestCubes + 1;
  CHECK_THAT(message([&] { ms.validate(); }), Catch::StartsWith("map.forest_cubes: must be in [0, 1000000]"));
  ms = MapSettings{};
  ms.maze_cells = 2000000000;
  CHECK_THAT(message([&] { ms.validate(); }), Catch::StartsWith("map.maze_cells: must be in [2, 10000]"));
  // Inflation radius: the ball's offsets are capped; NaN is refused, not taken for zero.
  const VoxelMap small(Eigen::Vector3d::Zero(), 0.25, 8, 8, 4);
  CHECK_THAT(message([&] { (void)small.inflated(1e6); }), Catch::StartsWith("radius: 1e+06 m is 4000000 voxels"));
  CHECK_THAT(message([&] { (void)small.inflated(std::nan("")); }), Catch::StartsWith("radius: must be finite"));
  CHECK(small.inflated(0.5).size() == small.size());
  // A point far outside the grid (or NaN) maps to an out-of-bounds voxel, without an int overflow.
  for (const Eigen::Vector3d& p : {Eigen::Vector3d(1e30, 1, 1), Eigen::Vector3d(-1e30, 1, 1),
                                   Eigen::Vector3d(std::nan(""), 1, 1)}) {
    const Eigen::Vector3i v = small.voxel_of(p);
    CHECK_FALSE(small.in_bounds(v.x(), v.y(), v.z()));
    CHECK(small.occupied_at(p));
  }
}

TEST_CASE("command-line errors print usage and exit 2", "[cli][errors]") {
  const fs::path dir = scratch("flags");
  const std::string good = (kBad / "good_problems.json").string();
  const std::vector<std::string> bad = {
      "",                                              // no subcommand
      "frobnicate",                                    // unknown subcommand
      "plan --problems " + good + " --bogus",          // unknown flag
      "plan --problems",                               // missing value
      "plan",                                          // missing required option
      "plan --problems " + good + " --threads -3",     // out of range
      "plan --problems " + good + " --threads many",   // not a number
      "plan --problems " + (dir / "none.json").string(),  // no such file
      "train --problems " + good + " --out " + (dir / "t").string() + " --episodes 0",
      "evaluate --problems " + good + " --out " + (dir / "e").string() + " --threads 100000",
      "generate --map perlin --out " + (dir / "g.json").string() + " --density 2",
      "plan --problems " + good + " --method bogus",    // not a method
      "plan --problems " + good + " --start 1,1,1",     // a point-cloud option with a problem set
  };
  for (const std::string& args : bad) {
    const Outcome o = run_atrs(args, dir);
    CAPTURE(args, o.err);
    CHECK(o.status == 2);
    CHECK(o.err.find("Usage") != std::string::npos);
  }
  // A value error found after parsing is an input error too: one line, no usage.
  const Outcome o = run_atrs("plan --problems " + good + " --index 7", dir);
  CHECK(o.status == 2);
  CHECK(o.err.find("--index") != std::string::npos);
  fs::remove_all(dir);
}

TEST_CASE("unwritable or unusable output paths fail before any work", "[cli][errors][io]") {
  const fs::path dir = scratch("outdirs");
  const std::string good = (kBad / "good_problems.json").string();
  const fs::path file = dir / "a_file";
  std::ofstream(file) << "x";
  // A regular file where a directory is needed, and a directory below a regular file.
  for (const std::string& args :
       {"plan --problems " + good + " --out " + (file / "traj.json").string(),
        "plan --problems " + good + " --out " + dir.string(),
        "generate --map perlin --count 1 --out " + (file / "set.json").string(),
        "evaluate --problems " + good + " --methods top --out " + file.string(),
        "train --problems " + good + " --episodes 1 --out " + (file / "run").string()}) {
    const Outcome o = run_atrs(args, dir);
    CAPTURE(args, o.err);
    CHECK(o.status == 2);
    CHECK(lines(o.err) == 1);
    CHECK(o.err.find("--out") != std::string::npos);
    CHECK(o.out.find("problem 0") == std::string::npos);  // nothing was solved
  }
  if (::geteuid() != 0) {  // root writes anywhere: the permission case only means something for users
    const fs::path ro = dir / "readonly";
    fs::create_directories(ro);
    fs::permissions(ro, fs::perms::owner_read | fs::perms::owner_exec);
    const Outcome o = run_atrs("evaluate --problems " + good + " --methods top --out " + ro.string(), dir);
    CHECK(o.status == 2);
    CHECK(o.err.find("not writable") != std::string::npos);
    fs::permissions(ro, fs::perms::owner_all);
  }
  // A (nearly) full disk, simulated by a 512 KiB file-size limit (SIGXFSZ ignored, so writes
  // fail with EFBIG as they would with ENOSPC): the 1 MiB probe fails before any work.
  for (const std::string& args : {"plan --problems " + good + " --out " + (dir / "t.json").string(),
                                  "train --problems " + good + " --episodes 1 --out " + (dir / "run").string()}) {
    const Outcome o = run_atrs(args, dir, "trap '' XFSZ; ulimit -f 512; ");
    CAPTURE(args, o.err);
    CHECK(o.status == 2);
    CHECK(lines(o.err) == 1);
    CHECK(o.err.find("cannot write 1 MiB") != std::string::npos);
  }
  fs::remove_all(dir);
}

TEST_CASE("an interrupted atrs generate keeps its instances in OUT.partial and never writes OUT", "[cli][faults]") {
  // Scripts skip a set whose file exists (scripts/eval_paper_table.sh): a partial set under the
  // requested name would silently shrink every later table. SIGINT once the first progress line
  // is out (generation under way, the handler installed); the run must stop with 130.
  const fs::path dir = scratch("interrupt");
  const fs::path out = dir / "set.json", err = dir / "stderr.txt";
  const pid_t pid = ::fork();
  REQUIRE(pid >= 0);
  if (pid == 0) {
    std::freopen("/dev/null", "w", stdout);
    std::freopen(err.c_str(), "w", stderr);
    ::execl(ATRS_BINARY, "atrs", "generate", "--map", "perlin", "--length", "long", "--count", "2000", "--seed", "7",
            "--out", out.c_str(), static_cast<char*>(nullptr));
    ::_exit(127);
  }
  const auto t0 = std::chrono::steady_clock::now();
  while (slurp(err).find("%)") == std::string::npos && std::chrono::steady_clock::now() - t0 < std::chrono::seconds(600))
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  ::kill(pid, SIGINT);
  int status = 0;
  ::waitpid(pid, &status, 0);
  CAPTURE(slurp(err));
  REQUIRE(WIFEXITED(status));
  CHECK(WEXITSTATUS(status) == 130);
  CHECK_FALSE(fs::exists(out));
  const fs::path partial = dir / "set.json.partial";
  REQUIRE(fs::exists(partial));
  const std::string text = slurp(partial);
  CHECK(text.find("atrs-problems/1") != std::string::npos);
  CHECK(slurp(err).find("set.json not written") != std::string::npos);
  fs::remove_all(dir);
}
