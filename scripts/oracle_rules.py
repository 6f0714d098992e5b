#!/usr/bin/python3
"""Best-of-rules oracle from `ATRS_PER_INSTANCE=1 atrs_bench_policies SET 20 2> per.tsv`.

Prints the fixed structure's mean iterations, the mean of the per-instance best over every policy
the bench ran (an upper bound on what choosing among those rules per instance could gain), and
how many instances some rule improves by more than 10 %.
  scripts/oracle_rules.py per.tsv
"""
import collections
import sys

d = collections.defaultdict(dict)
with open(sys.argv[1]) as f:
    for line in f:
        name, k, it, ok = line.rstrip("\n").split("\t")
        d[int(k)][name] = (int(it), int(ok))
keys = sorted(d)
top = [d[k]["none (TOP)"] for k in keys]
best = [min(d[k].values(), key=lambda v: (-v[1], v[0])) for k in keys]
n = len(keys)
print(f"instances {n}; policies {len(d[keys[0]])}")
print(f"TOP: mean iterations {sum(t[0] for t in top) / n:.0f}, successes {sum(t[1] for t in top)}")
print(f"best-of: mean iterations {sum(b[0] for b in best) / n:.0f}, successes {sum(b[1] for b in best)}")
print(f"instances where some rule needs > 10 % fewer iterations: {sum(1 for t, b in zip(top, best) if b[0] < 0.9 * t[0])}")
