#pragma once
// Internal to atrs_solver (not installed): the knot QP of the certificate's dual refinement
// (cadmm.hpp, "Stopping test"; cadmm_dual.cpp builds it) and the block-tridiagonal SPD solver it
// shares with the chain minimizer of the Lagrangian bound.
//
// The knot QP, over the interior knots x_1..x_{n-1} of a chain (9 numbers per knot: the scaled
// p, v, a times the three axes, stored as the column-major vec of the knot's 3 x 3 [p; v; a]):
//   min  1/2 (x - x0)' P (x - x0)
//   s.t. d_r' u_{g(r)} <= beta_r                     (rows: a corridor face at one sample)
//        || u_{g(c)} + f_c || <= radius_c            (cones: a speed or acceleration ball)
// where P is block tridiagonal (9 x 9 blocks) and every constraint acts through the sample
// value of its group g, u_g = X_i' wl_g + X_{i+1}' wr_g in R^3 (X_j knot j's 3 x 3, i the
// group's segment; the fixed end knots 0 and n enter only through beta and f). So P + A' W A is
// block tridiagonal too, and a Newton step costs O(n + rows + cones).
//
// Method: primal-dual interior point with Mehrotra's predictor-corrector. A ball is the second-
// order cone (radius, -u - f) in Q^4, handled exactly with Nesterov-Todd scaling (Vandenberghe,
// "The CVXOPT linear and quadratic cone program solvers", 2010, section 4.3). Infeasible starts
// are allowed (the primal residual is driven to zero with the rest). Stops when
//   complementarity gap <= tolerance * energy_scale,
//   max |primal residual| <= tolerance  (the rows' units),
//   max |dual residual| <= tolerance * max(1, energy_scale),
// Infeasible: every iteration also tests the multipliers (lambda, z) as a Farkas certificate.
// With q = A' lambda + U' z_v and c = -(beta' lambda + sum_c (radius_c z_0 - f_c' z_v)), every
// feasible x' has x'' q <= -c (lambda' (beta - A x') >= 0 and the cones are self-dual), so
// ||x'||_1 >= c / ||q||_inf. When c > 0 and c / ||q||_inf exceeds infeasible_radius (1 + ||x0||_1)
// no feasible point lies within that many times the chain's own extent: the QP is reported
// infeasible (its multipliers then diverge along the certificate; without the test the solve
// would run to max_iterations). Otherwise it ends after max_iterations or a failed factorization
// or scaling (a degenerate problem): the iterate is still returned, its multipliers >= 0 and in
// the dual cone.

#include <functional>
#include <vector>

#include <Eigen/Cholesky>
#include <Eigen/Core>

namespace atrs::detail {

using Vec9 = Eigen::Matrix<double, 9, 1>;
using Mat9 = Eigen::Matrix<double, 9, 9>;

/// SPD block-tridiagonal system over unknowns 1..n-1 with B x B blocks: diagonal D_j, upper E_j
/// (unknown j with j+1). Block Cholesky, O(n B^3) once, O(n B^2 C) per right side of C columns:
///   L_j L_j' = D_j - G_{j-1}' G_{j-1},   G_j = L_j^{-1} E_j.
/// Entries 0 and n of every vector are unused (the chain's fixed ends).
template <int B>
class BlockTridiagonal {
 public:
  using Block = Eigen::Matrix<double, B, B>;
  BlockTridiagonal() = default;
  explicit BlockTridiagonal(int n) { resize(n); }
  void resize(int n) {
    n_ = n;
    D.assign(static_cast<size_t>(n + 1), Block::Zero());
    E.assign(static_cast<size_t>(n + 1), Block::Zero());
    L_.assign(static_cast<size_t>(n + 1), Block::Zero());
    G_.assign(static_cast<size_t>(n + 1), Block::Zero());
  }
  int size() const { return n_; }
  /// Factorizes D, E (only their lower triangles of D are read); false if a pivot block is not
  /// positive definite.
  bool factor() { return eliminate_top(n_); }
  /// Solves in place; x[j] has B rows (any number of columns).
  template <typename Rhs>
  void solve(std::vector<Rhs>& x) const {
    for (int j = 1; j < n_; ++j) {
      if (j > 1) x[j].noalias() -= G_[j - 1].transpose().lazyProduct(x[j - 1]);
      L_[j].template triangularView<Eigen::Lower>().solveInPlace(x[j]);
    }
    for (int j = n_ - 1; j >= 1; --j) {
      if (j + 1 < n_) x[j].noalias() -= G_[j].lazyProduct(x[j + 1]);
      L_[j].template triangularView<Eigen::Lower>().transpose().solveInPlace(x[j]);
    }
  }

