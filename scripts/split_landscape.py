#!/usr/bin/python3
"""What a split can gain, and whether the policy's observation predicts it.

Reads the CSVs of `atrs_bench_split landscape` (one row per instance, segment and eta: the
iterations with that split over TOP's, and the env's 11 observations of the segment) and prints:
  - the mean ratio over every split, and the share that saves more than 10 %;
  - the one-split oracle (best split per instance, ratio of the means);
  - simple rules on the observation (split the segment with the largest feature, or an end one);
  - a k-nearest-neighbour regressor on (observation, eta), each instance predicted from the others
    (leave one instance out): split where it predicts the lowest ratio, if below a threshold.
With --multipliers the k-NN also sees the segment's constraint multipliers (columns of the landscape
beyond the observation). With --inflate CSV (`atrs_bench_split inflate`: TOP with one duration scaled by 1 + eta, no split),
it compares each split with eta to lengthening the same segment by the same eta without a split.

  scripts/split_landscape.py LANDSCAPE.csv [...] [--inflate INFLATE.csv] [--second LANDSCAPE2.csv]
                             [--fit TRAIN_LANDSCAPE.csv ...] [--multipliers]
--fit: fit on other instances' landscapes (e.g. the training sets') instead of leave-one-out, with
the k-NN and with a small neural regressor (python3-torch: 2 x 64 ReLU, MSE on the log ratio,
Adam, 10 seeds averaged), and split where the prediction is lowest if below a threshold.
--second: a landscape of the same instances at another split iteration; prints the correlation of
the two (is a split's effect a property of the problem or of the solver's state?).
"""
import argparse
import collections

import numpy as np

MULT = ["corridor_multiplier", "velocity_multiplier", "acceleration_multiplier"]
OBS = ["log eps", "log ||y||", "Jbar", "slope", "T", "delta", "max eps", "max ||y||", "max Jbar", "mean eps", "N/Nmax"]


def load(path):
    """{(instance, segment, eta): (ratio, top, N, observation)}"""
    out = {}
    with open(path) as f:
        hdr = f.readline().strip().split(",")
        for line in f:
            v = line.strip().split(",")
            if len(v) != len(hdr):
                continue
            row = dict(zip(hdr, v))
            key = (int(row["instance"]), int(row["segment"]), round(float(row["eta"]), 2))
            obs = [float(row[f"o{k}"]) for k in range(11)] if "o0" in row else None
            if obs is not None and "corridor_multiplier" in row:  # diagnostics beyond the observation
                obs += [float(np.log10(1e-9 + float(row[c]))) for c in MULT]
            out[key] = (float(row["ratio"]), int(row["top"]), int(row["N"]), obs)
    return out


def by_instance(d):
    g = collections.defaultdict(dict)
    for (i, s, e), v in d.items():
        g[i][(s, e)] = v
    return g


