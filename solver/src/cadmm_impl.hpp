#pragma once
// Internal to atrs_solver: the CADMM workspace shared by cadmm.cpp (setup and the iteration),
// cadmm_split.cpp (the re-split), cadmm_stopping.cpp (stopping test and certificate) and
// cadmm_metrics.cpp (the per-segment metrics). Not installed.

#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <limits>
#include <memory>
#include <optional>
#include <stdexcept>
#include <utility>
#include <vector>

#include <Eigen/Cholesky>
#include <Eigen/Eigenvalues>
#include <Eigen/LU>
#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>
#include <tbb/task_arena.h>

#include "atrs/solver/cadmm.hpp"
#include "knot_qp.hpp"

namespace atrs {
struct DualCache;
namespace detail {

using Mat6 = Eigen::Matrix<double, 6, 6>;
using Mat63 = Eigen::Matrix<double, 6, 3>;
using Mat33 = Eigen::Matrix3d;
using MatK6 = Eigen::Matrix<double, Eigen::Dynamic, 6>;
using MatK3 = Eigen::Matrix<double, Eigen::Dynamic, 3>;
using MatX = Eigen::MatrixXd;
using Clock = std::chrono::steady_clock;

inline double seconds_since(Clock::time_point t0) {
  return std::chrono::duration<double>(Clock::now() - t0).count();
}

/// Corridor with unit-norm rows: residuals of corridor rows are then distances in metres.
struct NormalizedCorridor {
  const Polytope* original = nullptr;
  Eigen::Matrix<double, Eigen::Dynamic, 3> A;
  Eigen::RowVectorXd b;       // row vector, broadcast over the K samples: offsets with the margin
  Eigen::RowVectorXd b_posed; // offsets of the problem as posed (no margin), for the certificate
  Mat33 gram = Mat33::Zero();  // A.A
};

/// Immutable per-segment model: everything that changes only when the segment is (re)built.
struct SegmentModel {
  double T = 1.0;
  int corridor = 0;
  Mat6 Bm = Mat6::Zero();  // E-scaled boundary rows [p(0), Tc v(0), Tc^2 a(0), p(1), Tc v(1), Tc^2 a(1)]
  MatK6 Pp;           // K x 6 sample rows of p (normalized coefficients)
  std::array<MatK6, kNumBallFamilies> Pb;  // ... of Tc^r d^r p / dt^r, family by family (kBallFamilies)
  double rho_z = 1.0;      // this segment's consensus penalty, rho.consensus (T_c / T)^q
  Mat6 Q = Mat6::Zero();   // jerk energy per axis = cbar' Q cbar
  Mat6 Bminv = Mat6::Zero();  // Bm^{-1}: the quintic through given scaled boundary states
  Mat6 H = Mat6::Zero();      // Bminv' Q Bminv: the energy as a function of the boundary states
  Mat33 U = Mat33::Identity();  // eigenvectors of A'A
  Mat6 Minv[3];       // (H0 + lambda_j Hp)^{-1} in the eigenbasis
};

/// One ball family's K x 3 rows of a segment: G c, the slack s (in the ball) and the scaled dual w.
struct BallRows {
  MatK3 g, s, w;
};

/// Mutable per-segment iterate; parallel loops write only their own element.
struct SegmentData {
  Mat63 C = Mat63::Zero();    // normalized coefficients
  Mat63 bnd = Mat63::Zero();  // Bm C
  std::array<BallRows, kNumBallFamilies> ball;
  MatK3 scratch;              // K x 3 work space (sampled positions, corridor multipliers)
  MatX gc, sc, wc;            // K x m corridor rows
  Mat63 Z = Mat63::Zero();    // A_i' P zhat: consensus and slack part of the x-update right side
  Mat63 rhs = Mat63::Zero();  // Z - A_i' P u, the right side of the next x-update
  // Reductions of the last iteration (squared norms).
  double constraint2 = 0, primal_inf = 0, constraint_inf = 0, dual_inf = 0, aty_inf = 0, dual2 = 0;
  double left2 = 0, right2 = 0, unorm = 0, energy = 0;
};

/// Constraint multipliers in Lagrangian units (lambda, not the scaled w), per segment: K x m
/// corridor rows (>= 0), and per ball family K x 3 vectors (any direction).
struct Multipliers {
  std::vector<MatX> corridor;
  std::array<std::vector<MatK3>, kNumBallFamilies> ball;
  void resize(int n) {
    corridor.resize(n);
    for (auto& b : ball) b.resize(n);
  }
};

/// r-th power by repeated multiplication, x * x * ... (the rounding of the products written out).
inline double ipow(double x, int r) {
  double out = 1.0;
  for (int j = 0; j < r; ++j) out *= x;
  return out;
}

/// A candidate trajectory given by its knots (the scaled 3 x 3 [p; Tc v; Tc^2 a] of knots
/// 0..N), with its energy and worst sampled violations against the sets as posed.
struct Candidate {
  std::vector<Mat33> knots;
  double energy = 0;           // internal units (physical times Tc^5)
  double violation = 0;        // worst sampled violation / its success tolerance
  bool valid = false;
};

inline Mat63 scaled_state(const State& s, double Tc) {
  Mat63 m = Mat63::Zero();
  m.row(0) = s.p.transpose();
  m.row(1) = Tc * s.v.transpose();
  m.row(2) = Tc * Tc * s.a.transpose();
  return m;
}

template <typename Block>
void project_balls(Block&& x, double radius) {
  for (Eigen::Index k = 0; k < x.rows(); ++k) {
    const double n = x.row(k).norm();
    if (n > radius) x.row(k) *= radius / n;
  }
}

/// K z = r over the interior knots 1..n-1 (3 x 3 blocks, columns = axes), K the chain's energy
/// Hessian / 2: for knot j,  H21^{j-1} z_{j-1} + (H22^{j-1} + H11^j) z_j + H12^j z_{j+1} = r_j.
/// The block-tridiagonal solver of knot_qp.hpp, factorized once, O(N) per right side; entries 0
/// and n of r are left alone.
class ChainFactor {
 public:
  explicit ChainFactor(const std::vector<SegmentModel>& models) : bt_(static_cast<int>(models.size())) {
    const int n = bt_.size();
    for (int j = 1; j < n; ++j) {
      bt_.D[j] = models[j - 1].H.bottomRightCorner<3, 3>() + models[j].H.topLeftCorner<3, 3>();
      if (j + 1 < n) bt_.E[j] = models[j].H.topRightCorner<3, 3>();
    }
    if (!bt_.factor()) throw std::runtime_error("CADMM: chain energy Hessian not positive definite");
  }
  void solve(std::vector<Mat33>& r) const { bt_.solve(r); }

