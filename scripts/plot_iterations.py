#!/usr/bin/env python3
"""Iterations to the certified stop against the chain length N and against the chain's shortest
segment duration (docs/BENCHMARKS.md, "Iterations against N").

  scripts/plot_iterations.py --series "LABEL=a.csv,b.csv" [--series ...] --out DIR [--cap 2000]

Each CSV is written by `atrs_bench_stopping table --csv` (column `iterations`) or `evaluate --csv`
(column `stop_iterations`); both have `segments`, `min_duration` and `success`. Unsuccessful solves
are drawn at the cap as open markers. Writes DIR/iterations_vs_n.png and
DIR/iterations_vs_min_duration.png.
"""
import argparse
import csv
import os

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402


def load(paths):
    rows = []
    for p in paths:
        with open(p, newline="") as f:
            for r in csv.DictReader(f):
                it = r.get("iterations") or r.get("stop_iterations")
                rows.append((int(r["segments"]), float(r["min_duration"]), int(it), r["success"] in ("1", "true", "yes")))
    return rows


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--series", action="append", required=True, help="LABEL=csv[,csv...]")
    ap.add_argument("--out", required=True)
    ap.add_argument("--cap", type=int, default=2000)
    a = ap.parse_args()
    series = []
    for s in a.series:
        if "=" not in s:
            ap.error(f"--series {s!r}: expected LABEL=csv[,csv...]")
        label, files = s.split("=", 1)
        series.append((label, load(files.split(","))))
    os.makedirs(a.out, exist_ok=True)
    markers = ["o", "s", "^", "D", "v"]
    for col, name, xlabel, logx in [(0, "iterations_vs_n.png", "segments N", False),
                                    (1, "iterations_vs_min_duration.png", "shortest segment duration (s)", True)]:
        fig, ax = plt.subplots(figsize=(8, 6))
        for k, (label, rows) in enumerate(series):
            ok = [r for r in rows if r[3]]
            bad = [r for r in rows if not r[3]]
            c = f"C{k}"
            ax.scatter([r[col] for r in ok], [r[2] for r in ok], s=14, alpha=0.6, color=c, marker=markers[k % 5],
                       label=f"{label} ({len(ok)}/{len(rows)} solved)")
            if bad:
                ax.scatter([r[col] for r in bad], [a.cap for _ in bad], s=22, facecolors="none", edgecolors=c,
                           marker=markers[k % 5])
        if logx:
            ax.set_xscale("log")
        ax.set_xlabel(xlabel)
        ax.set_ylabel("iterations to the certified stop")
        ax.axhline(a.cap, color="0.6", lw=0.8, ls="--")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7, loc="upper center", bbox_to_anchor=(0.5, -0.14), ncol=2)
        fig.tight_layout()
        fig.savefig(os.path.join(a.out, name), dpi=120, bbox_inches="tight")
        plt.close(fig)
        print(os.path.join(a.out, name))


if __name__ == "__main__":
    main()