def ratio_of_means(g, pick):
    """Mean iterations of a per-instance choice (None = no split) over TOP's."""
    num = den = 0.0
    for i, splits in g.items():
        top = next(iter(splits.values()))[1]
        k = pick(i, splits)
        num += (splits[k][0] if k is not None and k in splits else 1.0) * top
        den += top
    return num / den


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("landscape", nargs="+")
    ap.add_argument("--inflate")
    ap.add_argument("--second")
    ap.add_argument("--fit", nargs="+", help="landscapes of other instances to fit the predictors on")
    ap.add_argument("--multipliers", action="store_true",
                    help="k-NN also on the segment's constraint multipliers (landscape CSVs that have them)")
    a = ap.parse_args()
    d = {}
    for n, path in enumerate(a.landscape):  # several files: instances renumbered apart
        for (i, s, e), v in load(path).items():
            d[(i + 100000 * n, s, e)] = v
    g = by_instance(d)
    r = np.array([v[0] for v in d.values()])
    print(f"instances {len(g)}, splits {len(d)}: mean ratio {r.mean():.3f}, share saving > 10 % {np.mean(r < 0.9):.3f}")
    print(f"one-split oracle: {ratio_of_means(g, lambda i, s: min(s, key=lambda k: s[k][0])):.3f}")
    print("rules (ratio of means; 1.000 = TOP):")
    for eta in (0.0, 0.15, 0.3):
        for j in (0, 1, 2, 4):
            pick = lambda i, s, j=j, e=eta: max((k for k in s if k[1] == e), key=lambda k: s[k][3][j], default=None)
            print(f"  largest {OBS[j]:10s} eta {eta:.2f}: {ratio_of_means(g, pick):.3f}")
        for name, seg in (("first", lambda n: 0), ("last", lambda n: n - 1), ("middle", lambda n: n // 2)):
            pick = lambda i, s, seg=seg, e=eta: (seg(next(iter(s.values()))[2]), e)
            print(f"  {name:6s} segment     eta {eta:.2f}: {ratio_of_means(g, pick):.3f}")
    keys = list(d)
    nf = len(OBS) + (len(MULT) if a.multipliers else 0)
    X = np.array([d[k][3][:nf] + [3 * k[2]] for k in keys])
    X = (X - X.mean(0)) / (X.std(0) + 1e-9)
    y = np.array([d[k][0] for k in keys])
    inst = np.array([k[0] for k in keys])
    print(f"k-NN on (observation{', multipliers' if a.multipliers else ''}, eta), leave one instance out:")
    for K in (5, 20, 50):
        for thr in (0.95, 0.9):
            choice = {}
            for i in g:
                m = inst == i
                Xt, yt = X[~m], y[~m]
                p = np.array([yt[np.argpartition(np.sum((Xt - x) ** 2, 1), K)[:K]].mean() for x in X[m]])
                j = int(np.argmin(p))
                choice[i] = (keys[np.flatnonzero(m)[j]][1], keys[np.flatnonzero(m)[j]][2]) if p[j] < thr else None
            print(f"  K = {K:2d}, split if predicted < {thr}: {ratio_of_means(g, lambda i, s: choice[i]):.3f}")
    if a.fit:
        fit = {}
        for n, path in enumerate(a.fit):
            for (i, sg, e), v in load(path).items():
                fit[(i + 100000 * n, sg, e)] = v
        fk = list(fit)
        Xf = np.array([fit[k][3][:nf] + [3 * k[2]] for k in fk])
        yf = np.log(np.array([fit[k][0] for k in fk]))
        mu, sd = Xf.mean(0), Xf.std(0) + 1e-9
        Xf = (Xf - mu) / sd
        Xt = (np.array([d[k][3][:nf] + [3 * k[2]] for k in keys]) - mu) / sd
        print(f"fitted on {len(fk)} labelled splits of {len({k[0] for k in fk})} other instances:")

        def rule_from(pred, thr):
            choice = {}
            for i in g:
                idx = np.flatnonzero(inst == i)
                j = idx[int(np.argmin(pred[idx]))]
                choice[i] = (keys[j][1], keys[j][2]) if pred[j] < np.log(thr) else None
            return ratio_of_means(g, lambda i, s: choice[i])

        for K in (5, 20, 50):
            pred = np.array([yf[np.argpartition(np.sum((Xf - x) ** 2, 1), K)[:K]].mean() for x in Xt])
            print(f"  k-NN K = {K:2d}: " + ", ".join(f"split if < {t}: {rule_from(pred, t):.3f}" for t in (0.97, 0.93, 0.9)))
        import torch
        preds = []
        for seed in range(10):
            torch.manual_seed(seed)
            net = torch.nn.Sequential(torch.nn.Linear(Xf.shape[1], 64), torch.nn.ReLU(), torch.nn.Linear(64, 64),
                                      torch.nn.ReLU(), torch.nn.Linear(64, 1))
            opt = torch.optim.Adam(net.parameters(), lr=1e-3, weight_decay=1e-4)
            xt, yt = torch.tensor(Xf, dtype=torch.float32), torch.tensor(yf, dtype=torch.float32)[:, None]
            for epoch in range(300):
                perm = torch.randperm(len(xt))
                for b in range(0, len(xt), 256):
                    sl = perm[b:b + 256]
                    opt.zero_grad()
                    loss = torch.mean((net(xt[sl]) - yt[sl]) ** 2)
                    loss.backward()
                    opt.step()
            with torch.no_grad():
                preds.append(net(torch.tensor(Xt, dtype=torch.float32))[:, 0].numpy())
        pred = np.mean(preds, 0)
        ytest = np.log(y)
        print(f"  neural regressor: test correlation of predicted and true log ratio {np.corrcoef(pred, ytest)[0, 1]:.3f}; " +
              ", ".join(f"split if < {t}: {rule_from(pred, t):.3f}" for t in (0.97, 0.93, 0.9)))
    if a.second:
        d2 = load(a.second)
        common = [k for k in d if k in d2]
        x = np.array([d[k][0] for k in common])
        z = np.array([d2[k][0] for k in common])
        print(f"same splits at the other iteration: correlation {np.corrcoef(x, z)[0, 1]:.3f} over {len(common)}")
    if a.inflate:
        inf = load(a.inflate)
        etas = sorted({k[2] for k in inf})
        for eta in etas:
            common = [k for k in d if k[2] == eta and k in inf]
            x = np.array([d[k][0] for k in common])
            z = np.array([inf[k][0] for k in common])
            gi = by_instance({k: inf[k] for k in inf if k[2] == eta})
            orac = ratio_of_means(gi, lambda i, s: min(s, key=lambda k: s[k][0]))
            print(f"eta {eta:.2f}: split vs the same segment lengthened without a split: correlation "
                  f"{np.corrcoef(x, z)[0, 1]:.3f}; mean ratio {x.mean():.3f} vs {z.mean():.3f}; share saving > 10 % "
                  f"{np.mean(x < 0.9):.3f} vs {np.mean(z < 0.9):.3f}; oracle {orac:.3f}")
            feats = np.array([d[k][3] for k in common])
            print("  correlation of the lengthening's ratio with each feature: " +
                  ", ".join(f"{name} " + (f"{np.corrcoef(feats[:, j], z)[0, 1]:+.2f}" if np.ptp(feats[:, j]) > 0 else "constant")
                            for j, name in enumerate((OBS + MULT)[:feats.shape[1]])))


if __name__ == "__main__":
    main()
