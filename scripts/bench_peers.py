#!/usr/bin/python3
"""cvxopt's cone QP solver on the cone QPs written by atrs_bench_peers, merged with its ATRS and
Ipopt results into one markdown table (docs/BENCHMARKS.md, "Peers").

    /usr/bin/python3 scripts/bench_peers.py OUT_DIR [--repeats R] [--tol 1e-8] [--kktsolver NAME]

OUT_DIR is atrs_bench_peers' output directory: OUT_DIR/atrs_ipopt.csv (one row per instance) and
OUT_DIR/SET_INDEX.json (the instance's sampled problem as P, q, G, h, dims, A, b: see the header
comment of bench/bench_peers.cpp). Each QP is solved by cvxopt.solvers.coneqp with feastol,
abstol and reltol at --tol; only the coneqp call is timed (best of R, default 1; building the
cvxopt matrices from the JSON is not counted). kktsolver defaults to cvxopt's own choice for
problems with second-order cones ('chol').

The energy compared is cvxopt's primal objective 1/2 x'Px + q'x plus the file's
objective_constant (0: the objective is exactly the jerk energy), against ATRS's energy J.
Writes OUT_DIR/peers.csv (every instance, all three solvers) and prints per set: N median, the
median ms of each solver, the ratio of each peer's median to ATRS's, each peer's largest
|J_peer - J_ATRS| / J_ATRS and how many instances each solver solved (ATRS: success; Ipopt:
Solve_Succeeded or acceptable; cvxopt: status "optimal"), then every instance on which a peer
differs from ATRS by more than 1e-6 or did not report success.
"""
import argparse
import csv
import json
import os
import statistics
import sys
import time

import cvxopt
from cvxopt import matrix, spmatrix, solvers


def sparse(t):
    """0-based triplets {"size": [rows, cols], "i", "j", "v"} as a cvxopt spmatrix."""
    rows, cols = t["size"]
    return spmatrix([float(x) for x in t["v"]], t["i"], t["j"], (rows, cols))


def column(values):
    return matrix([float(x) for x in values], (len(values), 1))


def solve(path, repeats, tol, kktsolver):
    """Solves one instance's QP; returns (record, QP file contents)."""
    with open(path) as f:
        doc = json.load(f)
    qp = doc["qp"]
    P, G, A = sparse(qp["P"]), sparse(qp["G"]), sparse(qp["A"])
    q, h, b = column(qp["q"]), column(qp["h"]), column(qp["b"])
    dims = {"l": qp["dims"]["l"], "q": list(qp["dims"]["q"]), "s": list(qp["dims"]["s"])}
    options = {"show_progress": False, "feastol": tol, "abstol": tol, "reltol": tol, "maxiters": 200}
    best, sol = float("inf"), None
    for _ in range(repeats):
        t0 = time.perf_counter()
        sol = solvers.coneqp(P, q, G, h, dims, A, b, kktsolver=kktsolver, options=options)
        best = min(best, time.perf_counter() - t0)
    x = sol["x"]
    # The objective recomputed from x (P is symmetric, both triangles stored): a check on the
    # value cvxopt reports.
    recomputed = 0.5 * (x.T * (P * x))[0] + (q.T * x)[0] + qp["objective_constant"]
    return {
        "set": doc["set"],
        "index": int(doc["index"]),
        "cvxopt_status": sol["status"],
        "cvxopt_iterations": sol["iterations"],
        "cvxopt_ms": 1e3 * best,
        "cvxopt_energy": sol["primal objective"] + qp["objective_constant"],
        "cvxopt_energy_recomputed": recomputed,
        "cvxopt_primal_infeasibility": sol["primal infeasibility"],
    }


