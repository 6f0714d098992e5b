#!/usr/bin/python3
"""Plans one bundled instance from Python and plots it (the Python module `atrs`).

  PYTHONPATH=build/python scripts/example_python.py [--index 0] [--out runs/example_python.png]

Solves the instance with the fixed structure, then drives the re-splitting environment from Python
with a hand-written policy (split the largest-residual segment once), and plots both trajectories
(x-y view, speed over time). Needs python3-numpy and python3-matplotlib.
"""
import argparse
import os
import sys

import numpy as np

try:
    import atrs
except ImportError:
    sys.exit("example_python.py: cannot import atrs (build it, then PYTHONPATH=build/python)")


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--problems", default=os.path.join(os.path.dirname(__file__), "..", "data", "problems",
                                                       "perlin_0.2_short.json"))
    ap.add_argument("--index", type=int, default=0)
    ap.add_argument("--out", default="runs/example_python.png")
    args = ap.parse_args()
    problem = atrs.load_problem_set(args.problems)[args.index]
    top = atrs.solve(problem, atrs.admm_only_settings_json())
    print(f"fixed structure: success {top['success']}, {top['iterations']} iterations, energy {top['energy']:.4g}")

    env = atrs.ResplitEnv(problem, 0, atrs.admm_only_settings_json())
    split_done = False
    while not env.done:
        obs = env.observations()
        act = np.tile(np.array([-1, 0, 0, -1], dtype=np.float32), (env.num_segments, 1))
        if not split_done:
            act[int(np.argmax(obs[:, 0])), 0] = 1.0
        split_done |= env.step(act)["split"] is not None
    res = env.solver.result()
    print(f"one split from Python: success {res['success']}, {env.iterations} iterations, "
          f"{res['num_segments']} segments, energy {res['energy']:.4g}")

    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, ax = plt.subplots(1, 2, figsize=(11, 4))
    for name, traj in (("fixed structure", top["trajectory"]), ("one split", res["trajectory"])):
        s = traj.sample(50.0)
        ax[0].plot(s[:, 1], s[:, 2], label=name)
        ax[1].plot(s[:, 0], np.linalg.norm(s[:, 4:7], axis=1), label=name)
    ax[0].plot(problem.knots[:, 0], problem.knots[:, 1], "k.--", lw=0.8, label="front-end knots")
    ax[0].set_xlabel("x (m)")
    ax[0].set_ylabel("y (m)")
    ax[0].axis("equal")
    ax[1].set_xlabel("t (s)")
    ax[1].set_ylabel("speed (m/s)")
    for a in ax:
        a.legend()
        a.grid(alpha=0.3)
    os.makedirs(os.path.dirname(args.out) or ".", exist_ok=True)
    fig.tight_layout()
    fig.savefig(args.out, dpi=110)
    print(f"example_python.py: wrote {args.out}")


if __name__ == "__main__":
    main()
