// Peer benchmark: the same sampled problem solved by CadmmSolver, by Ipopt and (through
// scripts/bench_peers.py) by cvxopt's cone QP solver, on whole problem sets.
//
//   atrs_bench_peers OUT_DIR SET.json... [--limit L] [--repeats R] [--ipopt-repeats R]
//     For the first L instances of each set (default 10):
//       ATRS:  solve_problem with CadmmSettings{} (polished, certified stop) on 1 thread; best of
//              R wall times (default 3), setup included.
//       Ipopt: solve_with_ipopt(problem, K, 1e-8) (tests/support/ipopt_reference.hpp); best of
//              --ipopt-repeats wall times (default 1: a solve takes 0.1-10 s, and the run-to-run
//              noise is far below the gap to ATRS), NLP construction included.
//       cvxopt: the same sampled problem written as a cone QP to OUT_DIR/SET_INDEX.json (below);
//              scripts/bench_peers.py solves it and merges its results with this bench's.
//     Per instance one row of OUT_DIR/atrs_ipopt.csv; per set one markdown row on stdout: N median,
//     the median ms of each solver and Ipopt's largest relative energy difference to ATRS.
//   scripts/bench_peers.sh runs both steps (docs/BENCHMARKS.md, "Peers"), with OpenBLAS (used by
//   Ipopt's MUMPS and by cvxopt) on one thread like the solver.
//
// The cone QP (cvxopt.solvers.coneqp's form):
//   min 1/2 x'Px + q'x   s.t.  G x + s = h,  s in R^l_+ x Q^4 x ... x Q^4,   A x = b
// over the 18 N normalized coefficients of the Ipopt reference (same variables, same origin
// shift, same rows): x[18 i + 6 d + k] = cbar_{i,d,k}, p_i(t) = o_i + sum_k cbar_k (t / T_i)^k with
// o_i the midpoint of segment i's knots. The jerk energy is exactly 1/2 x'Px with
// P = 2 blockdiag(G_jerk / T_i^5) and q = 0 (the origin shift does not reach the jerk), so the
// objective's constant is 0 and cvxopt's primal objective is directly comparable with ATRS's
// energy. A x = b holds p, v, a at start and goal and their continuity at the interior knots;
// the l linear rows are the normalized corridor faces at every sample t_k = T_i k / (K - 1); each
// Q^4 cone is (lim, v(t_k)) or (lim, a(t_k)), written as h - G x = (lim, B c_x, B c_y, B c_z).
// As in the Ipopt reference the balls at the first sample of segments i > 0 are left out: by
// continuity they are the cones at the last sample of segment i - 1. Matrices are sparse
// triplets {"size": [rows, cols], "i": [...], "j": [...], "v": [...]} (0-based).
//
// The bundled sets are data/problems/{perlin_0.2,forest,maze}_{short,medium,long}.json.
#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <stdexcept>
#include <string>
#include <vector>

#include "atrs/solver/cadmm.hpp"
#include "atrs/solver/json_io.hpp"
#include "support/ipopt_reference.hpp"

using namespace atrs;
using json = nlohmann::json;
using Clock = std::chrono::steady_clock;

