// JSON round trips and error messages that name the bad field.
#include <catch2/catch.hpp>

#include <nlohmann/json.hpp>

#include "atrs/solver/json_io.hpp"
#include "support/synthetic.hpp"

using namespace atrs;
using namespace atrs::testing;

TEST_CASE("trajectory JSON round trip is exact", "[io]") {
  ChainOptions opt;
  opt.segments = 5;
  CadmmSolver solver;
  solver.setup(make_chain(opt));
  solver.step(100);
  const Trajectory a = solver.trajectory();
  const Trajectory b = trajectory_from_json(trajectory_to_json(a));
  REQUIRE(b.num_segments() == a.num_segments());
  for (int i = 0; i < a.num_segments(); ++i) {
    CHECK(b.pieces()[i].duration == a.pieces()[i].duration);
    CHECK(b.pieces()[i].coeffs == a.pieces()[i].coeffs);
  }
  CHECK(b.energy() == a.energy());
  CHECK(nlohmann::json::parse(trajectory_to_json(a))["energy"].get<double>() == Approx(a.energy()));
}

TEST_CASE("problem set JSON round trip keeps every field and meta", "[io]") {
  ChainOptions opt;
  opt.segments = 3;
  Problem pb = make_chain(opt);
  pb.meta = R"({"length_class":"short","map":{"kind":"synthetic","seed":1}})";
  pb.start.v = Vec3(0.1, 0.2, 0.3);
  const std::vector<Problem> back = problem_set_from_json(problem_set_to_json({pb, pb}));
  REQUIRE(back.size() == 2);
  const Problem& q = back[1];
  CHECK(q.start.v == pb.start.v);
  CHECK(q.knots == pb.knots);
  CHECK(q.segments[2].duration == pb.segments[2].duration);
  CHECK(q.segments[1].corridor.A == pb.segments[1].corridor.A);
  CHECK(q.segments[1].corridor.b == pb.segments[1].corridor.b);
  CHECK(q.limits.a_max == pb.limits.a_max);
  CHECK(nlohmann::json::parse(q.meta) == nlohmann::json::parse(pb.meta));
}

TEST_CASE("bad problem JSON names the field", "[io][errors]") {
  ChainOptions opt;
  opt.segments = 3;
  const std::string good = problem_set_to_json({make_chain(opt)});
  auto broken = [&](auto mutate) {
    nlohmann::json j = nlohmann::json::parse(good);
    mutate(j);
    return j.dump();
  };
  CHECK_THROWS_WITH(problem_set_from_json("{not json"), Catch::Contains("invalid JSON"));
  CHECK_THROWS_WITH(problem_set_from_json(broken([](auto& j) { j["format"] = "x"; })), Catch::Contains("format"));
  CHECK_THROWS_WITH(problem_set_from_json(broken([](auto& j) { j["problems"][0]["segments"][1]["duration"] = -2; })),
                    Catch::Contains("problems[0].segments[1].duration"));
  CHECK_THROWS_WITH(problem_set_from_json(broken([](auto& j) { j["problems"][0]["segments"][2].erase("corridor"); })),
                    Catch::Contains("problems[0].segments[2].corridor"));
  CHECK_THROWS_WITH(problem_set_from_json(broken([](auto& j) { j["problems"][0]["start"]["p"] = {1, 2}; })),
                    Catch::Contains("problems[0].start.p"));
  CHECK_THROWS_WITH(problem_set_from_json(broken([](auto& j) { j["problems"][0]["limits"]["v_max"] = "fast"; })),
                    Catch::Contains("problems[0].limits.v_max"));
  CHECK_THROWS_WITH(problem_set_from_json(broken([](auto& j) { j["problems"][0]["segments"][0]["corridor"][0] = {1, 0}; })),
                    Catch::Contains("problems[0].segments[0].corridor[0]"));
  // An empty set is bad input too (plan, evaluate and train would have nothing to do).
  CHECK_THROWS_WITH(problem_set_from_json(broken([](auto& j) { j["problems"] = nlohmann::json::array(); })),
                    Catch::Contains("problems: the set is empty"));
}

