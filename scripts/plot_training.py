#!/usr/bin/python3
"""Learning curves of an `atrs train` run (DIR/log.csv) as a PNG.

Four panels against training episodes: success rate and splits per episode; iterations of the trained policy relative to
the fixed structure on the same episodes (below 1 = fewer iterations than TOP); episode return;
critic and actor losses. Rows are per logged batch of episodes (columns: docs/FORMATS.md).

  scripts/plot_training.py runs/train/log.csv --out docs/training.png [--smooth 5] [--title T]
                           [--validation runs/train/validation.csv]

--validation adds the greedy actor's ratio on the validation chains at each checkpoint (atrs
train --validation) to the iterations panel, and marks best.pt's checkpoint.

Needs matplotlib (Debian: python3-matplotlib; run with /usr/bin/python3 if another python3 comes
first on PATH).
"""
import argparse
import csv
import sys

try:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
except ImportError as e:  # pragma: no cover
    sys.exit(f"plot_training.py: {e} (install python3-matplotlib, run with /usr/bin/python3)")


def smooth(v, k):
    if k <= 1:
        return v
    out = []
    for i in range(len(v)):
        w = v[max(0, i - k + 1): i + 1]
        out.append(sum(w) / len(w))
    return out


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("log")
    ap.add_argument("--out", required=True)
    ap.add_argument("--smooth", type=int, default=5, help="moving average over this many rows")
    ap.add_argument("--title", default="")
    ap.add_argument("--validation", help="DIR/validation.csv of the same run")
    args = ap.parse_args()
    with open(args.log) as f:
        rows = list(csv.DictReader(f))
    if not rows:
        sys.exit(f"plot_training.py: {args.log} has no rows yet")
    col = lambda k: [float(r[k]) for r in rows]
    ep = col("episodes")
    fig, ax = plt.subplots(2, 2, figsize=(11, 7), sharex=True)
    ax[0, 0].plot(ep, col("success_rate"), color="0.8", lw=0.8)
    ax[0, 0].plot(ep, smooth(col("success_rate"), args.smooth), color="C0")
    ax[0, 0].set_ylabel("success rate")
    ax[0, 0].set_ylim(0, 1.02)
    axs = ax[0, 0].twinx()  # what the policy does: splits per episode
    axs.plot(ep, smooth(col("splits_mean"), args.smooth), color="C5", label="splits / episode")
    axs.set_ylabel("splits per episode")
    axs.legend(loc="lower right")
    ax[0, 1].plot(ep, col("iteration_ratio"), color="0.8", lw=0.8)
    ax[0, 1].plot(ep, smooth(col("iteration_ratio"), args.smooth), color="C1")
    ax[0, 1].axhline(1.0, color="k", ls="--", lw=0.8, label="fixed structure (TOP)")
    if args.validation:
        with open(args.validation) as f:
            val = list(csv.DictReader(f))
        if val:
            vx = [float(r["episodes"]) for r in val]
            vy = [float(r["ratio"]) for r in val]
            ax[0, 1].plot(vx, vy, "o-", color="C6", ms=3, lw=1, label="greedy actor, validation chains")
            k = min(range(len(vy)), key=lambda i: (vy[i], i))
            ax[0, 1].plot([vx[k]], [vy[k]], "*", color="C6", ms=12, label=f"best.pt ({int(vx[k])} episodes)")
    ax[0, 1].set_ylabel("iterations / TOP iterations")
    ax[0, 1].legend(loc="upper right")
    ax[1, 0].plot(ep, col("reward_mean"), color="0.8", lw=0.8)
    ax[1, 0].plot(ep, smooth(col("reward_mean"), args.smooth), color="C2")
    ax[1, 0].set_ylabel("episode return (counterfactual credit: saving / K_base)")
    ax[1, 0].set_xlabel("episodes")
    ax[1, 1].semilogy(ep, [max(v, 1e-9) for v in col("critic_loss")], color="C3", label="critic loss")
    ax2 = ax[1, 1].twinx()
    ax2.plot(ep, col("actor_loss"), color="C4", label="actor loss (-Q)")
    ax[1, 1].set_ylabel("critic loss")
    ax2.set_ylabel("actor loss")
    ax[1, 1].set_xlabel("episodes")
    h1, l1 = ax[1, 1].get_legend_handles_labels()
    h2, l2 = ax2.get_legend_handles_labels()
    ax[1, 1].legend(h1 + h2, l1 + l2, loc="upper right")
    for a in ax.flat:
        a.grid(alpha=0.3)
    splits = col("splits_mean")
    fig.suptitle(args.title or f"{args.log}: {int(ep[-1])} episodes, last batch {splits[-1]:.2f} splits/episode")
    fig.tight_layout()
    fig.savefig(args.out, dpi=110)
    print(f"plot_training.py: wrote {args.out}")


if __name__ == "__main__":
    main()
