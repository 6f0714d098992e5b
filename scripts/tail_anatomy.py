#!/usr/bin/python3
"""Where the fixed structure's iterations go when the ADMM runs alone (no polishing).

For each instance of a problem set, runs the solver with the MDP's settings (ADMM alone,
certified stop) and, as the reference optimum J*, the defaults (polishing: the certified
working-set QP solution). Prints per instance and in summary:
  - TOP's iterations, and which stopping criterion was met last: "gap" (the certified energy gap,
    (J^ - L) / L <= stop.gap_rel, 1 %) or "feasibility" (the rebuilt trajectory's sampled violation);
  - the first check at which the lower bound L is within 0.1 % of J* (the certificate's part);
  - the gap's slope over the last 20 % of the run, in % of J* per 100 iterations (where the gap is
    met last, the stop is the crossing of this curve with the 1 % threshold: a shallow slope makes
    the stop sensitive; the summary's median is over those runs);
  - the share of J* in the three segments at each end of the chain (the start from rest and the
    stop at rest), and the share of the ADMM iterate's excess energy |J_i - J*_i| there at half of
    TOP's iterations.

  PYTHONPATH=build/python scripts/tail_anatomy.py SET.json [--count 40] [--ends 3] [--csv OUT.csv]
"""
import argparse
import csv
import json
import sys

import numpy as np

try:
    import atrs
except ImportError:
    sys.exit("tail_anatomy.py: cannot import atrs (build it, then PYTHONPATH=build/python)")

def run(pb, settings, ends):
    n = pb.num_segments
    ref = atrs.Solver(atrs.default_settings_json())
    ref.setup(pb)
    ref.step(2000)
    if ref.info["status"] != "solved":
        return None
    j_star = ref.info["energy"]
    e_star = np.asarray(ref.trajectory().piece_energies)
    s = atrs.Solver(settings)
    s.setup(pb)
    rows = []  # (iteration, gap, violation, lower bound)
    status = "unsolved"
    while status == "unsolved":
        status = s.step(5)
        i = s.info
        rows.append((i["iterations"], i["relative_gap"], i["sample_violation"], i["lower_bound"]))
    top = rows[-1][0]
    gap_rel = json.loads(settings)["stop"]["gap_rel"]
    gap_last = max((r[0] for r in rows if r[1] > gap_rel), default=0)
    viol_last = max((r[0] for r in rows if r[2] > 1.0), default=0)
    bound_at = next((r[0] for r in rows if r[3] >= (1 - 1e-3) * j_star), None)
    tail = [r for r in rows if r[0] >= 0.8 * top]
    slope = (tail[0][1] - tail[-1][1]) / max(1, tail[-1][0] - tail[0][0]) * 100 * 100 if len(tail) > 1 else float("nan")
    half = atrs.Solver(settings)
    half.setup(pb)
    half.step(max(5, top // 2))
    excess = np.abs(np.asarray(half.trajectory().piece_energies) - e_star)
    end_idx = np.r_[0:min(ends, n), max(0, n - ends):n]
    end_idx = np.unique(end_idx)
    return dict(N=n, status=status, top=top, binding="gap" if gap_last >= viol_last else "feasibility",
                bound_within_0p1=bound_at, gap_slope=slope,
                energy_share_ends=float(e_star[end_idx].sum() / e_star.sum()),
                excess_share_ends=float(excess[end_idx].sum() / max(1e-300, excess.sum())),
                uniform_share=len(end_idx) / n)


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("set")
    ap.add_argument("--count", type=int, default=40)
    ap.add_argument("--ends", type=int, default=3, help="segments counted at each end")
    ap.add_argument("--csv", help="per-instance rows")
    a = ap.parse_args()
    if a.count < 1 or a.ends < 1:
        sys.exit("tail_anatomy.py: --count and --ends must be >= 1")
    try:
        probs = atrs.load_problem_set(a.set)[: a.count]
    except (ValueError, RuntimeError, OSError) as e:
        sys.exit(f"tail_anatomy.py: {e}")
    settings = atrs.admm_only_settings_json()
    out = []
    print("| instance | N | TOP | met last | L within 0.1 % of J* at | gap slope, % / 100 it. | J* share in ends | excess share in ends (uniform) |")
    print("|---|---|---|---|---|---|---|---|")
    for k, pb in enumerate(probs):
        r = run(pb, settings, a.ends)
        if r is None:
            print(f"| {k} | {pb.num_segments} | reference not solved | | | | | |")
            continue
        r["instance"] = k
        out.append(r)
        print(f"| {k} | {r['N']} | {r['top']} {'' if r['status'] == 'solved' else r['status']} | {r['binding']} | "
              f"{r['bound_within_0p1']} | {r['gap_slope']:.3f} | {r['energy_share_ends']:.2f} | "
              f"{r['excess_share_ends']:.2f} ({r['uniform_share']:.2f}) |", flush=True)
    if not out:
        sys.exit("tail_anatomy.py: no instance with a solved reference")
    med = lambda key, rows=out: float(np.median([r[key] for r in rows if r[key] is not None])) if rows else float("nan")
    gap_rows = [r for r in out if r["binding"] == "gap"]
    print(f"\n{len(out)} instances: the gap was met last on {len(gap_rows)} (median TOP {med('top', gap_rows):.0f}, "
          f"median gap slope {med('gap_slope', gap_rows):.3f} % per 100 iterations), feasibility on the others "
          f"(median TOP {med('top', [r for r in out if r['binding'] != 'gap']):.0f}); "
          f"L within 0.1 % of J* by iteration {med('bound_within_0p1'):.0f} (median); ends ({2 * a.ends} segments, "
          f"median uniform share {med('uniform_share'):.2f}) hold {med('energy_share_ends'):.2f} of J* and "
          f"{med('excess_share_ends'):.2f} of the excess at half time")
    if a.csv:
        with open(a.csv, "w", newline="") as f:
            w = csv.DictWriter(f, fieldnames=list(out[0].keys()))
            w.writeheader()
            w.writerows(out)


if __name__ == "__main__":
    main()
