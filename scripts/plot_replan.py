#!/usr/bin/python3
"""Plot an `atrs replan` run (paper Fig. 10(b)-(c)): the local trajectories of every cycle over the
map, pieces created by a re-split in colour, the executed trajectory on top; and the per-cycle
latency split by stage.

Reads DIR/route.json, DIR/map.pgm, DIR/local.json, DIR/executed.json, DIR/cycles.csv and
DIR/summary.json (docs/FORMATS.md, "Online replanning"). Needs numpy and matplotlib (Debian:
python3-numpy, python3-matplotlib; run with /usr/bin/python3 if another python3 comes first).

Usage:
  scripts/plot_replan.py runs/replan_A --out docs/replan_mapA.png [--title "Map A, rho = 0.2"]
"""
import argparse
import csv
import json
import os
import sys

try:
    import numpy as np
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.lines import Line2D
except ImportError as e:  # pragma: no cover
    print(f"plot_replan.py: error: {e} (need python3-numpy and python3-matplotlib; try /usr/bin/python3)",
          file=sys.stderr)
    sys.exit(2)

PROG = "plot_replan.py"


def fail(msg):
    print(f"{PROG}: error: {msg}", file=sys.stderr)
    sys.exit(2)


def load_json(path):
    try:
        with open(path) as f:
            return json.load(f)
    except (OSError, json.JSONDecodeError) as e:
        fail(f"{path}: {e}")


def read_pgm(path):
    with open(path, "rb") as f:
        data = f.read()
    parts = data.split(maxsplit=4)
    if parts[0] != b"P5":
        fail(f"{path}: not a binary PGM")
    w, h = int(parts[1]), int(parts[2])
    return np.frombuffer(parts[4][: w * h], dtype=np.uint8).reshape(h, w)


def sample_pieces(traj, per_piece=30):
    """Yield (xy array, piece index) for every piece of an atrs-trajectory/1 object."""
    for i, seg in enumerate(traj["segments"]):
        T = seg["duration"]
        c = np.array(seg["coeffs"])  # 3 x 6, increasing powers
        t = np.linspace(0.0, T, per_piece)
        pw = np.vstack([t ** k for k in range(6)])  # 6 x n
        yield (c @ pw).T, i


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("dir", help="output directory of atrs replan")
    ap.add_argument("--out", required=True, help="PNG to write")
    ap.add_argument("--title", default=None)
    ap.add_argument("--dpi", type=int, default=150)
    a = ap.parse_args()
    d = a.dir
    route = load_json(os.path.join(d, "route.json"))
    local = load_json(os.path.join(d, "local.json"))
    executed = load_json(os.path.join(d, "executed.json"))
    summary = load_json(os.path.join(d, "summary.json"))
    ms = route["map_slice"]
    img = read_pgm(os.path.join(d, ms["file"]))
    ox, oy = ms["origin"]
    res = ms["resolution"]
    extent = [ox, ox + res * ms["width"], oy, oy + res * ms["height"]]

    fig, (ax, axl) = plt.subplots(1, 2, figsize=(14, 6), gridspec_kw={"width_ratios": [1.6, 1]})
    ax.imshow(img, cmap="Greys", vmin=0, vmax=255, extent=extent, interpolation="nearest")
    pts = np.array(route["points"])
    ax.plot(pts[:, 0], pts[:, 1], "k--", lw=0.8, label="global route")
    for cyc in local["cycles"]:
        if "trajectory" not in cyc:
            continue
        split = cyc.get("piece_split", [])
        for xy, i in sample_pieces(cyc["trajectory"]):
            was_split = i < len(split) and split[i]
            ax.plot(xy[:, 0], xy[:, 1], color="tab:red" if was_split else "tab:blue",
                    lw=1.4 if was_split else 0.6, alpha=0.9 if was_split else 0.35, zorder=3 if was_split else 2)
        if not cyc["success"]:
            ax.plot(*cyc["start"][:2], "rx", ms=6)
    ex = np.vstack([xy for xy, _ in sample_pieces(executed, 10)])
    ax.plot(ex[:, 0], ex[:, 1], color="tab:green", lw=2.5, alpha=0.6, zorder=1)
    # Zoom on the travelled part of the route plus the last horizon.
    lo = ex[:, :2].min(axis=0) - summary["horizon_m"]
    hi = ex[:, :2].max(axis=0) + summary["horizon_m"]
    ax.set_xlim(max(lo[0], extent[0]), min(hi[0], extent[1]))
    ax.set_ylim(max(lo[1], extent[2]), min(hi[1], extent[3]))
    ax.set_aspect("equal")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.legend(handles=[Line2D([], [], color="k", ls="--", label="global route"),
                       Line2D([], [], color="tab:blue", label="local trajectory pieces"),
                       Line2D([], [], color="tab:red", label="pieces created by a re-split"),
                       Line2D([], [], color="tab:green", lw=2, label="executed")], loc="best", fontsize=8)
    ax.set_title(a.title or f"{summary['map']['kind']} seed {summary['map']['seed']}: "
                 f"{summary['cycles']} cycles, {summary['failed_cycles']} failed, {summary['splits']} splits")

    rows = list(csv.DictReader(open(os.path.join(d, "cycles.csv"))))
    c = np.array([int(r["cycle"]) for r in rows])
    bottom = np.zeros(len(rows))
    for key, label, col in [("astar_ms", "A* + shortening", "tab:gray"), ("corridor_ms", "corridors", "tab:orange"),
                            ("solve_ms", "solve", "tab:blue"), ("inference_ms", "inference", "tab:red")]:
        v = np.array([float(r[key]) for r in rows])
        axl.bar(c, v, bottom=bottom, color=col, label=label, width=0.9)
        bottom += v
    total = np.array([float(r["total_ms"]) for r in rows])
    axl.plot(c, total, "k.", ms=3, label="cycle total")
    axl.axhline(summary["latency_ms_median"], color="k", lw=0.8, ls="--",
                label=f"median {summary['latency_ms_median']:.1f} ms")
    axl.axhline(summary["latency_ms_p99"], color="k", lw=0.8, ls=":", label=f"p99 {summary['latency_ms_p99']:.1f} ms")
    axl.set_xlabel("cycle")
    axl.set_ylabel("latency (ms)")
    axl.legend(fontsize=8)
    axl.set_title(f"method {summary['method']}, horizon {summary['horizon_m']} m, period {summary['period_s']} s")
    fig.tight_layout()
    fig.savefig(a.out, dpi=a.dpi)
    print(f"{PROG}: wrote {a.out}")


if __name__ == "__main__":
    main()
