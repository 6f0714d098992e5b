// How much a split perturbs a converged chain: solve, split the middle segment at its arc-length
// midpoint (no inflation) with the neutral time ratio (split_time_fraction) and with 0.5, and
// count the iterations to re-converge. Prints a markdown table.
//   atrs_bench_split PROBLEMS.json [COUNT]
// The one-split oracle (what a re-splitting policy can gain at most with one split): for each
// instance, the fixed structure's iterations to the certified stop, and the best over every
// segment and eta in {0, 0.15, 0.3} of one split at iteration AT (arc-length midpoint, neutral
// time ratio), ADMM alone (CadmmSettings::admm_only(), the MDP's settings), cap 2000.
//   atrs_bench_split presplit PROBLEMS.json [COUNT]   (TOP with one segment split at setup)
//   atrs_bench_split null PROBLEMS.json [COUNT] [M]   (spread of TOP under tiny duration scalings)
//   atrs_bench_split landscape PROBLEMS.json [COUNT] [AT]   (CSV: observation and ratio per split)
//   atrs_bench_split oracle PROBLEMS.json [COUNT] [AT]   (ATRS_ORACLE_MAP=1: every segment x eta)
//   atrs_bench_split inflate PROBLEMS.json [COUNT] [ETA]   (CSV: TOP with one duration x (1 + ETA), no split)
//   atrs_bench_split greedy PROBLEMS.json [COUNT] [SPLITS]   (several splits: the greedy oracle)
//   atrs_bench_split retime PROBLEMS.json [COUNT] [ETA]   (a blind rule: segments 2-5 from each end
//                                                          lengthened by 1 + ETA, or split with ETA)
// Every mode takes its solver settings from the JSON file named by ATRS_SOLVER if set (default:
// CadmmSettings::admm_only(), the MDP's), always on one thread; the probe raises the cap to 20000.
#include <algorithm>
#include <cstdio>
#include <cstdlib>
#include <string>
#include <vector>

#include "atrs/rl/env.hpp"
#include "atrs/solver/cadmm.hpp"
#include "atrs/solver/json_io.hpp"

using namespace atrs;

namespace {

/// Iterations a failed run counts as in every mode but the probe (1.5 x the 2000 cap).
constexpr int kFailureCost = 3000;

/// The solver settings of every mode but the probe: the MDP's (CadmmSettings::admm_only()), or
/// the file named by ATRS_SOLVER (e.g. adaptive rho off, other stop settings); one thread.
CadmmSettings mode_settings() {
  CadmmSettings st = CadmmSettings::admm_only();
  if (const char* path = std::getenv("ATRS_SOLVER")) st = load_settings(path);
  st.num_threads = 1;
  return st;
}

struct Probe {
  double first_primal = 0;
  int extra = 0;
};

Probe probe(const Problem& pb, bool neutral, int* first) {
  CadmmSettings st = mode_settings();  // ADMM alone: a polished stop leaves the ADMM iterate unconverged
  st.max_iterations = 20000;
  st.check_interval = 1;  // the primal residual one iteration after the split, not at the last check
  CadmmSolver s(st);
  s.setup(pb);
  s.solve();
  *first = s.info().iterations;
  const int seg = s.num_segments() / 2;
  const double tr = neutral ? std::clamp(s.split_time_fraction(seg, 0.5), 0.1, 0.9) : 0.5;
  s.split({seg, 0.5, tr, 0.0});
  s.step(1);
  Probe p;
  p.first_primal = s.info().primal_residual;
  while (s.info().status == SolverStatus::unsolved && s.info().iterations < 40000) s.step(1);
  p.extra = s.info().iterations - *first;
  return p;
}

}  // namespace