  /// Twisted factorization ("burn at both ends"), for two threads: unknowns 1..m-1 eliminated
  /// from the top as in factor(), m+1..n-1 from the bottom,
  ///   R_j R_j' = D_j - H_{j+1}' H_{j+1},   H_j = R_j^{-1} E_{j-1}',
  /// meeting at 1 <= m <= n-1:  L_m L_m' = D_m - G_{m-1}' G_{m-1} - H_{m+1}' H_{m+1}. The halves
  /// are independent: both(top, bottom) runs the two callables, at once or one after the other
  /// (each half also forms its product G' G or H' H for L_m). Then solve_twisted() uses it (the
  /// same solution as factor() and solve(), rounded differently). False as factor().
  template <typename Both>
  bool factor_twisted(int m, Both&& both) {
    m_ = m;
    H_.resize(static_cast<size_t>(n_ + 1), Block::Zero());
    bool top_ok = true, bottom_ok = true;
    Block GtG = Block::Zero(), HtH = Block::Zero();
    both(
        [&] {
          top_ok = eliminate_top(m);
          if (top_ok && m > 1) GtG.noalias() = G_[m - 1].transpose().lazyProduct(G_[m - 1]);
        },
        [&] {
          bottom_ok = eliminate_bottom(m);
          if (bottom_ok && m + 1 < n_) HtH.noalias() = H_[m + 1].transpose().lazyProduct(H_[m + 1]);
        });
    if (!(top_ok && bottom_ok)) return false;
    Block S = D[m];
    S -= GtG;
    S -= HtH;
    Eigen::LLT<Eigen::Ref<Block>> llt(S);
    if (llt.info() != Eigen::Success) return false;
    L_[m] = S.template triangularView<Eigen::Lower>();
    return true;
  }
  /// solve() after factor_twisted(): both(top, bottom) as there.
  template <typename Rhs, typename Both>
  void solve_twisted(std::vector<Rhs>& x, Both&& both) const {
    const auto none = [](int) {};
    solve_twisted(x, both, none, [] {}, none);
  }
  /// The same with work a caller fits into the solve's two parallel parts: before(h) runs first
  /// in half h (0: the top, unknowns 1..m-1; 1: the bottom, m+1..n-1), e.g. to form that half's
  /// right side; middle() after both halves of the forward sweep, before unknown m's own solve;
  /// after(h) last in half h, when x[j] is final for every j of the half and for m.
  template <typename Rhs, typename Both, typename Before, typename Middle, typename After>
  void solve_twisted(std::vector<Rhs>& x, Both&& both, Before&& before, Middle&& middle, After&& after) const {
    const int m = m_;
    both(
        [&] {
          before(0);
          for (int j = 1; j < m; ++j) {
            if (j > 1) x[j].noalias() -= G_[j - 1].transpose().lazyProduct(x[j - 1]);
            L_[j].template triangularView<Eigen::Lower>().solveInPlace(x[j]);
          }
        },
        [&] {
          before(1);
          for (int j = n_ - 1; j > m; --j) {
            if (j + 1 < n_) x[j].noalias() -= H_[j + 1].transpose().lazyProduct(x[j + 1]);
            L_[j].template triangularView<Eigen::Lower>().solveInPlace(x[j]);
          }
        });
    middle();
    if (m > 1) x[m].noalias() -= G_[m - 1].transpose().lazyProduct(x[m - 1]);
    if (m + 1 < n_) x[m].noalias() -= H_[m + 1].transpose().lazyProduct(x[m + 1]);
    L_[m].template triangularView<Eigen::Lower>().solveInPlace(x[m]);
    L_[m].template triangularView<Eigen::Lower>().transpose().solveInPlace(x[m]);
    both(
        [&] {
          for (int j = m - 1; j >= 1; --j) {
            x[j].noalias() -= G_[j].lazyProduct(x[j + 1]);
            L_[j].template triangularView<Eigen::Lower>().transpose().solveInPlace(x[j]);
          }
          after(0);
        },
        [&] {
          for (int j = m + 1; j < n_; ++j) {
            x[j].noalias() -= H_[j].lazyProduct(x[j - 1]);
            L_[j].template triangularView<Eigen::Lower>().transpose().solveInPlace(x[j]);
          }
          after(1);
        });
  }
  /// The meeting unknown of the last factor_twisted().
  int meeting() const { return m_; }

  std::vector<Block> D, E;  ///< the matrix: set these, then factor()

 private:
  // L_j and G_j for j = 1..m-1 (G_j only where unknown j + 1 exists): factor() with m = n, the
  // top half of factor_twisted() with m < n.
  bool eliminate_top(int m) {
    for (int j = 1; j < m; ++j) {
      Block S = D[j];
      if (j > 1) S.noalias() -= G_[j - 1].transpose().lazyProduct(G_[j - 1]);
      Eigen::LLT<Eigen::Ref<Block>> llt(S);
      if (llt.info() != Eigen::Success) return false;
      L_[j] = S.template triangularView<Eigen::Lower>();
      if (j + 1 < n_) {
        G_[j] = E[j];
        L_[j].template triangularView<Eigen::Lower>().solveInPlace(G_[j]);
      }
    }
    return true;
  }
  bool eliminate_bottom(int m) {
    for (int j = n_ - 1; j > m; --j) {
      Block S = D[j];
      if (j + 1 < n_) S.noalias() -= H_[j + 1].transpose().lazyProduct(H_[j + 1]);
      Eigen::LLT<Eigen::Ref<Block>> llt(S);
      if (llt.info() != Eigen::Success) return false;
      L_[j] = S.template triangularView<Eigen::Lower>();
      H_[j] = E[j - 1].transpose();
      L_[j].template triangularView<Eigen::Lower>().solveInPlace(H_[j]);
    }
    return true;
  }

