// Dual refinement of the certificate's multipliers (cadmm.hpp, "Stopping test").
//
// The ADMM's constraint multipliers converge more slowly than its primal, and the Lagrangian
// bound built from them lags the rebuilt trajectory's energy by far more than the trajectory lags
// the optimum. Any lambda >= 0 gives a valid bound, so the bound is improved by solving, on a
// working set S of rows, the knot QP
//   min_z 1/2 (z - z0)' P (z - z0)   s.t.  A_S z <= beta_S
// over the interior knots z (9 numbers per knot: p, v, a times the axes), whose multipliers
// maximize the bound restricted to S. P = 2 K is the chain's energy Hessian (block tridiagonal)
// and z0 the unconstrained chain optimum with the fixed ends. Every row of A touches the two knots
// of its segment only; speed and acceleration balls are second-order cones. The QP and its
// interior point are knot_qp.{hpp,cpp}; this file builds the working set and reads the result. S starts as
// the rows the rebuilt trajectory nearly touches and the rows with a positive ADMM multiplier,
// and grows by cutting planes: the corridor rows and balls the QP's solution violates, until none
// is. The multipliers are only a candidate: their bound is evaluated by the same exact
// lagrangian_bound() as the ADMM's own, over every row, so an inexact interior-point solve can
// only give a weaker bound, never an invalid one.
#include <algorithm>
#include <array>
#include <cmath>

#include <tbb/task_group.h>

#include "cadmm_impl.hpp"
#include "knot_qp.hpp"
#include "spin_team.hpp"

namespace atrs {

namespace {

// Interior-point tolerance of the cutting-plane rounds before the closing one (measured on Map A
// medium chains at the speed limit: 1e-3 saves a quarter of the refinement time and changes no
// stop; 1e-2 changes some; with polish, on the 170 referenced bundled instances, it changes no
// stop and no returned energy: only a closed set's closing solve, at the full tolerance, gives
// the candidate).
constexpr double kRoundTolerance = 1e-3;
// With polishing the QP's solution is a candidate trajectory: the closing solve meets at most
// this (StoppingCriteria::refine_tolerance).
constexpr double kPolishTolerance = 1e-9;

// What a row or cone of the knot QP constrains: a corridor face, or ball family f (kBallFamilies)
// as kind 1 + f.
constexpr int kCorridorKind = 0;
constexpr int kNumKinds = 1 + kNumBallFamilies;
inline int ball_kind(int family) { return 1 + family; }

// Where a row or cone of the knot QP comes from: a corridor face (index) or ball at one sample.
struct RowTag {
  int segment = 0, sample = 0, index = 0;
  int kind = kCorridorKind;
};

inline Eigen::Map<const Vec9> vec(const Mat33& m) { return Eigen::Map<const Vec9>(m.data()); }
inline Eigen::Map<Vec9> vec(Mat33& m) { return Eigen::Map<Vec9>(m.data()); }

// kron(I_3, B): the 3 x 3 per-axis block acting on the column-major vec of a knot's Mat33.
Mat9 per_axis(const Mat33& B) {
  Mat9 out = Mat9::Zero();
  for (int c = 0; c < 3; ++c) out.block<3, 3>(3 * c, 3 * c) = B;
  return out;
}

// The working set's rows and balls (by segment, sample, kind and corridor face) and groups (by
// segment, sample and kind) to their positions in the knot QP, -1 where absent: dense tables laid
// out by the chain's corridors (a lookup instead of a hash per candidate row).
class KeyTable {
 public:
  /// faces[i]: the corridor rows of segment i; K samples per segment. Every entry absent.
  void build(const std::vector<int>& faces, int K) {
    K_ = K;
    faces_ = faces;
    start_.assign(faces.size() + 1, 0);
    for (std::size_t i = 0; i < faces.size(); ++i)
      start_[i + 1] = start_[i] + static_cast<std::size_t>(K) * static_cast<std::size_t>(faces[i] + kNumKinds - 1);
    slot_.assign(start_.back(), -1);
    group_.assign(faces.size() * static_cast<std::size_t>(K) * kNumKinds, -1);
  }
  /// Row `face` of sample k of segment i (kind kCorridorKind), or its ball of `kind`.
  int& slot(int i, int k, int kind, int face) {
    const std::size_t width = static_cast<std::size_t>(faces_[static_cast<std::size_t>(i)] + kNumKinds - 1);
    const int at = kind == kCorridorKind ? face : faces_[static_cast<std::size_t>(i)] + kind - 1;
    return slot_[start_[static_cast<std::size_t>(i)] + static_cast<std::size_t>(k) * width + static_cast<std::size_t>(at)];
  }
  int& group(int i, int k, int kind) {
    return group_[(static_cast<std::size_t>(i) * static_cast<std::size_t>(K_) + static_cast<std::size_t>(k)) * kNumKinds +
                  static_cast<std::size_t>(kind)];
  }