TEST_CASE("solver settings JSON: defaults, round trip, unknown and bad fields", "[io]") {
  CadmmSettings s;
  s.rho.corridor = 12.5;
  s.max_iterations = 777;
  s.adaptive_rho = true;
  const CadmmSettings back = settings_from_json(settings_to_json(s));
  CHECK(back.rho.corridor == 12.5);
  CHECK(back.max_iterations == 777);
  CHECK(back.adaptive_rho);
  CHECK(back.stop.gap_rel == s.stop.gap_rel);
  CHECK(back.margin.corridor == s.margin.corridor);
  // Fields of the old stopping test are refused with what replaced them.
  CHECK_THROWS_WITH(settings_from_json(R"({"eps_abs": 1e-3})"), Catch::Contains("adaptive_rho_primal_scale"));
  CHECK_THROWS_WITH(settings_from_json(R"({"feasibility": {"velocity": 0.05}})"), Catch::Contains("velocity_rel"));
  CHECK(settings_from_json("{}").max_iterations == CadmmSettings{}.max_iterations);
  // Anderson acceleration was removed: recorded off it still loads, on it is refused by name.
  CHECK(settings_to_json(settings_from_json(R"({"anderson_memory": 0, "anderson_safeguard": 1.0})")) ==
        settings_to_json(CadmmSettings{}));
  CHECK_THROWS_WITH(settings_from_json(R"({"anderson_memory": 5})"), Catch::Contains("settings.anderson_memory: removed"));
  // Every ball family's keys are read and written (kBallFamilies).
  CadmmSettings fam;
  fam.rho.acceleration = 0.25;
  fam.margin.velocity = 0.125;
  fam.feasibility.acceleration_rel = 0.0625;
  const CadmmSettings fam_back = settings_from_json(settings_to_json(fam));
  CHECK(fam_back.rho.acceleration == 0.25);
  CHECK(fam_back.margin.velocity == 0.125);
  CHECK(fam_back.feasibility.acceleration_rel == 0.0625);
  CHECK_THROWS_WITH(settings_from_json(R"({"margin": {"acceleration": 0.7}})"), Catch::Contains("settings.margin.acceleration"));
  CHECK_THROWS_WITH(settings_from_json(R"({"rho": {"corrdior": 1}})"), Catch::Contains("settings.rho.corrdior"));
  CHECK_THROWS_WITH(settings_from_json(R"({"max_iterations": 0})"), Catch::Contains("settings.max_iterations"));
  CHECK_THROWS_WITH(settings_from_json(R"({"max_iterations": 1.5})"), Catch::Contains("settings.max_iterations"));
}

TEST_CASE("configs/solver.json holds exactly the built-in defaults", "[io]") {
  const CadmmSettings file = load_settings(ATRS_SOURCE_DIR "/configs/solver.json");
  CHECK(settings_to_json(file) == settings_to_json(CadmmSettings{}));
}

TEST_CASE("configs/solver_tight.json holds exactly the tight-duration preset", "[io]") {
  const CadmmSettings file = load_settings(ATRS_SOURCE_DIR "/configs/solver_tight.json");
  const CadmmSettings preset = CadmmSettings::tight_durations();
  CHECK(settings_to_json(file) == settings_to_json(preset));
  CHECK(settings_to_json(preset) != settings_to_json(CadmmSettings{}));
  CHECK_NOTHROW(preset.validate());
  // Only the adaptive-rho rule and the initial penalties differ from the defaults: the stopping
  // test (and so the accuracy of a "solved" result) is the same.
  CHECK(preset.stop.gap_rel == CadmmSettings{}.stop.gap_rel);
  CHECK(preset.stop.gap_abs == CadmmSettings{}.stop.gap_abs);
  CHECK(preset.check_interval == CadmmSettings{}.check_interval);
  CHECK(preset.feasibility.corridor == CadmmSettings{}.feasibility.corridor);
  CHECK(preset.margin.corridor == CadmmSettings{}.margin.corridor);
  CHECK(preset.max_iterations == CadmmSettings{}.max_iterations);
}
