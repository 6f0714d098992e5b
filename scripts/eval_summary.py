#!/usr/bin/python3
"""One Markdown row per group of an `atrs evaluate` results.json: ATRS (and the other methods)
against TOP -- iteration means/medians and ratios, success rates, time ratio, energy, duration.

Usage: scripts/eval_summary.py DIR/results.json   (methods top and atrs required; heuristic, rule,
atrs-noinflation shown when present)
"""
import argparse
import json
import sys


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("results")
    args = ap.parse_args()
    try:
        with open(args.results) as f:
            r = json.load(f)
    except (OSError, json.JSONDecodeError) as e:
        sys.exit(f"eval_summary.py: {args.results}: {e}")
    m = r.get("methods", {})
    if "top" not in m or "atrs" not in m:
        sys.exit(f"eval_summary.py: {args.results}: needs methods 'top' and 'atrs'")
    groups = sorted(m["top"]["groups"])
    has = {k: k in m for k in ("heuristic", "rule", "atrs-noinflation")}
    head = ["setting", "n", "TOP iter. mean / median", "TOP SR"]
    if has["heuristic"]:
        head += ["heuristic / TOP iter.", "heuristic SR"]
    if has["rule"]:
        head += ["rule / TOP iter.", "rule SR"]
    head += ["ATRS iter. mean / median", "ATRS / TOP iter.", "ATRS SR", "ATRS / TOP time",
             "ATRS inference share", "energy TOP → ATRS", "duration TOP → ATRS (s)"]
    if has["atrs-noinflation"]:
        head += ["no-inflation / TOP iter.", "no-inflation SR"]
    print("| " + " | ".join(head) + " |")
    print("|" + "---|" * len(head))

    def g(method, group):
        return m[method]["groups"][group] if group != "overall" else m[method]["overall"]

    for grp in groups + ["overall"]:
        t, a = g("top", grp), g("atrs", grp)
        ratio = lambda x: x["iterations_mean"] / t["iterations_mean"]
        row = [grp, str(t["count"]), f"{t['iterations_mean']:.0f} / {t['iterations_median']:.0f}", f"{t['success_rate']:.2f}"]
        for k in ("heuristic", "rule"):
            if has[k]:
                row += [f"{ratio(g(k, grp)):.3f}", f"{g(k, grp)['success_rate']:.2f}"]
        share = a["inference_ms_mean"] / a["time_ms_mean"] if a["time_ms_mean"] > 0 else 0.0
        fmt = lambda v: "—" if v is None or v != v else f"{v:.2f}"
        row += [f"{a['iterations_mean']:.0f} / {a['iterations_median']:.0f}", f"**{ratio(a):.3f}**", f"{a['success_rate']:.2f}",
                f"{a['time_ms_mean'] / t['time_ms_mean']:.2f}", f"{100 * share:.0f} %",
                f"{fmt(t.get('energy_mean'))} → {fmt(a.get('energy_mean'))}",
                f"{fmt(t.get('duration_mean'))} → {fmt(a.get('duration_mean'))}"]
        if has["atrs-noinflation"]:
            n = g("atrs-noinflation", grp)
            row += [f"{ratio(n):.3f}", f"{n['success_rate']:.2f}"]
        print("| " + " | ".join(row) + " |")


if __name__ == "__main__":
    main()
