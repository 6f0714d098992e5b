// The knot QP's interior point (solver/src/knot_qp.hpp) against independent oracles: the closed
// form where one exists, Ipopt on the same QP written densely (tests/support/ipopt_qcqp.hpp)
// otherwise. Optimum, solution, multipliers, and the infeasible and degenerate cases.
#include <catch2/catch.hpp>

#include <pthread.h>
#include <sched.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <functional>
#include <random>
#include <thread>

#include "knot_qp.hpp"
#include "spin_team.hpp"
#include "support/ipopt_qcqp.hpp"

using namespace atrs::detail;
using atrs::testing::Qcqp;
using atrs::testing::QcqpBall;

namespace {

// Pins the calling thread and `other` to two different CPUs of `allowed`; false when it has only
// one (or the platform refuses).
bool pin_apart(const cpu_set_t& allowed, std::thread& other) {
  std::vector<int> cpus;
  for (int c = 0; c < CPU_SETSIZE; ++c)
    if (CPU_ISSET(c, &allowed)) cpus.push_back(c);
  if (cpus.size() < 2) return false;
  cpu_set_t mine, theirs;
  CPU_ZERO(&mine);
  CPU_ZERO(&theirs);
  CPU_SET(cpus[0], &mine);
  CPU_SET(cpus[1], &theirs);
  return pthread_setaffinity_np(pthread_self(), sizeof mine, &mine) == 0 &&
         pthread_setaffinity_np(other.native_handle(), sizeof theirs, &theirs) == 0;
}

// A chain of n knots (interior 1..n-1 free, 9 numbers each): P block tridiagonal SPD, x0 random,
// one group per (segment, sample) with random weights (zero on the fixed end knots).
KnotQp random_chain(int n, int samples, std::mt19937& rng) {
  std::normal_distribution<double> g(0.0, 1.0);
  KnotQp qp;
  qp.n = n;
  qp.P_diag.assign(n + 1, Mat9::Zero());
  qp.P_up.assign(n + 1, Mat9::Zero());
  qp.x0.assign(n + 1, Vec9::Zero());
  for (int j = 1; j < n; ++j) {
    Mat9 R;
    for (int a = 0; a < 81; ++a) R.data()[a] = g(rng);
    qp.P_diag[j] = R * R.transpose() + 9.0 * Mat9::Identity();  // diagonally dominant over the coupling below
    if (j + 1 < n)
      for (int a = 0; a < 81; ++a) qp.P_up[j].data()[a] = 0.3 * g(rng);
    for (int a = 0; a < 9; ++a) qp.x0[j](a) = g(rng);
  }
  for (int i = 0; i < n; ++i)
    for (int k = 0; k < samples; ++k) {
      KnotQpGroup grp;
      grp.segment = i;
      if (i >= 1) grp.wl = Eigen::Vector3d(g(rng), g(rng), g(rng));
      if (i + 1 <= n - 1) grp.wr = Eigen::Vector3d(g(rng), g(rng), g(rng));
      qp.groups.push_back(grp);
    }
  return qp;
}

int dim(const KnotQp& qp) { return 9 * (qp.n - 1); }

// U_g: the 3 x 9(n-1) map from the stacked interior knots to group g's sample value u_g
// (knot j's 3 x 3 column-major vec: entry 3 q + p is derivative p of axis q).
Eigen::MatrixXd group_map(const KnotQp& qp, int g) {
  Eigen::MatrixXd U = Eigen::MatrixXd::Zero(3, dim(qp));
  const KnotQpGroup& grp = qp.groups[g];
  for (int q = 0; q < 3; ++q)
    for (int p = 0; p < 3; ++p) {
      if (grp.segment >= 1) U(q, 9 * (grp.segment - 1) + 3 * q + p) += grp.wl(p);
      if (grp.segment + 1 <= qp.n - 1) U(q, 9 * grp.segment + 3 * q + p) += grp.wr(p);
    }
  return U;
}

Qcqp dense(const KnotQp& qp) {
  const int d = dim(qp);
  Qcqp out;
  out.P = Eigen::MatrixXd::Zero(d, d);
  out.x0.resize(d);
  for (int j = 1; j < qp.n; ++j) {
    out.P.block<9, 9>(9 * (j - 1), 9 * (j - 1)) = qp.P_diag[j];
    if (j + 1 < qp.n) {
      out.P.block<9, 9>(9 * (j - 1), 9 * j) = qp.P_up[j];
      out.P.block<9, 9>(9 * j, 9 * (j - 1)) = qp.P_up[j].transpose();
    }
    out.x0.segment<9>(9 * (j - 1)) = qp.x0[j];
  }
  out.A.resize(static_cast<Eigen::Index>(qp.rows.size()), d);
  out.b.resize(static_cast<Eigen::Index>(qp.rows.size()));
  for (size_t r = 0; r < qp.rows.size(); ++r) {
    out.A.row(static_cast<Eigen::Index>(r)) = qp.rows[r].direction.transpose() * group_map(qp, qp.rows[r].group);
    out.b(static_cast<Eigen::Index>(r)) = qp.rows[r].beta;
  }
  for (const KnotQpCone& c : qp.cones) out.balls.push_back({group_map(qp, c.group), c.fixed, c.radius});
  return out;
}

Eigen::VectorXd stacked(const std::vector<Vec9>& x, int n) {
  Eigen::VectorXd out(9 * (n - 1));
  for (int j = 1; j < n; ++j) out.segment<9>(9 * (j - 1)) = x[j];
  return out;
}

double objective(const Qcqp& d, const Eigen::VectorXd& x) { return 0.5 * (x - d.x0).dot(d.P * (x - d.x0)); }

struct Solved {
  KnotQpInfo info;
  Eigen::VectorXd x;
  KnotQpIterate it;
};

// From x = 0 with the solver's polish tolerance, relative to the objective there (as the
// refinement scales it by the rebuilt trajectory's energy).
Solved solve(const KnotQp& qp, double tol = 1e-9) {
  std::vector<Vec9> x(qp.n + 1, Vec9::Zero());
  KnotQpSettings s;
  s.tolerance = tol;
  s.energy_scale = std::max(1.0, objective(dense(qp), Eigen::VectorXd::Zero(dim(qp))));
  Solved out;
  out.info = solve_knot_qp(qp, s, x, out.it);
  out.x = stacked(x, qp.n);
  return out;
}

// Rows and balls that cut the unconstrained optimum x0 but leave x = 0 strictly feasible.
void add_cutting_constraints(KnotQp& qp, int rows, int balls, std::mt19937& rng) {
  std::normal_distribution<double> g(0.0, 1.0);
  const Qcqp d0 = dense(qp);
  std::uniform_int_distribution<int> pick(0, static_cast<int>(qp.groups.size()) - 1);
  for (int r = 0; r < rows; ++r) {
    KnotQpRow row;
    row.group = pick(rng);
    row.direction = Eigen::Vector3d(g(rng), g(rng), g(rng)).normalized();
    const double at_x0 = row.direction.dot(group_map(qp, row.group) * d0.x0);
    row.beta = std::abs(at_x0) * 0.3 + 0.05;  // x = 0 satisfies it; x0 often does not
    if (at_x0 < 0) row.direction = -row.direction;
    qp.rows.push_back(row);
  }
  for (int c = 0; c < balls; ++c) {
    KnotQpCone cone;
    cone.group = pick(rng);
    cone.fixed = 0.1 * Eigen::Vector3d(g(rng), g(rng), g(rng));
    const double at_x0 = (group_map(qp, cone.group) * d0.x0 + cone.fixed).norm();
    cone.radius = std::max(0.5 * at_x0, cone.fixed.norm() + 0.05);
    qp.cones.push_back(cone);
  }
}

}  // namespace