 private:
  BlockTridiagonal<3> bt_;
};

}  // namespace detail

using namespace detail;

struct CadmmSolver::Impl {
  CadmmSettings st;
  CadmmInfo info;
  Problem problem;  // owns the corridors referenced by `corridors`
  std::vector<NormalizedCorridor> corridors;
  std::vector<SegmentModel> models;
  std::vector<SegmentData> data;
  std::vector<Mat63> u, u_next;    // scaled consensus duals, double-buffered for the z/u phase
  std::vector<Mat63> zt, zt_next;  // E [z_{i-1}; z_i]: each segment's copy of its two knots, idem
  std::vector<std::vector<double>> history;  // per segment ring of log10(eps_i)
  int history_head = 0;                      // next write position, shared by all rings
  mutable std::vector<SegmentMetrics> metrics;
  mutable bool metrics_valid = false;
  Mat63 z_start = Mat63::Zero(), z_goal = Mat63::Zero();  // scaled fixed end states (top 3 rows used)
  double Tc = 1.0;
  // Per ball family: the scaled radius with its margin, Tc^r limit (1 - margin), and as posed, Tc^r limit.
  std::array<double, kNumBallFamilies> radius{}, radius_posed{};
  Vec3 origin = Vec3::Zero();  // world position of the internal frame's origin (the start point)
  /// The solver's TBB arena; a copy of the solver gets its own arena of the same size.
  struct Arena {
    int threads = 0;  // tbb::task_arena::automatic when 0 or negative
    std::unique_ptr<tbb::task_arena> p;
    explicit Arena(int n = 0) : threads(n), p(std::make_unique<tbb::task_arena>(n > 0 ? n : automatic())) {}
    Arena(const Arena& o) : Arena(o.threads) {}
    Arena& operator=(const Arena& o) {
      if (this != &o) *this = Arena(o.threads);
      return *this;
    }
    Arena(Arena&&) noexcept = default;
    Arena& operator=(Arena&&) noexcept = default;
    static int automatic() { return tbb::task_arena::automatic; }  // by value: the static member is not ODR-defined
  };
  Arena arena;
  bool ready = false;