 private:
  int K_ = 0;
  std::vector<int> faces_;
  std::vector<std::size_t> start_;
  std::vector<int> slot_, group_;
};

}  // namespace

/// The refinement's rows, kept between checks: they depend only on the chain's durations, so a
/// later refinement starts from the last one's set (grown by its cutting planes) and multipliers.
/// Dropped on setup; on a split only the split segment's rows go (split_dual_cache).
struct DualCache {
  KnotQp qp;                                 // groups, rows, cones, P and x0 (= z0's interior)
  std::vector<RowTag> row_tags, cone_tags;   // per row and cone of qp
  KeyTable keys;                             // rows, cones and groups by key (rebuilt with the chain)
  KnotQpIterate iterate;                     // last multipliers and slacks (a prefix of the rows and cones)
  std::vector<Mat33> z0;                     // unconstrained chain optimum (fixed ends included)
  bool chain_stale = true;                   // z0, qp.P_diag, qp.P_up, qp.x0 and keys to be (re)computed
};

std::shared_ptr<DualCache> CadmmSolver::Impl::copy_dual_cache(const std::shared_ptr<DualCache>& c) {
  return c ? std::make_shared<DualCache>(*c) : nullptr;
}

void CadmmSolver::Impl::split_dual_cache(int segment) {
  if (!refinement.cache) return;
  DualCache& dc = *refinement.cache;
  DualCache out;
  std::vector<int> group_map(dc.qp.groups.size(), -1);
  // The kept group of `g`, now at segment `seg`.
  const auto regroup = [&](int g, int seg) {
    int& to = group_map[static_cast<std::size_t>(g)];
    if (to < 0) {
      to = static_cast<int>(out.qp.groups.size());
      KnotQpGroup grp = dc.qp.groups[static_cast<std::size_t>(g)];
      grp.segment = seg;
      out.qp.groups.push_back(grp);
    }
    return to;
  };
  // Multipliers exist for a prefix of the rows and of the cones (those of the last solve); the
  // kept ones keep their order, so they stay a prefix. They warm the next cold start (the
  // slacks, which depend on the moved knots, are not kept).
  std::vector<double> lambda;
  for (std::size_t r = 0; r < dc.qp.rows.size(); ++r) {
    RowTag tag = dc.row_tags[r];
    if (tag.segment == segment) continue;
    if (tag.segment > segment) ++tag.segment;
    KnotQpRow row = dc.qp.rows[r];
    row.group = regroup(row.group, tag.segment);
    if (static_cast<Eigen::Index>(r) < dc.iterate.lambda.size()) lambda.push_back(dc.iterate.lambda(static_cast<Eigen::Index>(r)));
    out.qp.rows.push_back(row);
    out.row_tags.push_back(tag);
  }
  for (std::size_t c = 0; c < dc.qp.cones.size(); ++c) {
    RowTag tag = dc.cone_tags[c];
    if (tag.segment == segment) continue;
    if (tag.segment > segment) ++tag.segment;
    KnotQpCone cone = dc.qp.cones[c];
    cone.group = regroup(cone.group, tag.segment);
    if (c < dc.iterate.cone_z.size()) out.iterate.cone_z.push_back(dc.iterate.cone_z[c]);
    out.qp.cones.push_back(cone);
    out.cone_tags.push_back(tag);
  }
  out.iterate.lambda = Eigen::Map<const Eigen::VectorXd>(lambda.data(), static_cast<Eigen::Index>(lambda.size()));
  out.chain_stale = true;  // the keys too: prepare_dual_chain() rebuilds them from the tags
  dc = std::move(out);
}

// The refinement's working set: the rows and balls of the knot QP, added once each (by key) with
// their groups, warm multipliers and bounds (fixed knots on the bound's side).
class CadmmSolver::Impl::WorkingSet {
 public:
  WorkingSet(Impl& impl, DualCache& dc)
    : I(impl), dc(dc), n(impl.N()), K(impl.st.samples_per_segment) {}
  std::size_t size() const { return dc.qp.rows.size() + dc.qp.cones.size(); }