TEST_CASE("knot QP without constraints returns the unconstrained minimizer x0", "[knot_qp]") {
  std::mt19937 rng(1);
  const KnotQp qp = random_chain(5, 3, rng);
  const Solved s = solve(qp);
  CHECK(s.info.solved());
  CHECK((s.x - dense(qp).x0).norm() == Approx(0.0).margin(1e-12));
}

TEST_CASE("knot QP with one active row equals the closed-form projection in the P metric", "[knot_qp]") {
  std::mt19937 rng(2);
  KnotQp qp = random_chain(6, 2, rng);
  KnotQpRow row;
  row.group = 4;
  row.direction = Eigen::Vector3d(1, -2, 0.5).normalized();
  const Qcqp d = dense(qp);
  const Eigen::RowVectorXd a = row.direction.transpose() * group_map(qp, row.group);
  row.beta = a.dot(d.x0) - 0.7;  // cuts x0: the row is active at the optimum
  qp.rows.push_back(row);
  // min 1/2 (x - x0)' P (x - x0) s.t. a x <= beta, active: x = x0 - P^-1 a' t, t = (a x0 - beta) / (a P^-1 a').
  const Eigen::VectorXd Pia = d.P.ldlt().solve(a.transpose());
  const double t = (a.dot(d.x0) - row.beta) / a.dot(Pia);
  const Eigen::VectorXd x_star = d.x0 - t * Pia;
  const Solved s = solve(qp);
  REQUIRE(s.info.solved());
  CHECK((s.x - x_star).lpNorm<Eigen::Infinity>() == Approx(0.0).margin(1e-7));
  CHECK(s.it.lambda(0) == Approx(t).epsilon(1e-6));
  CHECK(objective(d, s.x) == Approx(0.5 * t * t * a.dot(Pia)).epsilon(1e-8));
}