  int N() const { return static_cast<int>(models.size()); }

  template <typename F>
  void for_each_segment(F&& f) const {
    for_each_index(N(), std::forward<F>(f));
  }
  /// f(i) for i in [0, n), in parallel as for_each_segment.
  template <typename F>
  void for_each_index(int n, F&& f) const {
    if (n < 2 * st.parallel_grain || st.num_threads == 1) {
      for (int i = 0; i < n; ++i) f(i);
      return;
    }
    arena.p->execute([&] {
      tbb::parallel_for(tbb::blocked_range<int>(0, n, st.parallel_grain),
                        [&](const tbb::blocked_range<int>& r) {
                          for (int i = r.begin(); i < r.end(); ++i) f(i);
                        });
    });
  }

  void build_model(SegmentModel& m, double T, int corridor) const {
    const int K = st.samples_per_segment;
    const NormalizedCorridor& nc = corridors[corridor];
    m.T = T;
    m.corridor = corridor;
    const double s = Tc / T;
    for (int r = 0; r < 3; ++r) {
      m.Bm.row(r) = basis_derivative(0.0, r) * std::pow(s, r);
      m.Bm.row(3 + r) = basis_derivative(1.0, r) * std::pow(s, r);
    }
    m.Pp.resize(K, 6);
    for (auto& P : m.Pb) P.resize(K, 6);
    for (int k = 0; k < K; ++k) {
      const double tau = static_cast<double>(k) / (K - 1);
      m.Pp.row(k) = basis_derivative(tau, 0);
      for (int f = 0; f < kNumBallFamilies; ++f) {
        Basis row = basis_derivative(tau, kBallFamilies[f].derivative);
        for (int r = 0; r < kBallFamilies[f].derivative; ++r) row *= s;
        m.Pb[f].row(k) = row;
      }
    }
    m.Bminv = m.Bm.inverse();
    // ADMM works on the energy scaled by T_c^5 (same optimum), so penalties are scale-free.
    m.Q = jerk_gram_normalized() * std::pow(Tc / T, 5);
    m.H = m.Bminv.transpose() * m.Q * m.Bminv;
    const Penalties& rho = info.rho;
    m.rho_z = rho.consensus * std::pow(Tc / T, st.consensus_duration_exponent);
    Mat6 H0 = 2.0 * m.Q + m.rho_z * m.Bm.transpose() * m.Bm;
    for (int f = 0; f < kNumBallFamilies; ++f) {
      const Mat6 term = rho.*kBallFamilies[f].rho * m.Pb[f].transpose() * m.Pb[f];
      H0 += term;
    }
    const Mat6 Hp = rho.corridor * m.Pp.transpose() * m.Pp;
    Eigen::SelfAdjointEigenSolver<Mat33> eig(nc.gram);
    m.U = eig.eigenvectors();
    for (int j = 0; j < 3; ++j) {
      const Mat6 M = H0 + std::max(0.0, eig.eigenvalues()(j)) * Hp;
      Eigen::LLT<Mat6> llt(M);
      if (llt.info() != Eigen::Success) throw std::runtime_error("CADMM: x-update matrix not positive definite");
      m.Minv[j] = llt.solve(Mat6::Identity());
    }
  }

  /// Fresh iterate for a segment whose coefficients are C: slacks are the projections of its
  /// constraint rows, constraint duals are zero.
  void init_data(int i, const Mat63& C) {
    const SegmentModel& m = models[i];
    const NormalizedCorridor& nc = corridors[m.corridor];
    SegmentData& d = data[i];
    const int K = st.samples_per_segment;
    d.C = C;
    d.bnd = m.Bm * C;
    for (int f = 0; f < kNumBallFamilies; ++f) d.ball[f].g = m.Pb[f] * C;
    d.gc = (m.Pp * C) * nc.A.transpose();
    d.sc = d.gc.cwiseMin(nc.b.replicate(K, 1));
    for (int f = 0; f < kNumBallFamilies; ++f) {
      d.ball[f].s = d.ball[f].g;
      project_balls(d.ball[f].s, radius[f]);
    }
    d.wc.setZero(K, nc.A.rows());
    for (BallRows& b : d.ball) b.w.setZero(K, 3);
    d.scratch.setZero(K, 3);
  }