int run_oracle(const std::vector<Problem>& set, int count, int at) {
  const CadmmSettings st = mode_settings();
  auto run = [&](const Problem& pb, int seg, double eta) {
    CadmmSolver s(st);
    s.setup(pb);
    s.step(at);
    if (seg >= 0 && s.info().status == SolverStatus::unsolved)
      s.split({seg, 0.5, std::clamp(s.split_time_fraction(seg, 0.5), 0.1, 0.9), eta});
    s.solve();
    const CadmmResult r = s.result();
    return r.success ? r.info.iterations : kFailureCost;
  };
  std::printf("| instance | N | TOP iterations | best one split: iterations (segment, eta) | ratio |\n|---|---|---|---|---|\n");
  double sum_top = 0, sum_best = 0;
  int improved = 0;
  for (int i = 0; i < count; ++i) {
    const Problem& pb = set[i];
    const int top = run(pb, -1, 0.0);
    int best = top, best_seg = -1;
    double best_eta = 0;
    for (int seg = 0; seg < pb.num_segments(); ++seg)
      for (double eta : {0.0, 0.15, 0.3}) {
        const int it = run(pb, seg, eta);
        if (it < best) best = it, best_seg = seg, best_eta = eta;
      }
    sum_top += top;
    sum_best += best;
    improved += best < 0.9 * top;
    std::printf("| %d | %d | %d | %d (%d, %.2f) | %.2f |\n", i, pb.num_segments(), top, best, best_seg, best_eta,
                static_cast<double>(best) / top);
    if (std::getenv("ATRS_ORACLE_MAP")) {  // the whole landscape: ratio per segment, eta 0 / 0.15 / 0.3
      for (double eta : {0.0, 0.15, 0.3}) {
        std::printf("|   eta %.2f: ", eta);
        for (int seg = 0; seg < pb.num_segments(); ++seg)
          std::printf("%.2f ", static_cast<double>(run(pb, seg, eta)) / top);
        std::printf("|\n");
      }
    }
    std::fflush(stdout);
  }
  std::printf("\nmean TOP %.0f, mean best one split %.0f, ratio of means %.2f; %d of %d improved by > 10 %%\n",
              sum_top / count, sum_best / count, sum_best / sum_top, improved, count);
  return 0;
}

// The landscape as CSV: for each instance, the env's observation of every segment at iteration AT
// and the iterations of one split there (midpoint, neutral time, eta 0 / 0.15 / 0.3) over TOP's.
int run_landscape(const std::vector<Problem>& set, int count, int at) {
  rl::EnvSettings env;
  env.solver = mode_settings();
  env.decision_interval = at;
  std::printf("instance,N,segment,eta,top,ratio");
  for (int k = 0; k < rl::kObsDim; ++k) std::printf(",o%d", k);
  std::printf(",corridor_multiplier,velocity_multiplier,acceleration_multiplier\n");
  for (int i = 0; i < count; ++i) {
    rl::ResplitEnv e(set[i], 0, env);
    if (e.done()) continue;
    const rl::Outcome top = e.continue_without_splits();
    const int n = e.num_segments();
    for (int seg = 0; seg < n; ++seg)
      for (double a3 : {-1.0, 0.5, 1.0}) {
        rl::ResplitEnv c(e);
        std::vector<rl::Action> act(static_cast<std::size_t>(n), rl::kNoSplitAction);
        act[static_cast<std::size_t>(seg)] = rl::Action{1.0f, 0.0f, 0.0f, static_cast<float>(a3)};
        if (!c.elected(act)) continue;
        c.step(act);
        const rl::Outcome o = c.continue_without_splits();
        const double cost = o.success ? o.iterations : kFailureCost;
        std::printf("%d,%d,%d,%.2f,%d,%.4f", i, n, seg, std::max(0.0, 0.3 * a3), top.iterations,
                    cost / std::max(1, top.success ? top.iterations : kFailureCost));
        for (float v : e.observations()[static_cast<std::size_t>(seg)]) std::printf(",%.4f", v);
        const SegmentMetrics& sm = e.solver().segment_metrics()[static_cast<std::size_t>(seg)];
        std::printf(",%.4e,%.4e,%.4e\n", sm.corridor_multiplier, sm.velocity_multiplier, sm.acceleration_multiplier);
      }
    std::fflush(stdout);
  }
  return 0;
}