TEST_CASE("knot QP with rows and balls matches Ipopt: optimum, solution and multipliers", "[knot_qp]") {
  for (const unsigned seed : {3u, 4u, 5u}) {
    std::mt19937 rng(seed);
    KnotQp qp = random_chain(7, 3, rng);
    add_cutting_constraints(qp, 10, 4, rng);
    const Qcqp d = dense(qp);
    const auto ref = atrs::testing::solve_qcqp_with_ipopt(d);
    REQUIRE(ref.ok);
    const Solved s = solve(qp);
    INFO("seed " << seed << ", " << s.info.iterations << " interior-point iterations, status "
                  << static_cast<int>(s.info.status) << ", gap " << s.info.gap << ", primal " << s.info.primal_residual
                  << ", dual " << s.info.dual_residual);
    REQUIRE(s.info.solved());
    CHECK(objective(d, s.x) == Approx(ref.objective).epsilon(1e-7));
    // The solution and multipliers to what a 1e-9 relative gap leaves (an interior point's iterate
    // converges like the square root of the gap in the weakly active directions).
    CHECK((s.x - ref.x).lpNorm<Eigen::Infinity>() == Approx(0.0).margin(1e-4));
    // Feasible to the tolerance.
    CHECK((d.A * s.x - d.b).maxCoeff() <= 1e-7);
    for (const QcqpBall& b : d.balls) CHECK((b.U * s.x + b.f).norm() <= b.radius + 1e-7);
    // Multipliers: rows directly; a ball's cone multiplier y = 2 mu (U x + f), its z0 = ||y||.
    for (Eigen::Index r = 0; r < d.A.rows(); ++r)
      CHECK(s.it.lambda(r) == Approx(ref.row_multipliers(r)).epsilon(1e-3).margin(1e-4));
    for (size_t c = 0; c < d.balls.size(); ++c) {
      const Eigen::Vector3d y_ref = 2.0 * ref.ball_multipliers(static_cast<Eigen::Index>(c)) *
                                    (d.balls[c].U * ref.x + d.balls[c].f);
      CHECK((s.it.cone_z[c].tail<3>() - y_ref).norm() <= 1e-3 * y_ref.norm() + 1e-4);
      CHECK(s.it.cone_z[c](0) >= s.it.cone_z[c].tail<3>().norm() - 1e-12);  // in the dual cone
    }
    // Strong duality: the QP's optimum equals the Lagrangian at the multipliers (the quantity
    // the certificate uses), g(lambda) = min_x L(x, lambda), at the returned solution.
    Eigen::VectorXd grad = d.P * (s.x - d.x0) + d.A.transpose() * s.it.lambda.head(d.A.rows());
    for (size_t c = 0; c < d.balls.size(); ++c) grad += d.balls[c].U.transpose() * s.it.cone_z[c].tail<3>();
    CHECK(grad.lpNorm<Eigen::Infinity>() <= 1e-7);
  }
}