  /// A_i' P v for stacked row values (consensus part, corridor, each ball family's `part` of
  /// segment i's rows: its slacks s or duals w).
  Mat63 apply_At(int i, const Mat63& cons, const MatX& corr, MatK3 BallRows::*part, MatK3& scratch) const {
    const SegmentModel& m = models[i];
    const Penalties& rho = info.rho;
    scratch.noalias() = corr * corridors[m.corridor].A;
    Mat63 out;
    out.noalias() = m.rho_z * (m.Bm.transpose() * cons);
    out.noalias() += rho.corridor * (m.Pp.transpose() * scratch);
    for (int f = 0; f < kNumBallFamilies; ++f)
      out.noalias() += rho.*kBallFamilies[f].rho * (m.Pb[f].transpose() * (data[i].ball[f].*part));
    return out;
  }

  /// Recomputes Z, A'y and the next right side from the current z~, u, s, w of segment i.
  /// Returns Z^{new} - Z^{old}, the segment's dual residual.
  Mat63 refresh_linear_terms(int i, const Mat63& zti, const Mat63& ui) {
    SegmentData& d = data[i];
    const Mat63 Z = apply_At(i, zti, d.sc, &BallRows::s, d.scratch);
    const Mat63 Y = apply_At(i, ui, d.wc, &BallRows::w, d.scratch);
    const Mat63 dual = Z - d.Z;
    d.Z = Z;
    d.rhs = Z - Y;
    d.aty_inf = Y.cwiseAbs().maxCoeff();
    d.dual_inf = dual.cwiseAbs().maxCoeff();
    return dual;
  }

  // x-update, slack projection and constraint-dual update of segment i (ADMM steps x, s, w).
  void update_x_s_w(int i) {
    const SegmentModel& m = models[i];
    const NormalizedCorridor& nc = corridors[m.corridor];
    SegmentData& d = data[i];
    const int K = st.samples_per_segment;
    const Mat63 R = d.rhs * m.U;
    Mat63 Cr;
    for (int j = 0; j < 3; ++j) Cr.col(j) = m.Minv[j] * R.col(j);
    d.C = Cr * m.U.transpose();
    d.bnd = m.Bm * d.C;
    for (int f = 0; f < kNumBallFamilies; ++f) d.ball[f].g = m.Pb[f] * d.C;
    d.scratch.noalias() = m.Pp * d.C;
    d.gc.noalias() = d.scratch * nc.A.transpose();
    // s-update: projections onto half-lines and balls; keep the change for the dual residual.
    // s- and w-updates with over-relaxation (Boyd Sec. 3.4.3): h = alpha G c + (1 - alpha) s^k
    // replaces G c; s = Proj(h + w); w += h - s. Element loops: no temporaries on the hot path.
    const double al = st.relaxation, bl = 1.0 - al;
    double r2 = 0, rinf = 0;
    for (Eigen::Index r = 0; r < d.gc.cols(); ++r) {
      const double b = nc.b(r);
      for (int k = 0; k < K; ++k) {
        const double g = d.gc(k, r), h = al * g + bl * d.sc(k, r), s = std::min(h + d.wc(k, r), b);
        d.wc(k, r) += h - s;
        d.sc(k, r) = s;
        r2 += (g - s) * (g - s);
        rinf = std::max(rinf, std::abs(g - s));
      }
    }
    for (int f = 0; f < kNumBallFamilies; ++f) {
      BallRows& b = d.ball[f];
      const double radius_f = radius[f];
      for (int k = 0; k < K; ++k) {
        const Eigen::RowVector3d h = al * b.g.row(k) + bl * b.s.row(k);
        Eigen::RowVector3d s = h + b.w.row(k);
        const double n = s.norm();
        if (n > radius_f) s *= radius_f / n;
        b.w.row(k) += h - s;
        b.s.row(k) = s;
        const Eigen::RowVector3d res = b.g.row(k) - s;
        r2 += res.squaredNorm();
        rinf = std::max(rinf, res.cwiseAbs().maxCoeff());
      }
    }
    d.constraint2 = r2;
    d.constraint_inf = rinf;
  }

