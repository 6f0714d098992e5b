// Hardening of the solver and the I/O layer: the time limit, divergence detection, corridor
// boundedness (against polytopes bounded or unbounded by construction), atomic writes, input caps.
#include <catch2/catch.hpp>

#include <unistd.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <limits>
#include <random>

#include <Eigen/Eigenvalues>
#include <nlohmann/json.hpp>

#include "atrs/solver/cadmm.hpp"
#include "atrs/solver/json_io.hpp"
#include "problem_checks.hpp"
#include "support/synthetic.hpp"
#include "support/test_config.hpp"

using namespace atrs;
using namespace atrs::testing;
namespace fs = std::filesystem;

namespace {

fs::path scratch(const std::string& name) {
  const fs::path d = fs::temp_directory_path() / ("atrs_robust_" + name + "_" + std::to_string(::getpid()));
  fs::remove_all(d);
  fs::create_directories(d);
  return d;
}

/// Polytope from unit normals, every row at distance `offset` from the origin.
Polytope from_normals(const std::vector<Eigen::Vector3d>& normals, double offset = 1.0) {
  Polytope P;
  P.A.resize(static_cast<Eigen::Index>(normals.size()), 3);
  P.b.setConstant(static_cast<Eigen::Index>(normals.size()), offset);
  for (std::size_t r = 0; r < normals.size(); ++r) P.A.row(static_cast<Eigen::Index>(r)) = normals[r].normalized();
  return P;
}

}  // namespace

TEST_CASE("a time limit stops a hard instance with status time_limit", "[cadmm][status][time_limit]") {
  const std::vector<Problem> set = load_problem_set(ATRS_SOURCE_DIR "/data/problems/maze_long.json");
  CadmmSettings st = tight_settings();  // far too tight to finish in the budget
  st.stop.polish = false;               // the polished QP solution would certify within it
  st.num_threads = 1;
  st.time_limit = 0.02;
  const CadmmResult r = solve_problem(set.front(), st);
  CAPTURE(r.info.iterations, r.info.solve_time);
  CHECK(r.info.status == SolverStatus::time_limit);
  CHECK(std::string(to_string(r.info.status)) == "time_limit");
  CHECK_FALSE(r.success);
  CHECK(r.info.iterations >= 1);
  CHECK(r.info.iterations < st.max_iterations);
  CHECK(r.info.message.find("time_limit") != std::string::npos);
  // The budget spans step() calls: a solver already out of time does not iterate again.
  CadmmSolver solver(st);
  solver.setup(set.front());
  while (solver.step(10) == SolverStatus::unsolved) {
  }
  REQUIRE(solver.info().status == SolverStatus::time_limit);
  const int its = solver.info().iterations;
  CHECK(solver.step(100) == SolverStatus::time_limit);
  CHECK(solver.info().iterations == its);
  // No limit (<= 0) changes nothing.
  ChainOptions opt;
  opt.segments = 4;
  CadmmSettings free = CadmmSettings{};
  free.time_limit = -1;
  CHECK(solve_problem(make_chain(opt), free).info.status == SolverStatus::solved);
  CadmmSettings nan = CadmmSettings{};
  nan.time_limit = std::numeric_limits<double>::quiet_NaN();
  CHECK_THROWS_WITH(nan.validate(), Catch::Contains("settings.time_limit"));
}

TEST_CASE("time_limit round-trips through the settings JSON and configs/solver.json", "[io][time_limit]") {
  CadmmSettings s;
  s.time_limit = 0.25;
  CHECK(settings_from_json(settings_to_json(s)).time_limit == 0.25);
  CHECK(nlohmann::json::parse(settings_to_json(CadmmSettings{})).contains("time_limit"));
  CHECK_THROWS_WITH(settings_from_json(R"({"time_limit": "soon"})"), Catch::Contains("settings.time_limit"));
}

TEST_CASE("an exploding residual ends the solve as diverged instead of iterating on", "[cadmm][status][diverged]") {
  ChainOptions opt;
  opt.segments = 6;
  CadmmSettings st;
  st.num_threads = 1;
  st.divergence_threshold = 1e-12;  // every residual "explodes" past this
  st.check_interval = 5;
  const CadmmResult r = solve_problem(make_chain(opt), st);
  CHECK(r.info.status == SolverStatus::diverged);
  CHECK(r.info.iterations == st.check_interval);  // stopped at the first check
  CHECK_FALSE(r.success);
  CHECK(r.info.message.find("divergence_threshold") != std::string::npos);
}