  // Rows and balls of the trajectory through `knots`: in the first pass those within (near_c,
  // near_b) of their bound or with a positive ADMM multiplier; in the cutting-plane passes the
  // violated ones. Each segment's picks are found in parallel, then added in segment order (the
  // order of a serial pass, so that the working set does not depend on the thread count).
  void collect(const std::vector<Mat33>& knots, bool first) {
    const double near_c = first ? I.st.stop.refine_near_corridor : 0.0, near_b = first ? I.st.stop.refine_near_limit : 0.0;
    std::vector<std::vector<Pick>> picks(static_cast<std::size_t>(n));
    I.for_each_segment([&](int i) {
      const SegmentModel& m = I.models[i];
      const NormalizedCorridor& nc = I.corridors[m.corridor];
      const SegmentData& d = I.data[i];
      Mat63 Zi;
      Zi << knots[i], knots[i + 1];
      const Mat63 C = m.Bminv * Zi;
      const MatX g = (m.Pp * C) * nc.A.transpose();
      std::array<MatK3, kNumBallFamilies> x;
      for (int f = 0; f < kNumBallFamilies; ++f) x[f] = m.Pb[f] * C;
      std::vector<Pick>& out = picks[static_cast<std::size_t>(i)];
      for (int k = 0; k < K; ++k) {
        // Rows of the fixed start and goal states alone (positions, and derivatives r <= 2).
        const bool fixed = (i == 0 && k == 0) || (i == n - 1 && k == K - 1);
        if (!fixed)
          for (Eigen::Index r = 0; r < g.cols(); ++r) {
            const double lambda0 = first ? I.info.rho.corridor * d.wc(k, r) : 0.0;
            if (lambda0 > 0 || g(k, r) > nc.b_posed(r) - near_c)
              out.push_back({k, kCorridorKind, static_cast<int>(r), lambda0, Eigen::Vector3d::Zero()});
          }
        for (int f = 0; f < kNumBallFamilies; ++f) {
          // Derivatives r <= 2 are continuous: at sample 0 of segment i > 0 they are those at the
          // last sample of segment i - 1.
          if (kBallFamilies[f].derivative <= 2 && (fixed || (k == 0 && i > 0))) continue;
          const Eigen::RowVector3d xk = x[f].row(k), w = d.ball[f].w.row(k);
          const double s = xk.norm();
          if (!(s > 0)) continue;
          const bool active = first && w.dot(xk) > 0;  // a positive ADMM multiplier along the trajectory
          if (active || s > (1.0 - near_b) * I.radius_posed[f])
            out.push_back({k, ball_kind(f), 0, 0.0,
                           first ? Eigen::Vector3d(I.info.rho.*kBallFamilies[f].rho * w.transpose()) : Eigen::Vector3d::Zero()});
        }
      }
    });
    for (int i = 0; i < n; ++i)
      for (const Pick& p : picks[static_cast<std::size_t>(i)]) {
        if (p.kind == kCorridorKind) {
          const NormalizedCorridor& nc = I.corridors[I.models[i].corridor];
          add_row(i, p.k, p.index, nc.A.row(p.index).transpose(), nc.b_posed(p.index), p.lambda0);
        } else {
          add_cone(i, p.k, p.kind, I.radius_posed[p.kind - 1], p.y0);
        }
      }
  }

