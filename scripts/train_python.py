#!/usr/bin/python3
"""Trains a small re-splitting policy from Python (PyTorch, REINFORCE) over atrs.ResplitGymEnv and
plots its learning curve: an example of driving the environment from a Python RL loop.

  PYTHONPATH=build/python scripts/train_python.py [--updates 150] [--seed 0] [--out runs/train_python]
  (or, after `pip install .`, without PYTHONPATH)

Problems: the 8 bundled at-limit short chains (data/problems/perlin_0.2_short_limit.json), where a
split can save iterations, and 12 default-duration short chains (perlin_0.2_short.json), where
it cannot: the policy has to tell them apart.

Policy: at each decision step until its first split it picks one of N + 1 options, "split
segment i" or "no split", from a softmax over a per-segment score (an MLP of the segment's 16
observations) and a "no split" score (an MLP of the mean observation); at most one split per
episode. A split is at the arc-length midpoint with
inflation 0.3 (actions gate 1, ratio 0, bias 0, inflation 1). The return of an episode is the
fraction of the fixed structure's iterations it saves, (K_base - K) / K_base, minus 1 on failure;
the baseline is the running mean return on that problem. Greedy evaluation every 5 updates.

Writes OUT/log.csv (update, mean return, mean ATRS/TOP iterations, splits per episode, greedy
ratio) and OUT/curve.png; needs python3-torch and python3-matplotlib. The greedy ratio is measured
on the 20 training problems: this is an example of the loop, not a held-out evaluation
(atrs evaluate is).
"""
import argparse
import csv
import os
import sys
import time

import numpy as np

try:
    import torch
except ImportError:
    sys.exit("train_python.py: needs PyTorch (Debian: python3-torch)")
try:
    import atrs
except ImportError:
    sys.exit("train_python.py: cannot import atrs (pip install ., or PYTHONPATH=build/python)")


class Chooser(torch.nn.Module):
    def __init__(self, obs_dim: int, hidden: int = 32) -> None:
        super().__init__()
        self.segment = torch.nn.Sequential(torch.nn.Linear(obs_dim, hidden), torch.nn.Tanh(), torch.nn.Linear(hidden, 1))
        self.stay = torch.nn.Sequential(torch.nn.Linear(obs_dim, hidden), torch.nn.Tanh(), torch.nn.Linear(hidden, 1))
        with torch.no_grad():  # start by mostly not splitting
            self.stay[-1].bias.fill_(3.0)

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        """(N, obs_dim) -> (N + 1,) logits: split segment i, or (last) no split."""
        return torch.cat([self.segment(obs).squeeze(-1), self.stay(obs.mean(0, keepdim=True)).squeeze(-1)])


def actions_for(choice: int, n: int) -> np.ndarray:
    act = np.tile(np.float32([-1, 0, 0, -1]), (n, 1))
    if choice < n:
        act[choice] = [1, 0, 0, 1]
    return act