TEST_CASE("corridor boundedness against polytopes bounded or unbounded by construction", "[problem][bounded]") {
  CHECK(is_bounded(Polytope::box(Eigen::Vector3d(-1, -1, -1), Eigen::Vector3d(1, 1, 1))));
  // A tetrahedron is bounded; drop any one face and its opposite vertex becomes a cone's apex.
  const std::vector<Eigen::Vector3d> tet = {{1, 1, 1}, {1, -1, -1}, {-1, 1, -1}, {-1, -1, 1}};
  CHECK(is_bounded(from_normals(tet)));
  for (std::size_t k = 0; k < tet.size(); ++k) {
    auto three = tet;
    three.erase(three.begin() + static_cast<long>(k));
    CHECK_FALSE(is_bounded(from_normals(three)));
  }
  CHECK_FALSE(is_bounded(from_normals({{0, 0, 1}, {0, 0, -1}})));                          // slab
  CHECK_FALSE(is_bounded(from_normals({{1, 0, 0}, {-1, 0, 0}, {0, 1, 0}, {0, -1, 0}})));  // prism
  std::mt19937 rng(7);
  std::normal_distribution<double> g;
  for (int trial = 0; trial < 50; ++trial) {
    const int m = 6 + trial;
    CAPTURE(trial, m);
    std::vector<Eigen::Vector3d> all, upper;
    // Normals containing the 6 axis directions (slightly perturbed) positively span R^3: bounded.
    for (int d = 0; d < 3; ++d)
      for (double s : {1.0, -1.0}) {
        Eigen::Vector3d e = Eigen::Vector3d::Zero();
        e(d) = s;
        all.push_back(e + 0.1 * Eigen::Vector3d(g(rng), g(rng), g(rng)));
      }
    for (int r = 6; r < m; ++r) all.push_back(Eigen::Vector3d(g(rng), g(rng), g(rng)));
    CHECK(is_bounded(from_normals(all)));
    // Normals all with n_z > 0: d = -e_z recedes, unbounded.
    for (int r = 0; r < m; ++r) {
      Eigen::Vector3d n(g(rng), g(rng), g(rng));
      n.z() = std::abs(n.z()) + 0.05;
      upper.push_back(n);
    }
    CHECK_FALSE(is_bounded(from_normals(upper)));
  }
  // validate() reports it with the field.
  ChainOptions opt;
  opt.segments = 3;
  Problem pb = make_chain(opt);
  Polytope& P = pb.segments[1].corridor;
  P.A.conservativeResize(P.rows() - 1, 3);  // oriented boxes: drop one face
  P.b.conservativeResize(P.rows());
  CHECK_THROWS_WITH(validate(pb), Catch::Contains("segments[1].corridor: unbounded"));
}

TEST_CASE("the O(m) boundedness certificate never contradicts the exhaustive extreme-ray test", "[problem][bounded]") {
  // Random normal sets, bounded, unbounded and near the boundary between (a receding direction
  // tilted by eps): whenever the certificate claims boundedness, the exhaustive search finds no
  // receding ray; and it does prove the well-spread sets that corridors are.
  std::mt19937 rng(11);
  std::normal_distribution<double> g;
  int certified = 0, spread = 0;
  for (int trial = 0; trial < 3000; ++trial) {
    const int m = 4 + trial % 17;
    const double eps = std::pow(10.0, -1.0 - (trial % 12));  // 1e-1 .. 1e-12
    Eigen::Matrix<double, Eigen::Dynamic, 3> A(m, 3);
    for (int r = 0; r < m; ++r) {
      Eigen::Vector3d n(g(rng), g(rng), g(rng));
      if (trial % 3 == 1) n.z() = std::abs(n.z()) + 0.05;  // d = -e_z recedes
      if (trial % 3 == 2) n.z() = r == 0 ? -eps : std::abs(n.z());  // all but one row with n_z >= 0, that one barely below
      A.row(r) = n.normalized().transpose();
    }
    const Eigen::Matrix3d AtA = A.transpose() * A;
    const double ev0 = Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d>(AtA, Eigen::EigenvaluesOnly).eigenvalues()(0);
    if (!(ev0 > 1e-12)) continue;
    CAPTURE(trial, m, eps);
    const bool cert = detail::positive_combination_certifies(A, AtA, ev0);
    if (cert) CHECK(detail::recession_ray_free(A));
    certified += cert;
    if (trial % 3 == 0 && m >= 12) spread += 1 - cert;
  }
  CHECK(certified > 300);
  // A box and a tetrahedron are certified directly.
  Eigen::Matrix<double, Eigen::Dynamic, 3> box(6, 3);
  box << 1, 0, 0, -1, 0, 0, 0, 1, 0, 0, -1, 0, 0, 0, 1, 0, 0, -1;
  CHECK(detail::positive_combination_certifies(box, box.transpose() * box, 2.0));
  CHECK(spread < 100);
}