namespace {

constexpr int kC = 6;            // coefficients per axis
constexpr int kVarsPerSeg = 18;  // 3 axes x 6
constexpr double kIpoptTol = 1e-8;

int var(int seg, int axis, int k) { return kVarsPerSeg * seg + kC * axis + k; }

/// d^r/dtau^r of [1, tau, ..., tau^5].
std::array<double, kC> basis(double tau, int r) {
  std::array<double, kC> phi{};
  for (int k = r; k < kC; ++k) {
    double f = 1.0;
    for (int j = 0; j < r; ++j) f *= static_cast<double>(k - j);
    phi[k] = f * std::pow(tau, k - r);
  }
  return phi;
}

/// Sparse matrix as 0-based triplets.
struct Triplets {
  int rows = 0, cols = 0;
  std::vector<int> i, j;
  std::vector<double> v;
  void add(int r, int c, double x) {
    if (x == 0.0) return;
    i.push_back(r);
    j.push_back(c);
    v.push_back(x);
  }
  json to_json() const { return {{"size", {rows, cols}}, {"i", i}, {"j", j}, {"v", v}}; }
};

/// The sampled problem as a cone QP in cvxopt's form (header comment).
json cone_qp(const Problem& pb, int K) {
  const int N = pb.num_segments(), n = kVarsPerSeg * N;
  std::vector<Eigen::Vector3d> origin;
  for (int i = 0; i < N; ++i) origin.push_back(0.5 * (pb.knots[i] + pb.knots[i + 1]));

  // P = 2 blockdiag(G_jerk / T^5), G_jerk,kl = int_0^1 (tau^k)''' (tau^l)''' dtau.
  Triplets P;
  P.rows = P.cols = n;
  for (int i = 0; i < N; ++i) {
    const double s = 2.0 / std::pow(pb.segments[i].duration, 5);
    for (int d = 0; d < 3; ++d)
      for (int k = 3; k < kC; ++k)
        for (int l = 3; l < kC; ++l) {
          const double g = k * (k - 1) * (k - 2) * l * (l - 1) * (l - 2) / static_cast<double>(k + l - 5);
          P.add(var(i, d, k), var(i, d, l), s * g);
        }
  }

  // Equalities: derivative r (physical time) of segment seg at tau, axis d, times sign.
  Triplets A;
  A.cols = n;
  std::vector<double> b;
  auto add_derivative = [&](int row, int seg, int d, double tau, int r, double sign) {
    const std::array<double, kC> phi = basis(tau, r);
    const double scale = sign / std::pow(pb.segments[seg].duration, r);
    for (int k = 0; k < kC; ++k) A.add(row, var(seg, d, k), scale * phi[k]);
  };
  const State* ends[2] = {&pb.start, &pb.goal};
  for (int e = 0; e < 2; ++e) {
    const int seg = e == 0 ? 0 : N - 1;
    const double tau = e == 0 ? 0.0 : 1.0;
    for (int r = 0; r < 3; ++r)
      for (int d = 0; d < 3; ++d) {
        const Eigen::Vector3d& target = r == 0 ? ends[e]->p : r == 1 ? ends[e]->v : ends[e]->a;
        add_derivative(A.rows, seg, d, tau, r, 1.0);
        b.push_back(target(d) - (r == 0 ? origin[seg](d) : 0.0));
        ++A.rows;
      }
  }
  for (int i = 0; i + 1 < N; ++i)
    for (int r = 0; r < 3; ++r)
      for (int d = 0; d < 3; ++d) {
        // q_i(1) + o_i = q_{i+1}(0) + o_{i+1} (derivatives: o drops out).
        add_derivative(A.rows, i, d, 1.0, r, 1.0);
        add_derivative(A.rows, i + 1, d, 0.0, r, -1.0);
        b.push_back(r == 0 ? origin[i + 1](d) - origin[i](d) : 0.0);
        ++A.rows;
      }

  // Inequalities: the l corridor rows first, then the Q^4 cones (cvxopt's order).
  Triplets G;
  G.cols = n;
  std::vector<double> h;
  for (int i = 0; i < N; ++i) {
    const Polytope& c = pb.segments[i].corridor;
    for (int s = 0; s < K; ++s) {
      const std::array<double, kC> phi = basis(static_cast<double>(s) / (K - 1), 0);
      for (int r = 0; r < c.rows(); ++r) {
        const Eigen::Vector3d a = c.A.row(r).transpose();
        const double norm = a.norm();  // > 0: validate() rejects zero normals
        for (int d = 0; d < 3; ++d)
          for (int k = 0; k < kC; ++k) G.add(G.rows, var(i, d, k), a(d) / norm * phi[k]);
        h.push_back((c.b(r) - a.dot(origin[i])) / norm);
        ++G.rows;
      }
    }
  }
  const int linear_rows = G.rows;
  int cones = 0;
  for (int i = 0; i < N; ++i) {
    const double T = pb.segments[i].duration;
    for (int s = 0; s < K; ++s) {
      if (i > 0 && s == 0) continue;  // the last sample of segment i-1 (header comment)
      const double tau = static_cast<double>(s) / (K - 1);
      for (int r = 1; r <= 2; ++r) {
        const std::array<double, kC> phi = basis(tau, r);
        const double scale = 1.0 / std::pow(T, r);
        h.push_back(r == 1 ? pb.limits.v_max : pb.limits.a_max);  // cone head: G row is zero
        ++G.rows;
        for (int d = 0; d < 3; ++d) {
          for (int k = 0; k < kC; ++k) G.add(G.rows, var(i, d, k), -scale * phi[k]);
          h.push_back(0.0);
          ++G.rows;
        }
        ++cones;
      }
    }
  }
  return {{"format", "atrs-coneqp/1"},
          {"n", n},
          {"P", P.to_json()},
          {"q", std::vector<double>(static_cast<size_t>(n), 0.0)},
          {"G", G.to_json()},
          {"h", h},
          {"dims", {{"l", linear_rows}, {"q", std::vector<int>(static_cast<size_t>(cones), 4)}, {"s", json::array()}}},
          {"A", A.to_json()},
          {"b", b},
          {"objective_constant", 0.0}};
}

double median(std::vector<double> v) {
  if (v.empty()) return NAN;
  std::sort(v.begin(), v.end());
  const size_t m = v.size() / 2;
  return v.size() % 2 ? v[m] : 0.5 * (v[m - 1] + v[m]);
}

double seconds_since(Clock::time_point t0) {
  return std::chrono::duration<double>(Clock::now() - t0).count();
}

int run(const std::string& out_dir, const std::vector<std::string>& sets, int limit, int repeats,
        int ipopt_repeats) {
  std::filesystem::create_directories(out_dir);
  std::ofstream csv(out_dir + "/atrs_ipopt.csv");
  if (!csv) throw std::runtime_error("cannot write " + out_dir + "/atrs_ipopt.csv");
  csv << "set,index,segments,atrs_status,atrs_success,atrs_refined,atrs_iterations,atrs_ms,atrs_energy,"
         "atrs_lower_bound,ipopt_status,ipopt_ok,ipopt_iterations,ipopt_ms,ipopt_energy\n";
  csv.precision(17);
  CadmmSettings st;  // the defaults: polished, certified
  st.num_threads = 1;
  const int K = st.samples_per_segment;
  std::printf("| set | instances | N median | ATRS ms | Ipopt ms | Ipopt/ATRS | max |dJ|/J Ipopt | ATRS solved |\n"
              "|---|---|---|---|---|---|---|---|\n");
  for (const std::string& path : sets) {
    const std::string name = std::filesystem::path(path).stem().string();
    const std::vector<Problem> set = load_problem_set(path);
    const int n = limit > 0 ? std::min<int>(limit, static_cast<int>(set.size())) : static_cast<int>(set.size());
    std::vector<double> Ns, atrs_ms, ipopt_ms;
    double worst = 0.0;
    int solved = 0;
    for (int k = 0; k < n; ++k) {
      const Problem& pb = set[k];
      CadmmResult r;
      double t_atrs = INFINITY;
      for (int rep = 0; rep < repeats; ++rep) {
        const auto t0 = Clock::now();
        r = solve_problem(pb, st);
        t_atrs = std::min(t_atrs, seconds_since(t0));
      }
      testing::IpoptReferenceResult ip;
      double t_ipopt = INFINITY;
      for (int rep = 0; rep < ipopt_repeats; ++rep) {
        const auto t0 = Clock::now();
        ip = testing::solve_with_ipopt(pb, K, kIpoptTol);
        t_ipopt = std::min(t_ipopt, seconds_since(t0));
      }
      std::ofstream(out_dir + "/" + name + "_" + std::to_string(k) + ".json")
          << json({{"set", name}, {"index", k}, {"segments", pb.num_segments()},
                   {"samples_per_segment", K}, {"qp", cone_qp(pb, K)}})
                 .dump()
          << "\n";
      const double rel = (ip.energy - r.info.energy) / r.info.energy;
      csv << name << ',' << k << ',' << pb.num_segments() << ',' << to_string(r.info.status) << ','
          << (r.success ? 1 : 0) << ',' << (r.info.refined ? 1 : 0) << ',' << r.info.iterations << ','
          << 1e3 * t_atrs << ',' << r.info.energy << ',' << r.info.lower_bound << ',' << ip.status << ','
          << (ip.ok ? 1 : 0) << ',' << ip.iterations << ',' << 1e3 * t_ipopt << ',' << ip.energy << '\n';
      std::fprintf(stderr, "%s [%d/%d] N=%d ATRS %.3f ms %.8g (%s) Ipopt %.3f ms %.8g (%s) rel %.2e\n",
                   name.c_str(), k + 1, n, pb.num_segments(), 1e3 * t_atrs, r.info.energy,
                   to_string(r.info.status), 1e3 * t_ipopt, ip.energy, ip.status.c_str(), rel);
      Ns.push_back(pb.num_segments());
      atrs_ms.push_back(1e3 * t_atrs);
      ipopt_ms.push_back(1e3 * t_ipopt);
      solved += r.success ? 1 : 0;
      worst = std::max(worst, ip.ok ? std::abs(rel) : INFINITY);
    }
    const double ma = median(atrs_ms), mi = median(ipopt_ms);
    std::printf("| %s | %d | %g | %.2f | %.1f | %.0fx | %.1e | %d/%d |\n", name.c_str(), n, median(Ns),
                ma, mi, mi / ma, worst, solved, n);
    std::fflush(stdout);
  }
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  std::vector<std::string> a(argv + 1, argv + argc), sets;
  int limit = 10, repeats = 3, ipopt_repeats = 1;
  std::string out_dir;
  try {
    for (size_t i = 0; i < a.size(); ++i) {
      const bool has_value = i + 1 < a.size();
      if (a[i] == "--limit" && has_value) limit = std::stoi(a[++i]);
      else if (a[i] == "--repeats" && has_value) repeats = std::max(1, std::stoi(a[++i]));
      else if (a[i] == "--ipopt-repeats" && has_value) ipopt_repeats = std::max(1, std::stoi(a[++i]));
      else if (out_dir.empty()) out_dir = a[i];
      else sets.push_back(a[i]);
    }
    if (!out_dir.empty() && !sets.empty()) return run(out_dir, sets, limit, repeats, ipopt_repeats);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "atrs_bench_peers: %s\n", e.what());
    return 1;
  }
  std::fprintf(stderr, "usage: %s OUT_DIR SET.json... [--limit 10] [--repeats 3] [--ipopt-repeats 1]\n",
               argv[0]);
  return 2;
}