TEST_CASE("knot QP: a duplicated row (degenerate multipliers) gives the single row's optimum", "[knot_qp]") {
  std::mt19937 rng(6);
  KnotQp qp = random_chain(5, 2, rng);
  add_cutting_constraints(qp, 4, 1, rng);
  const Solved single = solve(qp);
  REQUIRE(single.info.solved());
  KnotQp twice = qp;
  for (const KnotQpRow& r : qp.rows) twice.rows.push_back(r);
  const Solved dup = solve(twice);
  REQUIRE(dup.info.solved());
  const Qcqp d = dense(qp);
  CHECK(objective(d, dup.x) == Approx(objective(d, single.x)).epsilon(1e-8));
  CHECK((dup.x - single.x).lpNorm<Eigen::Infinity>() == Approx(0.0).margin(1e-4));
  // Only the sum of a duplicated pair's multipliers is determined.
  const auto m = static_cast<Eigen::Index>(qp.rows.size());
  for (Eigen::Index r = 0; r < m; ++r)
    CHECK(dup.it.lambda(r) + dup.it.lambda(r + m) == Approx(single.it.lambda(r)).epsilon(1e-3).margin(1e-4));
}

namespace {

// The Farkas certificate of knot_qp.hpp, recomputed densely from the returned multipliers:
// q = A' lambda + sum_c U_c' z_v and c = -(beta' lambda + sum_c (radius z_0 - f' z_v)); every
// feasible x has ||x||_1 >= c / ||q||_inf. Returns that radius (0 unless c > 0).
double farkas_radius(const KnotQp& qp, const KnotQpIterate& it) {
  const Qcqp d = dense(qp);
  Eigen::VectorXd q = d.A.transpose() * it.lambda;
  double c = -d.b.dot(it.lambda);
  for (size_t k = 0; k < qp.cones.size(); ++k) {
    const Eigen::Vector4d& z = it.cone_z[k];
    q += d.balls[k].U.transpose() * z.tail<3>();
    c -= qp.cones[k].radius * z(0) - qp.cones[k].fixed.dot(z.tail<3>());
  }
  return c > 0 ? c / q.lpNorm<Eigen::Infinity>() : 0.0;
}

double x0_norm1(const KnotQp& qp) {
  double v = 0;
  for (int j = 1; j < qp.n; ++j) v += qp.x0[j].lpNorm<1>();
  return v;
}

// Row d'u <= -1 and its mirror d'u >= 1 on one group: no x satisfies both. Solved from x = 0
// with at most 60 iterations and the given Farkas radius (0: no test).
struct Contradictory {
  KnotQp qp;
  KnotQpSettings settings;
  std::vector<Vec9> x;
  KnotQpIterate it;
  KnotQpInfo info;
};
Contradictory solve_contradictory(double infeasible_radius) {
  std::mt19937 rng(7);
  Contradictory c;
  c.qp = random_chain(4, 2, rng);
  KnotQpRow a;
  a.group = 2;
  a.direction = Eigen::Vector3d(0, 1, 0);
  a.beta = -1.0;
  KnotQpRow b = a;
  b.direction = -a.direction;
  c.qp.rows = {a, b};
  c.settings.max_iterations = 60;
  c.settings.infeasible_radius = infeasible_radius;
  c.x.assign(c.qp.n + 1, Vec9::Zero());
  c.info = solve_knot_qp(c.qp, c.settings, c.x, c.it);
  return c;
}

}  // namespace