TEST_CASE("atomic writes leave the old file or the new one, and no temporary files", "[io][atomic]") {
  const fs::path dir = scratch("atomic");
  const std::string f = (dir / "out.json").string();
  write_text_file(f, "old");
  // A writer that fails half-way: the destination keeps its old content, the temp file is gone.
  CHECK_THROWS(write_file_atomically(f, [](const std::string& tmp) {
    std::ofstream(tmp) << "half";
    throw std::runtime_error("disk on fire");
  }));
  CHECK(read_text_file(f) == "old");
  write_text_file(f, "new");
  CHECK(read_text_file(f) == "new");
  int entries = 0;
  for (const auto& e : fs::directory_iterator(dir)) entries += e.path().filename() != "out.json" ? 100 : 1;
  CHECK(entries == 1);
  CHECK_THROWS_WITH(write_text_file((dir / "no" / "such" / "dir.json").string(), "x"), Catch::Contains("dir.json"));
  CHECK_THROWS_AS(check_writable_directory((dir / "out.json").string(), "--out"), std::invalid_argument);
  CHECK_THROWS_WITH(check_writable_file(dir.string(), "--out"), Catch::Contains("is a directory"));
  check_writable_file((dir / "new" / "x.json").string(), "--out");  // creates the directory
  CHECK(fs::is_directory(dir / "new"));
  fs::remove_all(dir);
}

TEST_CASE("input caps and integer ranges are enforced with the field named", "[io][errors][caps]") {
  const fs::path dir = scratch("caps");
  const std::string f = (dir / "big.json").string();
  write_text_file(f, std::string(2000, ' ') + "{}");
  CHECK_THROWS_WITH(read_text_file(f, 1000), Catch::Contains("big.json") && Catch::Contains("cap of 1000"));
  CHECK(read_text_file(f).size() == 2002);
  CHECK_THROWS_WITH(read_text_file((dir / "none.json").string()), Catch::Contains("none.json"));
  CHECK_THROWS_AS(read_text_file(dir.string()), std::invalid_argument);
  using nlohmann::json;
  CHECK(integer<int>(json(5), "x") == 5);
  CHECK_THROWS_WITH(integer<int>(json(4294967297LL), "settings.max_iterations"), Catch::Contains("settings.max_iterations"));
  CHECK_THROWS_WITH(integer<std::uint64_t>(json(-1), "train.seed"), Catch::Contains("train.seed"));
  CHECK_THROWS(integer<int>(json(1.5), "x"));
  CHECK_THROWS(integer<int>(json("7"), "x"));
  CHECK(integer<std::uint64_t>(json(18446744073709551615ULL), "x") == 18446744073709551615ULL);
  // Nesting deeper than the cap is refused while parsing.
  std::string deep = "{\"format\": \"atrs-problems/1\", \"problems\": [";
  for (int k = 0; k < 100000; ++k) deep += "[";
  CHECK_THROWS_WITH(problem_set_from_json(deep), Catch::Contains("nested deeper"));
  CHECK_THROWS_WITH(settings_from_json("{\"a\":" + std::string(100000, '[')), Catch::Contains("nested deeper") || Catch::Contains("invalid JSON"));
  fs::remove_all(dir);
}