def rel(a, b):
    return (a - b) / b


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("out_dir")
    ap.add_argument("--repeats", type=int, default=1)
    ap.add_argument("--tol", type=float, default=1e-8)
    ap.add_argument("--kktsolver", default=None)
    args = ap.parse_args()

    with open(os.path.join(args.out_dir, "atrs_ipopt.csv")) as f:
        rows = list(csv.DictReader(f))
    sets = list(dict.fromkeys(r["set"] for r in rows))  # in the C++ bench's order
    merged = []
    for r in rows:
        path = os.path.join(args.out_dir, f"{r['set']}_{r['index']}.json")
        c = solve(path, max(1, args.repeats), args.tol, args.kktsolver)
        m = dict(r)
        m.update({k: v for k, v in c.items() if k not in ("set", "index")})
        J = float(r["atrs_energy"])
        m["ipopt_rel"] = rel(float(r["ipopt_energy"]), J)
        m["cvxopt_rel"] = rel(c["cvxopt_energy"], J)
        merged.append(m)
        print(f"{r['set']} {r['index']}: N={r['segments']} cvxopt {c['cvxopt_ms']:.1f} ms "
              f"{c['cvxopt_status']} ({c['cvxopt_iterations']} it) J {c['cvxopt_energy']:.10g} "
              f"rel {m['cvxopt_rel']:+.2e} (Ipopt {m['ipopt_rel']:+.2e})", file=sys.stderr)

    with open(os.path.join(args.out_dir, "peers.csv"), "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(merged[0].keys()))
        w.writeheader()
        w.writerows(merged)

    print(f"cvxopt {cvxopt.__version__}, coneqp feastol = abstol = reltol = {args.tol:g}, "
          f"kktsolver {args.kktsolver or 'default'}; ms: medians (best of the repeats per instance)\n")
    print("| set | instances | N median | ATRS ms | Ipopt ms | cvxopt ms | Ipopt / ATRS | cvxopt / ATRS "
          "| max \\|dJ\\|/J Ipopt | max \\|dJ\\|/J cvxopt | solved ATRS / Ipopt / cvxopt |")
    print("|---|---|---|---|---|---|---|---|---|---|---|")
    for s in sets:
        g = [m for m in merged if m["set"] == s]
        med = lambda key: statistics.median(float(m[key]) for m in g)
        ta, ti, tc = med("atrs_ms"), med("ipopt_ms"), med("cvxopt_ms")
        di = max(abs(m["ipopt_rel"]) for m in g)
        dc = max(abs(m["cvxopt_rel"]) for m in g)
        solved = (sum(m["atrs_success"] == "1" for m in g), sum(m["ipopt_ok"] == "1" for m in g),
                  sum(m["cvxopt_status"] == "optimal" for m in g))
        print(f"| {s} | {len(g)} | {statistics.median(int(m['segments']) for m in g):g} | {ta:.2f} | "
              f"{ti:.1f} | {tc:.1f} | {ti / ta:.0f}x | {tc / ta:.0f}x | {di:.1e} | {dc:.1e} "
              f"| {'/'.join(map(str, solved))} of {len(g)} |")
    odd = [m for m in merged if max(abs(m["ipopt_rel"]), abs(m["cvxopt_rel"])) > 1e-6
           or m["atrs_success"] != "1" or m["ipopt_ok"] != "1" or m["cvxopt_status"] != "optimal"]
    if odd:
        print("\nInstances with a peer more than 1e-6 from ATRS or a solver not reporting success "
              "(dJ/J = (J_peer - J_ATRS) / J_ATRS; cvxopt's primal infeasibility in brackets):\n")
        for m in odd:
            print(f"- {m['set']} #{m['index']} (N = {m['segments']}): ATRS {m['atrs_status']}, "
                  f"{'polished' if m['atrs_refined'] == '1' else 'ADMM trajectory'}, J {float(m['atrs_energy']):.8g} "
                  f"(bound {float(m['atrs_lower_bound']):.8g}); Ipopt {m['ipopt_status']} dJ/J "
                  f"{m['ipopt_rel']:+.1e}; cvxopt {m['cvxopt_status']} ({m['cvxopt_iterations']} it, "
                  f"[{float(m['cvxopt_primal_infeasibility']):.0e}]) dJ/J {m['cvxopt_rel']:+.1e}")


if __name__ == "__main__":
    main()