// How sensitive the certified stop is to a change that should not matter: TOP's iterations when
// every duration is scaled by 1 + 0.002 k, k = 0..M-1 (at most 4.6 % longer: a slightly easier
// problem each time), as the ratio to k = 0. Its best-of-M is what an oracle that picks the best
// of M equivalent runs "gains" from the spread alone.
int run_null(const std::vector<Problem>& set, int count, int m) {
  const CadmmSettings st = mode_settings();
  double sum_top = 0, sum_best = 0, sum_med = 0;
  std::printf("| instance | N | TOP | min / median / max ratio over %d scalings |\n|---|---|---|---|\n", m);
  for (int i = 0; i < count; ++i) {
    std::vector<double> r;
    int top = 0;
    for (int k = 0; k < m; ++k) {
      Problem pb = set[i];
      for (auto& seg : pb.segments) seg.duration *= 1.0 + 0.002 * k;
      const CadmmResult res = solve_problem(pb, st);
      const int it = res.success ? res.info.iterations : kFailureCost;
      if (k == 0) top = it;
      r.push_back(static_cast<double>(it) / top);
    }
    std::sort(r.begin(), r.end());
    sum_top += top;
    sum_best += top * r.front();
    sum_med += top * r[r.size() / 2];
    std::printf("| %d | %d | %d | %.2f / %.2f / %.2f |\n", i, set[i].num_segments(), top, r.front(), r[r.size() / 2], r.back());
    std::fflush(stdout);
  }
  std::printf("\nratio of means: best of %d %.3f, median %.3f\n", m, sum_best / sum_top, sum_med / sum_top);
  return 0;
}

// Is a split costly in itself, or through its warm start? TOP on the problem as posed against TOP
// on the same problem with segment i split at setup (knot at the midpoint of the front-end piece,
// durations halved, same corridor): every segment of each instance, ratio of the iterations.
int run_presplit(const std::vector<Problem>& set, int count) {
  const CadmmSettings st = mode_settings();
  auto iters = [&](const Problem& pb) {
    const CadmmResult r = solve_problem(pb, st);
    return r.success ? r.info.iterations : kFailureCost;
  };
  double sum = 0;
  int n = 0;
  std::vector<double> all;
  for (int i = 0; i < count; ++i) {
    const Problem& pb = set[i];
    const int top = iters(pb);
    std::printf("| %d | %d | %d |", i, pb.num_segments(), top);
    for (int seg = 0; seg < pb.num_segments(); ++seg) {
      Problem q = pb;
      const Eigen::Vector3d mid = 0.5 * (pb.knots[seg] + pb.knots[seg + 1]);
      q.knots.insert(q.knots.begin() + seg + 1, mid);
      q.segments[seg].duration *= 0.5;
      q.segments.insert(q.segments.begin() + seg + 1, q.segments[seg]);
      const double r = static_cast<double>(iters(q)) / top;
      std::printf(" %.2f", r);
      sum += r;
      all.push_back(r);
      ++n;
    }
    std::printf(" |\n");
    std::fflush(stdout);
  }
  std::sort(all.begin(), all.end());
  std::printf("\nsplit at setup: mean ratio %.3f, median %.3f over %d splits\n", sum / n, all[all.size() / 2], n);
  return 0;
}

// Is a split's gain the split or its extra time? TOP on the problem as posed against TOP with one
// segment's duration scaled by 1 + eta and no split (the time an inflated split would add), every
// segment: CSV rows instance,N,segment,eta,top,ratio (failures count as kFailureCost, as in landscape).
int run_inflate(const std::vector<Problem>& set, int count, double eta) {
  const CadmmSettings st = mode_settings();
  auto iters = [&](const Problem& pb) {
    const CadmmResult r = solve_problem(pb, st);
    return r.success ? r.info.iterations : kFailureCost;
  };
  std::printf("instance,N,segment,eta,top,ratio\n");
  for (int i = 0; i < count; ++i) {
    const Problem& pb = set[i];
    const int top = iters(pb);
    for (int seg = 0; seg < pb.num_segments(); ++seg) {
      Problem q = pb;
      q.segments[seg].duration *= 1.0 + eta;
      std::printf("%d,%d,%d,%.2f,%d,%.4f\n", i, pb.num_segments(), seg, eta, top, static_cast<double>(iters(q)) / top);
    }
    std::fflush(stdout);
  }
  return 0;
}