TEST_CASE("knot QP: contradictory rows are certified infeasible by a dense Farkas check", "[knot_qp]") {
  const Contradictory c = solve_contradictory(KnotQpSettings{}.infeasible_radius);
  CHECK(c.info.status == KnotQpStatus::infeasible);
  CHECK(c.info.iterations < 30);  // long before the cap
  CHECK(c.info.primal_residual > 0.1);  // it cannot close the gap between the two rows
  REQUIRE(c.it.lambda.size() == 2);
  CHECK(c.it.lambda.allFinite());
  CHECK(c.it.lambda.minCoeff() >= 0.0);
  CHECK(farkas_radius(c.qp, c.it) > c.settings.infeasible_radius * (1.0 + x0_norm1(c.qp)));
  for (int j = 1; j < c.qp.n; ++j) CHECK(c.x[j].allFinite());
}

TEST_CASE("knot QP: without the Farkas test contradictory rows run to the cap, multipliers finite", "[knot_qp]") {
  const Contradictory c = solve_contradictory(0.0);
  CHECK_FALSE(c.info.solved());
  CHECK(c.info.status != KnotQpStatus::infeasible);
  CHECK(c.info.iterations > solve_contradictory(KnotQpSettings{}.infeasible_radius).info.iterations);  // beyond the test's stop
  CHECK(c.it.lambda.allFinite());
  CHECK(c.it.lambda.minCoeff() >= 0.0);
}

TEST_CASE("knot QP: a row outside a ball is certified infeasible and a row just inside it solves as Ipopt does", "[knot_qp]") {
  for (const double offset : {1.05, 0.95}) {
    std::mt19937 rng(11);
    KnotQp qp = random_chain(5, 2, rng);
    KnotQpCone ball;  // ||u_g|| <= 1 on group 3
    ball.group = 3;
    ball.radius = 1.0;
    KnotQpRow row;  // d'u_g >= offset
    row.group = 3;
    row.direction = Eigen::Vector3d(1, 2, 2).normalized() * -1.0;
    row.beta = -offset;
    qp.cones = {ball};
    qp.rows = {row};
    const Solved r = solve(qp);
    CAPTURE(offset);
    if (offset > 1) {
      CHECK(r.info.status == KnotQpStatus::infeasible);
      CHECK(farkas_radius(qp, r.it) > KnotQpSettings{}.infeasible_radius * (1.0 + x0_norm1(qp)));
    } else {
      REQUIRE(r.info.solved());
      const auto ref = atrs::testing::solve_qcqp_with_ipopt(dense(qp));
      REQUIRE(ref.ok);
      CHECK(objective(dense(qp), r.x) == Approx(ref.objective).epsilon(1e-6));
    }
  }
}

TEST_CASE("knot QP: a large QP gives the same iterate bit for bit whatever the loops' partition", "[knot_qp]") {
  // 100 knots x 25 samples = 2500 groups: above the size from which the loops go to parallel_for.
  // The partition here runs the chunks in reverse order; any partition must give the serial sums.
  std::mt19937 rng(9);
  KnotQp qp = random_chain(100, 25, rng);
  add_cutting_constraints(qp, 400, 150, rng);
  KnotQpSettings serial;
  serial.energy_scale = std::max(1.0, objective(dense(qp), Eigen::VectorXd::Zero(dim(qp))));
  KnotQpSettings chunked = serial;
  int calls = 0;
  chunked.parallel_for = [&calls](int n, const std::function<void(int, int)>& body) {
    ++calls;
    const int chunk = std::max(1, n / 7);
    for (int b = (n - 1) / chunk * chunk; b >= 0; b -= chunk) body(b, std::min(n, b + chunk));
  };
  std::vector<Vec9> xa(qp.n + 1, Vec9::Zero()), xb = xa;
  KnotQpIterate ia, ib;
  const KnotQpInfo a = solve_knot_qp(qp, serial, xa, ia), b = solve_knot_qp(qp, chunked, xb, ib);
  REQUIRE(a.solved());
  CHECK(calls > 0);
  CHECK(b.iterations == a.iterations);
  for (int j = 1; j < qp.n; ++j) CHECK((xb[j] - xa[j]).lpNorm<Eigen::Infinity>() == 0.0);
  CHECK((ib.lambda - ia.lambda).lpNorm<Eigen::Infinity>() == 0.0);
  for (size_t c = 0; c < ia.cone_z.size(); ++c) CHECK((ib.cone_z[c] - ia.cone_z[c]).lpNorm<Eigen::Infinity>() == 0.0);
}