  int n_ = 0;
  int m_ = 0;                 // factor_twisted's meeting unknown
  std::vector<Block> L_, G_, H_;  // H_: factor_twisted's bottom couplings
};

/// The sample value u_g of a group: a row or ball at one sample of segment `segment` acts on
/// knot `segment` with weights wl and on knot segment + 1 with wr (zero on a fixed knot).
struct KnotQpGroup {
  int segment = 0;
  Eigen::Vector3d wl = Eigen::Vector3d::Zero(), wr = Eigen::Vector3d::Zero();
};

struct KnotQpRow {
  int group = 0;
  Eigen::Vector3d direction = Eigen::Vector3d::Zero();  ///< d_r (unit for a corridor face)
  double beta = 0;                                      ///< bound, fixed knots moved to this side
  double warm = 0;                                      ///< multiplier a cold start begins from, >= 0
};

struct KnotQpCone {
  int group = 0;
  double radius = 0;
  Eigen::Vector3d fixed = Eigen::Vector3d::Zero();  ///< f: the fixed knots' share of the ball's argument
  Eigen::Vector3d warm = Eigen::Vector3d::Zero();   ///< multiplier y a cold start begins from
};

struct KnotQp {
  int n = 0;                           ///< knots 0..n, the interior 1..n-1 free (n >= 2)
  std::vector<Mat9> P_diag, P_up;      ///< P's blocks per interior knot (size n + 1)
  std::vector<Vec9> x0;                ///< the unconstrained minimizer (size n + 1)
  std::vector<KnotQpGroup> groups;
  std::vector<KnotQpRow> rows;
  std::vector<KnotQpCone> cones;
};

/// The interior point's iterate, kept between solves: multipliers (lambda >= 0 per row, z in Q^4
/// per cone) and slacks, for a prefix of the rows and cones (those of the last solve).
struct KnotQpIterate {
  Eigen::VectorXd lambda, slack;
  std::vector<Eigen::Vector4d> cone_z, cone_s;
};

struct KnotQpSettings {
  int max_iterations = 100;  ///< >= 1
  double tolerance = 1e-9;   ///< see the header comment
  double energy_scale = 1;   ///< the objective's scale for the gap and dual tests, > 0
  /// Farkas test (header comment): infeasible when no feasible point lies within this many times
  /// (1 + ||x0||_1); 0 = never test
  double infeasible_radius = 1e3;
  /// Continue from the iterate's slacks and multipliers where it has them (rows and cones added
  /// since start cold); false: slacks from the start point, multipliers from the iterate (else
  /// `warm`), both kept away from zero.
  bool resume = false;
  /// Runs body(begin, end) over the sub-ranges of [0, n) in parallel (the solver's spinning team,
  /// spin_team.hpp); empty = serially. Where knot_qp_parallel(qp) holds, the interior point hands
  /// it its per-row, per-cone, per-group and per-knot loops long enough to share (by a cost
  /// estimate per index, knot_qp.cpp), each writing only its own entries, its min / max
  /// reductions (exact in any order; its sums stay serial) and, where knot_qp_twisted(qp) holds,
  /// the two halves of its twisted factorization and solves, so that the result is the same
  /// whatever it does.
  std::function<void(int n, const std::function<void(int, int)>& body)> parallel_for;
};

enum class KnotQpStatus { solved, infeasible, max_iterations, factorization_failed, scaling_failed };

struct KnotQpInfo {
  KnotQpStatus status = KnotQpStatus::max_iterations;
  int iterations = 0;
  double gap = 0, primal_residual = 0, dual_residual = 0;  ///< at the last iterate checked
  bool solved() const { return status == KnotQpStatus::solved; }
};

/// From this many groups (N ~ 8 at 10 samples per segment) the interior point runs its loops on
/// settings.parallel_for (below, a loop costs less than a job); from kKnotQpTwistedGroups (N ~ 20)
/// it also factors its Newton matrix from both ends (BlockTridiagonal::factor_twisted), whose two
/// halves then run at once. Functions of the size only, so that the result does not depend on the
/// thread count (the loops' results do not depend on their partition).
constexpr int kKnotQpParallelGroups = 80;
constexpr int kKnotQpTwistedGroups = 200;
inline bool knot_qp_parallel(const KnotQp& qp) { return static_cast<int>(qp.groups.size()) >= kKnotQpParallelGroups && qp.n >= 4; }
inline bool knot_qp_twisted(const KnotQp& qp) { return static_cast<int>(qp.groups.size()) >= kKnotQpTwistedGroups && qp.n >= 4; }

/// Solves `qp` from x (size n + 1, interior entries used; returns the last iterate) and
/// `iterate` (returns its multipliers and slacks, lambda clipped at 0).
KnotQpInfo solve_knot_qp(const KnotQp& qp, const KnotQpSettings& settings, std::vector<Vec9>& x, KnotQpIterate& iterate);

}  // namespace atrs::detail