// Can several splits beat the one-split ceiling? The greedy oracle: at iteration 20, the best
// split over every segment and eta in {0, 0.15, 0.3} (with the outcome known, as in `oracle`); if
// it beats not splitting, make it and search again one decision interval (20 iterations) later,
// up to SPLITS splits. Prints per instance TOP's iterations and those after each greedy split.
int run_greedy(const std::vector<Problem>& set, int count, int max_splits) {
  rl::EnvSettings env;
  env.solver = mode_settings();
  auto cost = [&](const rl::Outcome& o) { return o.success ? o.iterations : kFailureCost; };
  std::printf("| instance | N | TOP | after 1 / 2 / ... greedy splits |\n|---|---|---|---|\n");
  double sum_top = 0;
  std::vector<double> sum_after(static_cast<std::size_t>(max_splits), 0.0);
  for (int i = 0; i < count; ++i) {
    rl::ResplitEnv e(set[i], 0, env);
    const int top = e.done() ? e.outcome().iterations : cost(e.continue_without_splits());
    int current = top;
    std::printf("| %d | %d | %d |", i, set[i].num_segments(), top);
    for (int k = 0; k < max_splits; ++k) {
      if (!e.done()) {
        const int n = e.num_segments();
        std::vector<rl::Action> none(static_cast<std::size_t>(n), rl::kNoSplitAction), best_act;
        int best = current;
        for (int seg = 0; seg < n; ++seg)
          for (float a3 : {-1.0f, 0.5f, 1.0f}) {
            std::vector<rl::Action> act = none;
            act[static_cast<std::size_t>(seg)] = rl::Action{1.0f, 0.0f, 0.0f, a3};
            rl::ResplitEnv c(e);
            if (!c.elected(act)) continue;
            c.step(act);
            const int it = cost(c.continue_without_splits());
            if (it < best) best = it, best_act = act;
          }
        if (best_act.empty()) {
          e.step(none);  // no split pays now: look again one interval later
        } else {
          e.step(best_act);
          current = best;
        }
      }
      sum_after[static_cast<std::size_t>(k)] += current;
      std::printf(" %d", current);
    }
    sum_top += top;
    std::printf(" |\n");
    std::fflush(stdout);
  }
  std::printf("\nmean TOP %.0f; ratio of means after 1 .. %d greedy splits:", sum_top / count, max_splits);
  for (double v : sum_after) std::printf(" %.3f", v / sum_top);
  std::printf("\n");
  return 0;
}