 private:
  // A row (kind kCorridorKind, face `index`, warm multiplier lambda0) or ball (kind, warm y0) of
  // segment i's sample k that collect() adds.
  struct Pick {
    int k, kind, index;
    double lambda0;
    Eigen::Vector3d y0;
  };
  // The (segment, sample, kind) group of a new row or cone: its basis weights on the two knots
  // (a_r on knot i and knot i+1 is wl d', wr d'; rows p, v, a; columns axes), and wl, wr with the
  // fixed knots' entries kept, for their share of the bound.
  struct Weights {
    Eigen::Vector3d wl, wr;
    int group;
  };
  // (wl, wr are computed only where they are used: a new group, or the chain's end segments,
  // whose fixed knots' share fixed_part() takes.)
  Weights group_of(int i, int k, int kind) {
    int& g = dc.keys.group(i, k, kind);
    const bool fresh = g < 0;
    if (fresh) g = static_cast<int>(dc.qp.groups.size());
    Weights out{Eigen::Vector3d::Zero(), Eigen::Vector3d::Zero(), g};
    if (!fresh && i > 0 && i < n - 1) return out;
    const SegmentModel& m = I.models[i];
    const MatK6& P = kind == kCorridorKind ? m.Pp : m.Pb[kind - 1];
    const Basis w = P.row(k) * m.Bminv;
    out.wl = w.head<3>().transpose();
    out.wr = w.tail<3>().transpose();
    if (fresh) {
      KnotQpGroup grp;
      grp.segment = i;
      if (i > 0) grp.wl = out.wl;
      if (i < n - 1) grp.wr = out.wr;
      dc.qp.groups.push_back(grp);
    }
    return out;
  }
  // The fixed knots' (the chain's ends) share of the group's u.
  Eigen::Vector3d fixed_part(int i, const Weights& w) const {
    Eigen::Vector3d u = Eigen::Vector3d::Zero();
    if (i == 0) u += I.z_start.topRows<3>().transpose() * w.wl;
    if (i == n - 1) u += I.z_goal.topRows<3>().transpose() * w.wr;
    return u;
  }
  void add_row(int i, int k, int index, const Eigen::Vector3d& dir, double beta, double lambda0) {
    int& at = dc.keys.slot(i, k, kCorridorKind, index);
    if (at >= 0) return;
    at = static_cast<int>(dc.qp.rows.size());
    const Weights w = group_of(i, k, kCorridorKind);
    KnotQpRow r;
    r.direction = dir;
    r.beta = beta - dir.dot(fixed_part(i, w));  // fixed knots move to the bound's side
    r.warm = std::max(0.0, lambda0);
    r.group = w.group;
    dc.qp.rows.push_back(r);
    dc.row_tags.push_back({i, k, index, kCorridorKind});
  }
  void add_cone(int i, int k, int kind, double radius, const Eigen::Vector3d& y0) {
    int& at = dc.keys.slot(i, k, kind, 0);
    if (at >= 0) return;
    at = static_cast<int>(dc.qp.cones.size());
    const Weights w = group_of(i, k, kind);
    KnotQpCone c;
    c.radius = radius;
    c.fixed = fixed_part(i, w);
    c.warm = y0;
    c.group = w.group;
    dc.qp.cones.push_back(c);
    dc.cone_tags.push_back({i, k, 0, kind});
  }