  // z-update of this segment's two knots (computed identically by both neighbours), u-update,
  // dual residual and per-segment reductions.
  void update_z_u(int i) {
    const SegmentModel& m = models[i];
    SegmentData& d = data[i];
    const int n = N();
    // Relaxed boundary values h = alpha E B c + (1 - alpha) E z~^k of a segment.
    const double al = st.relaxation;
    auto h = [&](int s) -> Mat63 { return al * data[s].bnd + (1.0 - al) * zt[s]; };
    const Mat63 hi = h(i);
    Mat63& z = zt_next[i];
    if (i == 0) {
      z.topRows<3>() = z_start.topRows<3>();
    } else {
      // The rho-weighted average of the two sides (the plain one when the penalties are equal).
      const Mat63 hl = h(i - 1);
      const double rl = models[i - 1].rho_z, ri = m.rho_z;
      z.topRows<3>() = (rl * (hl.bottomRows<3>() + u[i - 1].bottomRows<3>()) +
                        ri * (hi.topRows<3>() + u[i].topRows<3>())) / (rl + ri);
    }
    if (i == n - 1) {
      z.bottomRows<3>() = z_goal.topRows<3>();
    } else {
      const Mat63 hr = h(i + 1);
      const double ri = m.rho_z, rr = models[i + 1].rho_z;
      z.bottomRows<3>() = (ri * (hi.bottomRows<3>() + u[i].bottomRows<3>()) +
                           rr * (hr.topRows<3>() + u[i + 1].topRows<3>())) / (ri + rr);
    }
    u_next[i] = u[i] + hi - z;
    const Mat63 rp = d.bnd - z;
    d.left2 = rp.topRows<3>().squaredNorm();
    d.right2 = rp.bottomRows<3>().squaredNorm();
    d.primal_inf = rp.cwiseAbs().maxCoeff();
    d.unorm = m.rho_z * u_next[i].norm();
    d.energy = (d.C.transpose() * m.Q * d.C).trace() / std::pow(Tc, 5);
    // Dual residual d_i = Z_i^{k+1} - Z_i^k = rho A_i'(zhat^{k+1} - zhat^k) (Boyd Sec. 3.3).
    d.dual2 = refresh_linear_terms(i, z, u_next[i]).squaredNorm();
  }

  void push_history() {
    const int n = N();
    for (int i = 0; i < n; ++i) {
      const SegmentData& d = data[i];
      const double eps = d.left2 + d.right2 + d.dual2;
      history[i][history_head] = std::log10(std::max(eps, 1e-300));
    }
    history_head = (history_head + 1) % st.history_length;
  }

  void iterate_once() {
    for_each_segment([this](int i) { update_x_s_w(i); });
    for_each_segment([this](int i) { update_z_u(i); });
    std::swap(u, u_next);
    std::swap(zt, zt_next);
    push_history();
    metrics_valid = false;
    ++info.iterations;
  }

  // cadmm_stopping.cpp: the stopping test and its certificate, and the penalty adaptation.
  /// Residual scan in segment order: info.primal_residual and the worst per-segment dual
  /// residual against the adaptive-rho balance scales. Returns false on divergence.
  bool scan_residuals();
  /// Knots of the rebuilt trajectory (the consensus knots).
  std::vector<Mat33> consensus_knots() const;
  /// Energy and sampled violations of the quintics through `knots`.
  void evaluate_candidate(Candidate& c);
  /// Lagrangian lower bound (internal units) on the sampled problem's optimum at `lam`
  /// (cadmm.hpp, "Stopping test"); lam must be dual feasible (corridor rows >= 0).
  double lagrangian_bound(const Multipliers& lam);
  /// The two in parts, so that a caller can run several per-segment parts in one loop:
  /// evaluate_candidate = candidate_part for every segment, then combine_candidate;
  /// lagrangian_bound = bound_part for every segment, then bound_of_parts.
  struct CandidateParts;
  struct BoundParts;
  void candidate_part(const Candidate& c, int i, CandidateParts& parts) const;
  void combine_candidate(Candidate& c, const CandidateParts& parts) const;
  void bound_part(int i, const MatX& corridor, const std::array<const MatK3*, kNumBallFamilies>& ball, BoundParts& parts) const;
  double bound_of_parts(const BoundParts& parts);
  /// evaluate_candidate(c) and raise_bound() with the ADMM's own multipliers (lambda = rho w), in
  /// one loop over the segments.
  void evaluate_with_admm_bound(Candidate& c);
  /// Knots minimizing the chain energy plus a linear term: solves K z = r (r_j given for the
  /// interior knots) with the fixed start and goal moved to the right side; returns all N+1 knots.
  std::vector<Mat33> chain_minimizer(std::vector<Mat33> r, const ChainFactor& chain) const;
  /// The chain's factorized energy Hessian (ChainFactor), built on first use and kept until the
  /// models change (setup, split, a penalty update: reset_chain_factor()); shared by copies,
  /// which only read it.
  const ChainFactor& chain_factor() {
    if (!chain_factor_) chain_factor_ = std::make_shared<const ChainFactor>(models);
    return *chain_factor_;
  }
  void reset_chain_factor() { chain_factor_.reset(); }
  std::shared_ptr<const ChainFactor> chain_factor_;
  /// Dual refinement (cadmm_dual.cpp): better multipliers for the bound, and the Lagrangian
  /// minimizer's knots as a candidate trajectory. False when skipped.
  bool refine_multipliers(const Candidate& rebuilt, Candidate& primal, Multipliers& lam);
  class WorkingSet;  // the refinement's rows and balls (cadmm_dual.cpp)
  /// The chain's unconstrained optimum and energy Hessian in the refinement's cache (once per
  /// structure).
  void prepare_dual_chain();
  /// The refinement's last multipliers in the solver's layout.
  Multipliers multipliers_of(const DualCache& dc);
  std::vector<Mat33> returned_knots;  // set when a solve ends "solved" on the refinement's candidate
  /// The dense check of the returned trajectory, kept when a solve ends "solved" (it is that
  /// trajectory's check_feasibility): result() and feasibility() return it instead of sampling
  /// again. Cleared with returned_knots (setup, split).
  std::optional<FeasibilityReport> solved_report;
  /// Deep copy of refinement.cache (a solver copy must not share its refinement state).
  static std::shared_ptr<DualCache> copy_dual_cache(const std::shared_ptr<DualCache>& c);
  /// After segment `segment` was split in two: drops its rows from refinement.cache and renumbers the
  /// later segments' rows (the other segments' rows and multipliers stay valid, so the next
  /// refinement starts from them instead of from nothing).
  void split_dual_cache(int segment);
  /// Trajectory through the given knots, world coordinates.
  Trajectory trajectory_through(const std::vector<Mat33>& knots) const;