TEST_CASE("knot QP on a spinning team with a real helper thread equals the serial solve bit for bit", "[knot_qp]") {
  // Two chains solved with a real helper: one above knot_qp_twisted's size (as the long bundled
  // sets are: the factorization runs from both ends, its halves at once), one between
  // knot_qp_parallel's and that (as the medium sets: one-sided factorization, shared loops).
  // The loops are shared in trials 0 and 1 always, split at 30 % / 70 % (SpinTeam::run), in
  // trial 2 as the solver shares them (parallel_for: timed, adaptive). Whatever the split and
  // the helper's timing, the iterate must be the serial one.
  std::mt19937 rng(21);
  for (const bool twisted : {true, false}) {
    KnotQp qp = twisted ? random_chain(40, 10, rng) : random_chain(14, 10, rng);
    add_cutting_constraints(qp, twisted ? 600 : 200, twisted ? 60 : 20, rng);
    CAPTURE(twisted, qp.groups.size());
    REQUIRE(knot_qp_parallel(qp));
    REQUIRE(knot_qp_twisted(qp) == twisted);
    KnotQpSettings serial;
    serial.energy_scale = std::max(1.0, objective(dense(qp), Eigen::VectorXd::Zero(dim(qp))));
    std::vector<Vec9> xa(qp.n + 1, Vec9::Zero());
    KnotQpIterate ia;
    const KnotQpInfo a = solve_knot_qp(qp, serial, xa, ia);
    REQUIRE(a.solved());
    const auto caller = std::this_thread::get_id();
    cpu_set_t caller_cpus;  // restored at the end (pin_apart pins the caller)
    const bool have_cpus = sched_getaffinity(0, sizeof caller_cpus, &caller_cpus) == 0;
    int helped = 0;  // forced trials in which the helper took part (timing: either will do)
    int pinned = 0;   // trials in which caller and helper had a core each
    for (int trial = 0; trial < 3; ++trial) {
      SpinTeam team;
      std::atomic<int> helper_chunks{0};
      std::atomic<bool> started{false};
      KnotQpSettings shared = serial;
      shared.parallel_for = [&](int n, const std::function<void(int, int)>& body) {
        const auto counted = [&](int b, int e) {
          if (std::this_thread::get_id() != caller) ++helper_chunks;
          body(b, e);
        };
        if (trial == 2) {
          team.parallel_for(n, 2, counted);
          return;
        }
        const int split = std::clamp(n * (trial == 0 ? 3 : 7) / 10, 0, n);
        auto half = [&](int k) { k == 0 ? counted(0, split) : counted(split, n); };
        team.run(2, half);
      };
      std::thread helper([&] {
        started = true;
        team.serve();
      });
      while (!started) std::this_thread::yield();
      // A new thread may start on the caller's core and stay there for milliseconds, longer than
      // this solve: where the machine has another core, the caller and the helper get one each.
      const bool separate = have_cpus && pin_apart(caller_cpus, helper);
      std::vector<Vec9> xb(qp.n + 1, Vec9::Zero());
      KnotQpIterate ib;
      const KnotQpInfo b = solve_knot_qp(qp, shared, xb, ib);
      team.stop();
      helper.join();
      CAPTURE(trial, helper_chunks.load());
      CHECK(b.iterations == a.iterations);
      for (int j = 1; j < qp.n; ++j) CHECK((xb[j] - xa[j]).lpNorm<Eigen::Infinity>() == 0.0);
      CHECK((ib.lambda - ia.lambda).lpNorm<Eigen::Infinity>() == 0.0);
      for (size_t c = 0; c < ia.cone_z.size(); ++c)
        CHECK((ib.cone_z[c] - ia.cone_z[c]).lpNorm<Eigen::Infinity>() == 0.0);
      if (trial < 2 && separate) helped += helper_chunks > 0;
      pinned += separate;
    }
    if (have_cpus) pthread_setaffinity_np(pthread_self(), sizeof caller_cpus, &caller_cpus);
    if (pinned == 3) CHECK(helped > 0);
    else WARN("one CPU: the helper's share of the work is not checked");
  }
}

