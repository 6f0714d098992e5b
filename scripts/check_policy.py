#!/usr/bin/python3
"""Load an ATRS TorchScript policy in Python and run it.

  scripts/check_policy.py POLICY.pt [--obs OBS.txt] [--out ACT.txt]

Prints the layout record stored with the policy. With --obs (whitespace-separated rows of
obs_dim features: 16, or 11 for a policy over the paper's observation) writes one row of 4 actions per observation to --out (or stdout); without it, runs one
zero observation. Exit status 1 if the file lacks the layout record or has another layout.
"""
import argparse
import json
import sys

import torch


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("policy")
    ap.add_argument("--obs")
    ap.add_argument("--out")
    args = ap.parse_args()
    extra = {"atrs_policy.json": ""}
    module = torch.jit.load(args.policy, _extra_files=extra)
    raw = extra["atrs_policy.json"]
    if not raw:
        print(f"{args.policy}: no atrs_policy.json layout record", file=sys.stderr)
        return 1
    meta = json.loads(raw)
    if meta.get("format") != "atrs-policy/1" or meta.get("obs_dim") not in (11, 16) or meta.get("act_dim") != 4:
        print(f"{args.policy}: unexpected layout {meta}", file=sys.stderr)
        return 1
    print(json.dumps({k: meta[k] for k in ("format", "obs_dim", "act_dim", "hidden")}), file=sys.stderr)
    if args.obs:
        with open(args.obs) as f:
            rows = [[float(v) for v in line.split()] for line in f if line.strip()]
        x = torch.tensor(rows, dtype=torch.float32)
    else:
        x = torch.zeros(1, meta["obs_dim"])
    with torch.no_grad():
        y = module(x)
    text = "\n".join(" ".join(f"{v:.9g}" for v in row) for row in y.tolist()) + "\n"
    if args.out:
        with open(args.out, "w") as f:
            f.write(text)
    else:
        sys.stdout.write(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
