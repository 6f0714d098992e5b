#!/usr/bin/python3
"""Pictures of an `atrs evaluate` run (DIR/results.json, instances.csv, convergence.csv) as PNGs.

  scripts/plot_eval.py runs/eval --out docs/eval [--title T]

writes OUT_iterations.png (box plots of ADMM iterations per method and setting, the paper's
Fig. 8), OUT_ablation.png (mean iterations and success rate per method, the paper's Fig. 9) and,
when convergence.csv is present, OUT_convergence.png (max residual against iterations of one
instance for each method, split points marked by the segment count). Needs matplotlib (Debian:
python3-matplotlib; run with /usr/bin/python3 if another python3 comes first on PATH).
"""
import argparse
import collections
import csv
import json
import os
import sys

try:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
except ImportError as e:  # pragma: no cover
    sys.exit(f"plot_eval.py: {e} (install python3-matplotlib, run with /usr/bin/python3)")


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("dir")
    ap.add_argument("--out", required=True, help="prefix of the PNG files")
    ap.add_argument("--title", default="")
    args = ap.parse_args()
    with open(os.path.join(args.dir, "results.json")) as f:
        res = json.load(f)
    methods = list(res["methods"].keys())
    order = [m for m in ("top", "heuristic", "atrs-noinflation", "atrs") if m in methods]
    order += [m for m in methods if m not in order]
    its = collections.defaultdict(list)
    with open(os.path.join(args.dir, "instances.csv")) as f:
        for r in csv.DictReader(f):
            its[(r["group"], r["method"])].append(int(r["iterations"]))
    groups = sorted({g for g, _ in its})
    colors = {m: f"C{i}" for i, m in enumerate(order)}

    fig, ax = plt.subplots(figsize=(max(6, 0.42 * len(groups) * (len(order) + 1)), 4.5))
    pos, data, cols, ticks = [], [], [], []
    for gi, g in enumerate(groups):
        for mi, m in enumerate(order):
            pos.append(gi * (len(order) + 1) + mi)
            data.append(its.get((g, m), [0]))
            cols.append(colors[m])
        ticks.append(gi * (len(order) + 1) + (len(order) - 1) / 2)
    bp = ax.boxplot(data, positions=pos, widths=0.7, patch_artist=True, showfliers=True)
    for patch, c in zip(bp["boxes"], cols):
        patch.set_facecolor(c)
        patch.set_alpha(0.6)
    ax.set_xticks(ticks)
    ax.set_xticklabels(groups, rotation=15)
    ax.set_ylabel("ADMM iterations (failures at the cap)")
    ax.legend([plt.Rectangle((0, 0), 1, 1, color=colors[m], alpha=0.6) for m in order], order, loc="lower left", ncol=len(order), fontsize="small")
    ax.grid(axis="y", alpha=0.3)
    ax.set_title(args.title or "iterations per method and setting")
    fig.tight_layout()
    fig.savefig(args.out + "_iterations.png", dpi=110)
    plt.close(fig)

    fig, ax = plt.subplots(figsize=(6.5, 4))
    overall = [res["methods"][m]["overall"] for m in order]
    ax.bar(range(len(order)), [o["iterations_mean"] for o in overall], color=[colors[m] for m in order], alpha=0.7)
    ax.set_xticks(range(len(order)))
    ax.set_xticklabels(order)
    ax.set_ylabel("mean iterations (all settings)")
    ax2 = ax.twinx()
    ax2.plot(range(len(order)), [o["success_rate"] for o in overall], "ko-", label="success rate")
    ax2.set_ylim(0, 1.05)
    ax2.set_ylabel("success rate")
    ax2.legend(loc="upper right")
    ax.set_title(args.title or "ablation")
    fig.tight_layout()
    fig.savefig(args.out + "_ablation.png", dpi=110)
    plt.close(fig)

    conv = os.path.join(args.dir, "convergence.csv")
    if os.path.exists(conv):
        series = collections.defaultdict(list)
        with open(conv) as f:
            for r in csv.DictReader(f):
                series[r["method"]].append((int(r["iteration"]), float(r["max_eps"]), int(r["segments"])))
        fig, ax = plt.subplots(figsize=(7, 4))
        for m in order:
            s = series.get(m)
            if not s:
                continue
            ax.semilogy([p[0] for p in s], [max(p[1], 1e-12) for p in s], color=colors[m], label=m)
            for a, b in zip(s, s[1:]):
                if b[2] > a[2]:
                    ax.plot(b[0], max(b[1], 1e-12), "v", color=colors[m], ms=5)
        ax.set_xlabel("ADMM iterations")
        ax.set_ylabel("max segment residual eps_i")
        ax.legend()
        ax.grid(alpha=0.3)
        ax.set_title(args.title or "convergence of one instance (triangles: splits)")
        fig.tight_layout()
        fig.savefig(args.out + "_convergence.png", dpi=110)
        plt.close(fig)
    print(f"plot_eval.py: wrote {args.out}_*.png")


if __name__ == "__main__":
    main()