TEST_CASE("spinning team: every index once per job, with the helper running, late, or never started", "[knot_qp]") {
  for (const int helper_mode : {0, 1, 2}) {  // 0: none, 1: running from the start, 2: starts mid-way
    SpinTeam team;
    std::vector<int> visits(5000, 0);
    std::thread helper;
    if (helper_mode == 1) helper = std::thread([&team] { team.serve(); });
    long expected = 0;
    for (int job = 0; job < 400; ++job) {
      if (helper_mode == 2 && job == 200) helper = std::thread([&team] { team.serve(); });
      const int count = 1 + (job * 37) % 5000;
      team.parallel_for(count, 2, [&](int b, int e) {
        for (int i = b; i < e; ++i) ++visits[static_cast<size_t>(i)];
      });
      expected += count;
    }
    team.stop();
    if (helper.joinable()) helper.join();
    long total = 0;
    std::vector<int> want(5000, 0);
    for (int job = 0; job < 400; ++job)
      for (int i = 0; i < 1 + (job * 37) % 5000; ++i) ++want[static_cast<size_t>(i)];
    for (int v : visits) total += v;
    CAPTURE(helper_mode);
    CHECK(total == expected);
    CHECK(visits == want);
  }
}

TEST_CASE("block-tridiagonal solver and its twisted factorization equal a dense solve", "[knot_qp]") {
  std::mt19937 rng(8);
  const KnotQp qp = random_chain(9, 1, rng);
  BlockTridiagonal<9> bt(qp.n);
  for (int j = 1; j < qp.n; ++j) bt.D[j] = qp.P_diag[j], bt.E[j] = qp.P_up[j];
  REQUIRE(bt.factor());
  std::vector<Vec9> b(qp.n + 1, Vec9::Zero());
  for (int j = 1; j < qp.n; ++j) b[j] = qp.x0[j];
  const Eigen::VectorXd ref = dense(qp).P.ldlt().solve(stacked(b, qp.n));
  bt.solve(b);
  CHECK((stacked(b, qp.n) - ref).lpNorm<Eigen::Infinity>() == Approx(0.0).margin(1e-10));
  // The twisted factorization, meeting at every unknown (the ends included), halves in either order.
  auto serial = [](const auto& top, const auto& bottom) { top(), bottom(); };
  auto reversed = [](const auto& top, const auto& bottom) { bottom(), top(); };
  for (int m = 1; m < qp.n; ++m) {
    CAPTURE(m);
    BlockTridiagonal<9> tw(qp.n);
    for (int j = 1; j < qp.n; ++j) tw.D[j] = qp.P_diag[j], tw.E[j] = qp.P_up[j];
    const bool factored = m % 2 ? tw.factor_twisted(m, serial) : tw.factor_twisted(m, reversed);
    REQUIRE(factored);
    std::vector<Vec9> c(qp.n + 1, Vec9::Zero());
    for (int j = 1; j < qp.n; ++j) c[j] = qp.x0[j];
    if (m % 2) tw.solve_twisted(c, reversed);
    else tw.solve_twisted(c, serial);
    CHECK((stacked(c, qp.n) - ref).lpNorm<Eigen::Infinity>() == Approx(0.0).margin(1e-10));
  }
  // Not positive definite: refused from either half.
  BlockTridiagonal<9> bad(qp.n);
  for (int j = 1; j < qp.n; ++j) bad.D[j] = qp.P_diag[j], bad.E[j] = qp.P_up[j];
  bad.D[qp.n - 1] = -Mat9::Identity();
  CHECK_FALSE(bad.factor_twisted(2, serial));
  bad.D[qp.n - 1] = qp.P_diag[qp.n - 1];
  bad.D[1] = -Mat9::Identity();
  CHECK_FALSE(bad.factor_twisted(qp.n - 2, serial));
}
