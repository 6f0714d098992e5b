#!/usr/bin/python3
"""ATRS against TOP per setting, in the three numbers that show where a gain comes from.

  scripts/regime_table.py [--method atrs] [--baseline top] [--label L] DIR [DIR ...]

With --compact, one row per setting instead: iterations / time as method over baseline, each as
"mean (mean over both-solved)", then the success rates (baseline→method where they differ).

Reads DIR/instances.csv of `atrs evaluate` runs (one DIR per regime or solver mode; --label gives
each a name, default the directory's name) and prints one Markdown row per (DIR, setting):
  - the mean with failures at the cap (iterations) or with their full time (ms);
  - the mean over the instances both methods solve ("both");
  - the median over all instances;
for iterations and wall time (inference included), as method / baseline ratios, with both success
rates and the count of instances each one alone solves. Runs are paired by (file, index).
"""
import argparse
import csv
import os
import statistics
import sys
from collections import defaultdict


def load(path):
    rows = defaultdict(dict)  # (file, index) -> method -> row
    with open(path, newline="") as f:
        for r in csv.DictReader(f):
            rows[(r["file"], int(r["index"]))][r["method"]] = r
    return rows


def ratio(a, b):
    return a / b if b > 0 else float("nan")


def pairs_by_setting(path, m, b, by):
    groups = defaultdict(list)
    for key, per in load(path).items():
        if m in per and b in per:
            name = os.path.splitext(os.path.basename(key[0]))[0] if by == "file" else per[b]["group"]
            groups[name].append((per[b], per[m]))
    return groups


def compact(args):
    m, b = args.method, args.baseline
    labels = args.label or [os.path.basename(os.path.normpath(d)) for d in args.dirs]
    order = list(dict.fromkeys(labels))
    table = defaultdict(dict)  # setting -> label -> pairs
    for d, label in zip(args.dirs, labels):
        path = os.path.join(d, "instances.csv")
        try:
            groups = pairs_by_setting(path, m, b, args.by)
        except OSError as e:
            sys.exit(f"regime_table.py: {path}: {e}")
        for g, p in groups.items():
            table[g].setdefault(label, []).extend(p)
    ok = lambda r: r["success"] == "1"
    def cell(pairs):
        if not pairs:
            return "—"
        both = [(x, y) for x, y in pairs if ok(x) and ok(y)]
        out = []
        for col in ("iterations", "time_ms"):
            mean = ratio(statistics.fmean(float(y[col]) for _, y in pairs), statistics.fmean(float(x[col]) for x, _ in pairs))
            bo = ratio(statistics.fmean(float(y[col]) for _, y in both), statistics.fmean(float(x[col]) for x, _ in both)) if both else float("nan")
            out.append(f"{mean:.2f} ({bo:.2f})")
        sb = sum(ok(x) for x, _ in pairs) / len(pairs)
        sm = sum(ok(y) for _, y in pairs) / len(pairs)
        if abs(sb - sm) > 1e-9 or sb < 1:
            out.append(f"{sb:.2f}→{sm:.2f}")
        else:
            out.append("1.00")
        return " / ".join(out[:2]) + " · " + out[2]
    print("| setting | " + " | ".join(order) + " |")
    print("|---|" + "---|" * len(order))
    for g in sorted(table):
        print(f"| {g} | " + " | ".join(cell(table[g].get(l, [])) for l in order) + " |")
    return 0


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("dirs", nargs="+")
    ap.add_argument("--method", default="atrs")
    ap.add_argument("--baseline", default="top")
    ap.add_argument("--label", action="append", default=[], help="one per DIR, in order")
    ap.add_argument("--by", choices=("group", "file"), default="group",
                    help="a row per generator setting (map, density, length) or per problem file")
    ap.add_argument("--compact", action="store_true",
                    help="one row per setting, one column group per label (DIRs with the same label are "
                         "merged): iterations and time as method / baseline, mean (mean over both-solved), "
                         "and the success rates where they differ")
    args = ap.parse_args()
    if args.compact:
        return compact(args)
    if args.label and len(args.label) != len(args.dirs):
        sys.exit("regime_table.py: give one --label per DIR")
    m, b = args.method, args.baseline
    head = ["run", "setting", "n", f"SR {b}", f"SR {m}", f"only {b} / only {m}",
            f"iter. {b} mean", f"iter. {m}/{b}: mean", "both", "median",
            f"time {b} mean (ms)", f"time {m}/{b}: mean", "both", "median", "splits / run"]
    print("| " + " | ".join(head) + " |")
    print("|" + "---|" * len(head))
    for k, d in enumerate(args.dirs):
        label = args.label[k] if args.label else os.path.basename(os.path.normpath(d))
        path = os.path.join(d, "instances.csv")
        try:
            groups = pairs_by_setting(path, m, b, args.by)
        except OSError as e:
            sys.exit(f"regime_table.py: {path}: {e}")
        if not groups:
            sys.exit(f"regime_table.py: {path}: no instance has both '{m}' and '{b}' runs")
        for g in sorted(groups) + ["overall"]:
            pairs = groups[g] if g != "overall" else [p for v in groups.values() for p in v]
            n = len(pairs)
            ok = lambda r: r["success"] == "1"
            both = [(x, y) for x, y in pairs if ok(x) and ok(y)]
            row = [label, g, str(n), f"{sum(ok(x) for x, _ in pairs) / n:.2f}", f"{sum(ok(y) for _, y in pairs) / n:.2f}",
                   f"{sum(ok(x) and not ok(y) for x, y in pairs)} / {sum(ok(y) and not ok(x) for x, y in pairs)}"]
            for col, fmt in (("iterations", "{:.0f}"), ("time_ms", "{:.2f}")):
                vb = [float(x[col]) for x, _ in pairs]
                vm = [float(y[col]) for _, y in pairs]
                bb = [float(x[col]) for x, _ in both]
                bm = [float(y[col]) for _, y in both]
                row += [fmt.format(statistics.fmean(vb)), f"**{ratio(statistics.fmean(vm), statistics.fmean(vb)):.2f}**",
                        f"{ratio(statistics.fmean(bm), statistics.fmean(bb)):.2f}" if both else "—",
                        f"{ratio(statistics.median(vm), statistics.median(vb)):.2f}"]
            row.append(f"{statistics.fmean(float(y['splits']) for _, y in pairs):.2f}")
            print("| " + " | ".join(row) + " |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