// A blind re-timing rule against the same rule made of splits: the segments 2 to 5 from each end
// of the chain (where the start from rest and the stop at rest put most of the energy) have their
// durations scaled by 1 + eta at setup, no split; or are split one per decision interval (20
// iterations, as the MDP elects one split per step) at the arc-length midpoint, neutral time ratio,
// inflation eta. Prints per instance and in summary the iterations over TOP's (failures count as
// kFailureCost) and the trajectory's duration and energy over TOP's: a re-timing changes the
// problem, so its iterations are only comparable with the trajectory it buys.
int run_retime(const std::vector<Problem>& set, int count, double eta) {
  const CadmmSettings st = mode_settings();
  constexpr int kFirst = 2, kLast = 5, kInterval = 20;
  struct Run {
    int iterations;
    double duration, energy;
  };
  auto finish = [&](const CadmmResult& r) {
    return Run{r.success ? r.info.iterations : kFailureCost, r.trajectory.total_duration(), r.trajectory.energy()};
  };
  double top_sum = 0;
  double it_sum[2] = {0, 0}, dur[2] = {0, 0}, en[2] = {0, 0};
  int ok[2] = {0, 0};
  std::printf("| instance | N | TOP | lengthened: iterations, duration, energy / TOP | split: iterations, duration, energy / TOP |\n|---|---|---|---|---|\n");
  for (int i = 0; i < count; ++i) {
    const Problem& pb = set[i];
    const int n = pb.num_segments();
    std::vector<int> chosen;  // original indices, in the order they are split: 2, N-3, 3, N-4, ...
    for (int p = kFirst; p <= kLast; ++p)
      for (int seg : {p, n - 1 - p})
        if (seg >= 0 && seg < n && std::find(chosen.begin(), chosen.end(), seg) == chosen.end()) chosen.push_back(seg);
    const Run top = finish(solve_problem(pb, st));
    Problem q = pb;
    for (int seg : chosen) q.segments[static_cast<std::size_t>(seg)].duration *= 1.0 + eta;
    const CadmmResult lengthened = solve_problem(q, st);
    CadmmSolver s(st);
    s.setup(pb);
    std::vector<int> origin(static_cast<std::size_t>(n));  // original index of each current segment
    for (int k = 0; k < n; ++k) origin[static_cast<std::size_t>(k)] = k;
    for (int seg : chosen) {
      if (s.step(kInterval) != SolverStatus::unsolved) break;
      const int at = static_cast<int>(std::find(origin.begin(), origin.end(), seg) - origin.begin());
      s.split({at, 0.5, std::clamp(s.split_time_fraction(at, 0.5), 0.1, 0.9), eta});
      origin.insert(origin.begin() + at, -1);  // the two halves are not split again
      origin[static_cast<std::size_t>(at) + 1] = -1;
    }
    s.solve();
    const CadmmResult split = s.result();
    const Run run[2] = {finish(lengthened), finish(split)};
    top_sum += top.iterations;
    std::printf("| %d | %d | %d |", i, n, top.iterations);
    for (int v = 0; v < 2; ++v) {
      it_sum[v] += run[v].iterations;
      dur[v] += run[v].duration / top.duration;
      en[v] += run[v].energy / top.energy;
      ok[v] += (v == 0 ? lengthened : split).success;
      std::printf(" %.2f, %.3f, %.3f |", static_cast<double>(run[v].iterations) / top.iterations,
                  run[v].duration / top.duration, run[v].energy / top.energy);
    }
    std::printf("\n");
    std::fflush(stdout);
  }
  for (int v = 0; v < 2; ++v)
    std::printf("\n%s (eta %.2f, segments %d-%d from each end): iterations %.3f x TOP (ratio of means), "
                "duration %.3f x, energy %.3f x (means of ratios), %d / %d successful",
                v == 0 ? "lengthened" : "split", eta, kFirst, kLast, it_sum[v] / top_sum, dur[v] / count, en[v] / count,
                ok[v], count);
  std::printf("\n");
  return 0;
}

int main(int argc, char** argv) {
  const std::string mode = argc >= 3 ? argv[1] : "";
  if (mode == "greedy" || mode == "retime" || mode == "inflate" || mode == "presplit" || mode == "null" || mode == "landscape" ||
      mode == "oracle") {
    // Every mode: PROBLEMS.json [COUNT (20)] [its own number].
    const auto set = load_problem_set(argv[2]);
    const int count = std::min<int>(argc > 3 ? std::atoi(argv[3]) : 20, static_cast<int>(set.size()));
    const char* extra = argc > 4 ? argv[4] : nullptr;
    if (mode == "greedy") return run_greedy(set, count, extra ? std::atoi(extra) : 3);
    if (mode == "retime") return run_retime(set, count, extra ? std::atof(extra) : 0.3);
    if (mode == "inflate") return run_inflate(set, count, extra ? std::atof(extra) : 0.3);
    if (mode == "presplit") return run_presplit(set, count);
    if (mode == "null") return run_null(set, count, extra ? std::atoi(extra) : 24);
    if (mode == "landscape") return run_landscape(set, count, extra ? std::atoi(extra) : 20);
    return run_oracle(set, count, extra ? std::atoi(extra) : 20);
  }
  if (argc < 2) {
    std::fprintf(stderr, "usage: %s PROBLEMS.json [COUNT]\n", argv[0]);
    return 2;
  }
  const auto set = load_problem_set(argv[1]);
  const int count = std::min<int>(argc > 2 ? std::atoi(argv[2]) : 8, static_cast<int>(set.size()));
  std::printf("| instance | N | first solve | neutral time ratio: primal after 1 it / re-converge | r_t = 0.5: primal / re-converge |\n");
  std::printf("|---|---|---|---|---|\n");
  for (int i = 0; i < count; ++i) {
    int first = 0;
    const Probe a = probe(set[i], true, &first);
    const Probe b = probe(set[i], false, &first);
    std::printf("| %d | %d | %d | %.2e m / +%d | %.2e m / +%d |\n", i, set[i].num_segments(), first, a.first_primal, a.extra,
                b.first_primal, b.extra);
  }
  return 0;
}