def episode(env, net, index, greedy, gen):
    obs, info = env.reset(options={"index": index})
    logps, splits, done = [], 0, False
    while not done:
        if splits:  # at most one split per episode: afterwards the chain is left alone
            obs, _, terminated, truncated, info = env.step(actions_for(obs.shape[0], obs.shape[0]))
            done = terminated or truncated
            continue
        x = torch.from_numpy(np.nan_to_num(obs, posinf=10.0, neginf=-10.0))
        logits = net(x)
        if greedy:
            with torch.no_grad():
                choice = int(torch.argmax(logits))
        else:
            dist = torch.distributions.Categorical(logits=logits)
            c = dist.sample(generator=gen) if "generator" in dist.sample.__code__.co_varnames else dist.sample()
            choice = int(c)
            logps.append(dist.log_prob(c))
        obs, _, terminated, truncated, info = env.step(actions_for(choice, obs.shape[0]))
        splits += info["split"] is not None
        done = terminated or truncated
    k_base = env.baseline_iterations(index)
    ret = (k_base - info["iterations"]) / k_base - (0.0 if info["success"] else 1.0)
    return ret, info["iterations"] / k_base, splits, logps


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    here = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "data", "problems")
    ap.add_argument("--updates", type=int, default=150)
    ap.add_argument("--lr", type=float, default=1e-2)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--out", default="runs/train_python")
    args = ap.parse_args()
    torch.manual_seed(args.seed)
    torch.set_num_threads(1)
    gen = torch.Generator().manual_seed(args.seed)
    problems = (atrs.load_problem_set(os.path.join(here, "perlin_0.2_short_limit.json")) +
                atrs.load_problem_set(os.path.join(here, "perlin_0.2_short.json"))[:12])
    env = atrs.ResplitGymEnv(problems)  # the MDP's solver settings; k_base: the fixed structure's iterations
    net = Chooser(atrs.OBS_DIM)
    opt = torch.optim.Adam(net.parameters(), lr=args.lr)
    baseline = np.zeros(len(problems))
    os.makedirs(args.out, exist_ok=True)
    rows = []
    t0 = time.time()
    for u in range(args.updates + 1):
        greedy = float("nan")
        if u % 5 == 0:
            ratios = [episode(env, net, i, True, gen)[1] for i in range(len(problems))]
            greedy = float(np.mean(ratios))
        if u == args.updates:
            rows.append([u, float("nan"), float("nan"), float("nan"), greedy])
            break
        loss, rets, its, sps = 0.0, [], [], []
        for i in range(len(problems)):
            ret, ratio, splits, logps = episode(env, net, i, False, gen)
            adv = ret - baseline[i] if u else 0.0
            baseline[i] = ret if u == 0 else 0.8 * baseline[i] + 0.2 * ret
            if logps:
                loss = loss - adv * torch.stack(logps).sum()
            rets.append(ret)
            its.append(ratio)
            sps.append(splits)
        if isinstance(loss, torch.Tensor):
            opt.zero_grad()
            (loss / len(problems)).backward()
            opt.step()
        rows.append([u, float(np.mean(rets)), float(np.mean(its)), float(np.mean(sps)), greedy])
        print(f"update {u:3d}: return {np.mean(rets):+.3f}, ATRS/TOP iterations {np.mean(its):.3f}, "
              f"splits/episode {np.mean(sps):.2f}" + ("" if np.isnan(greedy) else f", greedy {greedy:.3f}") +
              f" ({time.time() - t0:.0f} s)", flush=True)
    print(f"greedy ATRS/TOP mean iterations: {rows[0][4]:.3f} at the start, {rows[-1][4]:.3f} after "
          f"{args.updates} updates ({time.time() - t0:.0f} s)")
    with open(os.path.join(args.out, "log.csv"), "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["update", "mean_return", "iteration_ratio", "splits_per_episode", "greedy_iteration_ratio"])
        w.writerows(rows)
    torch.save(net.state_dict(), os.path.join(args.out, "chooser.pt"))

    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    r = np.array(rows, dtype=float)
    fig, ax = plt.subplots(1, 2, figsize=(10, 3.8))
    ax[0].plot(r[:, 0], r[:, 1], "o-", ms=3)
    ax[0].set_xlabel("update")
    ax[0].set_ylabel("mean return (fraction of K_base saved)")
    ax[1].plot(r[:, 0], r[:, 2], "o-", ms=3, label="sampled")
    m = ~np.isnan(r[:, 4])
    ax[1].plot(r[m, 0], r[m, 4], "s-", label="greedy")
    ax[1].axhline(1.0, color="k", lw=0.8, ls="--", label="fixed structure (TOP)")
    ax[1].set_xlabel("update")
    ax[1].set_ylabel("ATRS / TOP mean iterations")
    ax[1].legend()
    for a in ax:
        a.grid(alpha=0.3)
    fig.suptitle("REINFORCE over atrs.ResplitGymEnv, 8 at-limit + 12 default-duration short chains")
    fig.tight_layout()
    fig.savefig(os.path.join(args.out, "curve.png"), dpi=110)
    print(f"train_python.py: wrote {args.out}/log.csv and curve.png")


if __name__ == "__main__":
    main()
