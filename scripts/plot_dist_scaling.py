#!/usr/bin/python3
"""Wall time of generate, evaluate and train against the number of ranks (scripts/bench_dist.sh's
scaling.csv), with the speed-up over one process. 1 rank = no launcher (the single-process path).

Usage: scripts/plot_dist_scaling.py runs/dist/scaling.csv docs/dist_scaling.png
"""
import csv
import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt


def main(path, out):
    rows = [r for r in csv.DictReader(open(path)) if r["binary"] == "new"]
    tasks = ["generate", "evaluate", "train"]
    fig, axes = plt.subplots(1, 2, figsize=(10, 4))
    for task in tasks:
        pts = sorted((int(r["ranks"]), float(r["wall_s"])) for r in rows if r["task"] == task and r["detail"].find("repeat") < 0)
        if not pts:
            continue
        ks = [k for k, _ in pts]
        ts = [t for _, t in pts]
        base = dict(pts).get(1, ts[0])
        axes[0].plot(ks, ts, "o-", label=task)
        axes[1].plot(ks, [base / t for t in ts], "o-", label=task)
    ks = sorted({int(r["ranks"]) for r in rows})
    axes[1].plot(ks, [min(k, 2) for k in ks], "k--", lw=0.8, label="cores of the machine (2)")
    for ax in axes:
        ax.set_xlabel("ranks (mpirun -np; 1 = single process)")
        ax.set_xticks(ks)
        ax.grid(alpha=0.3)
    axes[0].set_ylabel("wall time (s)")
    axes[0].set_title("wall time")
    axes[1].set_ylabel("speed-up over 1 process")
    axes[1].set_title("speed-up (ranks > 2 oversubscribe 2 cores)")
    axes[1].legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(out, dpi=110)
    print("wrote", out)


if __name__ == "__main__":
    if len(sys.argv) != 3:
        sys.exit(__doc__)
    main(sys.argv[1], sys.argv[2])