  /// The stopping test; sets info.status to solved or diverged when it applies. Its steps:
  void check_convergence();
  /// Keeps the best finite Lagrangian bound since the structure last changed.
  void raise_bound(double bound);
  /// The candidate's energy is not yet within stop.gap_rel (+ gap_abs) of the best bound.
  bool gap_open(const Candidate& c) const;
  /// A refinement is scheduled now and could enable a stop.
  bool refinement_due(const Candidate& rebuilt) const;
  /// Refines the bound; with polishing, replaces `best` by the QP's candidate where it is
  /// feasible and lower (returns true then). Schedules the next refinement.
  bool refine(Candidate& best);
  void schedule_refinement();
  /// Sets the certificate in info; true when `best` is feasible at the samples and within the gap.
  bool gap_certified(const Candidate& best);
  /// check_feasibility of the trajectory through `knots` at dense_samples per segment, its
  /// per-segment part in the solver's arena.
  FeasibilityReport dense_check(const std::vector<Mat33>& knots);
  void adapt_rho();
  /// Rebuilt trajectory in world coordinates (the quintics through the consensus knots).
  Trajectory rebuilt_trajectory() const;
  std::vector<const Polytope*> corridor_pointers() const;
  double dual_balance = 0;  // worst per-segment ||d_i|| / s_d of the last residual scan
  /// The certificate's refinement state, kept from check to check; reset on setup and split.
  struct RefinementState {
    std::shared_ptr<DualCache> cache;  // the working rows and multipliers (cadmm_dual.cpp)
    double best_bound = -INFINITY;     // best Lagrangian bound since setup or the last split (internal units)
    int next_at = 0;                   // iteration of the next refinement (at a check)
    int interval = 0;                  // its current interval: stop.refine_interval, x refine_backoff after inexact closes
    bool closed = false;               // set by refine_multipliers: its QP solution violated no row
    bool exact = false;                // ... and its interior point met the tolerance: the bound is final
    bool infeasible = false;           // a working set's QP was certified infeasible (knot_qp.hpp): so is
                                       // the sampled problem, and no refinement runs until the structure changes
  } refinement;
  void reset_refinement(bool keep_cache = false) {
    refinement.best_bound = -INFINITY;
    refinement.infeasible = info.infeasible = false;
    if (!keep_cache) refinement.cache.reset();
    refinement.interval = st.stop.refine_interval;
    refinement.next_at = info.iterations + refinement.interval;
  }
};


}  // namespace atrs