  Impl& I;
  DualCache& dc;
  const int n, K;
};

void CadmmSolver::Impl::prepare_dual_chain() {
  const int n = N();
  if (!refinement.cache) refinement.cache = std::make_shared<DualCache>();
  if (refinement.cache->chain_stale) {
    DualCache& dc = *refinement.cache;
    dc.chain_stale = false;
    // z0: the unconstrained chain optimum (its end entries are the fixed knots; the rows see only
    // interior knots, as their fixed-knot parts are on their bound's side).
    dc.z0 = chain_minimizer(std::vector<Mat33>(n + 1, Mat33::Zero()), chain_factor());
    dc.qp.n = n;
    dc.qp.P_diag.assign(n + 1, Mat9::Zero());
    dc.qp.P_up.assign(n + 1, Mat9::Zero());
    dc.qp.x0.assign(n + 1, Vec9::Zero());
    for (int j = 1; j < n; ++j) {
      dc.qp.P_diag[j] = per_axis(2.0 * (models[j - 1].H.bottomRightCorner<3, 3>() + models[j].H.topLeftCorner<3, 3>()));
      if (j + 1 < n) dc.qp.P_up[j] = per_axis(2.0 * models[j].H.topRightCorner<3, 3>());
      dc.qp.x0[j] = vec(dc.z0[j]);
    }
    // The keys, laid out by the chain's corridors, of the rows and cones kept (after a split).
    std::vector<int> faces(static_cast<std::size_t>(n));
    for (int i = 0; i < n; ++i) faces[static_cast<std::size_t>(i)] = static_cast<int>(corridors[models[i].corridor].A.rows());
    dc.keys.build(faces, st.samples_per_segment);
    for (std::size_t r = 0; r < dc.row_tags.size(); ++r) {
      const RowTag& t = dc.row_tags[r];
      dc.keys.slot(t.segment, t.sample, kCorridorKind, t.index) = static_cast<int>(r);
      dc.keys.group(t.segment, t.sample, kCorridorKind) = dc.qp.rows[r].group;
    }
    for (std::size_t c = 0; c < dc.cone_tags.size(); ++c) {
      const RowTag& t = dc.cone_tags[c];
      dc.keys.slot(t.segment, t.sample, t.kind, 0) = static_cast<int>(c);
      dc.keys.group(t.segment, t.sample, t.kind) = dc.qp.cones[c].group;
    }
  }
}

bool CadmmSolver::Impl::refine_multipliers(const Candidate& rebuilt, Candidate& primal, Multipliers& lam) {
  const int n = N();
  if (n < 2) return false;
  prepare_dual_chain();
  DualCache& dc = *refinement.cache;
  WorkingSet set(*this, dc);
  set.collect(rebuilt.knots, true);
  // Cutting planes: solve the QP on the set, add the rows its solution violates (the chain's low
  // modes let it move metres for little energy where no row holds it), solve again from there.
  // Each round can only raise the bound.
  std::vector<Vec9> x(n + 1, Vec9::Zero());
  for (int j = 0; j <= n; ++j) x[j] = vec(rebuilt.knots[j]);
  std::vector<Mat33> knots = rebuilt.knots;
  // A round that is not the last only needs the QP's solution, to find the violated rows: it
  // stops at `loose`. Once that violates nothing, it is continued to `tol`, relative to its own
  // energy (the working set's optimum; the rebuilt trajectory's energy, the rounds' scale, can be
  // tens of times larger at an early refinement), and checked again: a loose interior iterate can
  // satisfy rows that the working set's optimum violates, and only a set whose optimum violates
  // nothing is closed (its bound the sampled problem's optimum, so none later can raise it).
  const double tol = st.stop.polish ? std::min(st.stop.refine_tolerance, kPolishTolerance) : st.stop.refine_tolerance;
  const double loose = std::max(tol, kRoundTolerance);
  const double scale = std::abs(rebuilt.energy);
  KnotQpSettings qs;
  qs.max_iterations = st.stop.refine_iterations;
  // A large QP's loops run on a spinning team in the solver's arena (spin_team.hpp): the caller
  // and one helper per further thread of the arena, each loop shared only where that has been
  // faster.
  const int helpers = st.num_threads == 1 ? 0 : arena.p->max_concurrency() - 1;
  SpinTeam* team = nullptr;
  if (helpers > 0)
    qs.parallel_for = [&team, helpers](int count, const std::function<void(int, int)>& body) {
      team->parallel_for(count, helpers + 1, body);
    };
  const auto solve_qp = [&]() {
    // (The interior point calls parallel_for only where knot_qp_parallel holds.)
    if (helpers <= 0 || !knot_qp_parallel(dc.qp)) return solve_knot_qp(dc.qp, qs, x, dc.iterate);
    SpinTeam crew;
    team = &crew;
    KnotQpInfo qi;
    arena.p->execute([&] {
      tbb::task_group helpers_group;
      for (int h = 0; h < helpers; ++h) helpers_group.run([&crew] { crew.serve(); });
      try {
        qi = solve_knot_qp(dc.qp, qs, x, dc.iterate);
      } catch (...) {  // (an allocation failure) the helpers leave before the error does
        crew.stop();
        helpers_group.wait();
        throw;
      }
      crew.stop();
      helpers_group.wait();
    });
    team = nullptr;
    return qi;
  };
  const auto solve_round = [&](double tolerance, double energy_scale, bool resume) {
    qs.tolerance = tolerance;
    qs.energy_scale = energy_scale;
    qs.resume = resume;
    const KnotQpInfo qi = solve_qp();
    for (int j = 1; j < n; ++j) vec(knots[j]) = x[j];
    ++info.refine_rounds;
    info.refine_iterations += qi.iterations;
    refinement.infeasible = qi.status == KnotQpStatus::infeasible;
    if (!refinement.infeasible) set.collect(knots, false);
    return qi.solved();
  };
  for (int round = 0; round < st.stop.refine_rounds; ++round) {
    const std::size_t size = set.size();
    if (static_cast<int>(size) > st.stop.refine_max_rows) {
      refinement.cache.reset();
      return false;
    }
    const bool last = round + 1 == st.stop.refine_rounds;
    bool converged = solve_round(last ? tol : loose, scale, false);
    if (refinement.infeasible) break;  // a subset of the sampled rows: the sampled problem is infeasible too
    if (set.size() != size) continue;  // rows violated: the next round adds them
    Candidate qp;
    qp.knots = knots;
    evaluate_candidate(qp);
    const double optimum = std::isfinite(qp.energy) ? std::min(scale, std::abs(qp.energy)) : scale;
    if (loose > tol || optimum < scale) {
      converged = solve_round(tol, optimum, true);
      if (refinement.infeasible) break;
      if (set.size() != size) continue;
    }
    refinement.closed = true;
    refinement.exact = converged;
    break;
  }
  info.refine_rows = static_cast<int>(set.size());
  primal.knots = knots;
  lam = multipliers_of(dc);
  info.infeasible = refinement.infeasible;
  if (refinement.infeasible) dc.iterate = KnotQpIterate{};  // diverged along the certificate: no warm start after a split
  ++info.refinements;
  return true;
}

Multipliers CadmmSolver::Impl::multipliers_of(const DualCache& dc) {
  const int n = N();
  const int K = st.samples_per_segment;
  Multipliers lam;
  // The refinement's multipliers in the solver's layout (each segment's allocated in parallel).
  lam.resize(n);
  for_each_segment([&](int i) {
    lam.corridor[i].setZero(K, data[i].wc.cols());
    for (auto& b : lam.ball) b[i].setZero(K, 3);
  });
  for (Eigen::Index r = 0; r < dc.iterate.lambda.size(); ++r) {
    const RowTag& tag = dc.row_tags[static_cast<std::size_t>(r)];
    lam.corridor[tag.segment](tag.sample, tag.index) += dc.iterate.lambda(r);
  }
  for (std::size_t c = 0; c < dc.iterate.cone_z.size(); ++c) {
    const RowTag& tag = dc.cone_tags[c];
    lam.ball[tag.kind - 1][tag.segment].row(tag.sample) += dc.iterate.cone_z[c].tail<3>().transpose();
  }
  return lam;
}

}  // namespace atrs
