#!/usr/bin/python3
"""Throughput of VectorResplitGymEnv from Python threads: 8 environments stepped by a pool of
1 thread, of one thread per core (the default) and of 8 threads (the solver runs without the GIL,
so the pool can use every core).

  PYTHONPATH=build/python scripts/bench_python_threads.py [--sets perlin_0.2_short,perlin_0.2_medium,perlin_0.2_long]
      [--envs 8] [--steps 320] [--repeats 3]

Each environment solves with one solver thread; the actions (the heuristic: split the largest
residual) are computed in Python between steps. Prints decision steps per second for each pool
size and the ratios to one thread (best of --repeats, measured in one run), one row per bundled set.
"""
import argparse
import os
import time

import numpy as np

import atrs


def heuristic(obs):
    act = np.tile(np.float32([-1, 0, 0, -1]), (obs.shape[0], 1))
    act[int(np.argmax(obs[:, 0])), 0] = 1.0
    return act


def run(problems, envs, workers, steps, seed):
    venv = atrs.VectorResplitGymEnv(problems, envs, workers=workers, k_base=0)
    obs, _ = venv.reset(seed=seed)
    t0 = time.perf_counter()
    for _ in range(steps // envs):
        obs, _, _, _, _ = venv.step([heuristic(o) for o in obs])
    dt = time.perf_counter() - t0
    venv.close()
    return (steps // envs) * envs / dt


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    here = os.path.dirname(os.path.abspath(__file__))
    ap.add_argument("--sets", default="perlin_0.2_short,perlin_0.2_medium,perlin_0.2_long")
    ap.add_argument("--envs", type=int, default=8)
    ap.add_argument("--steps", type=int, default=320)
    ap.add_argument("--repeats", type=int, default=3)
    args = ap.parse_args()
    cores = os.cpu_count() or 1
    pools = [1, min(cores, args.envs), args.envs]
    print(f"{args.envs} environments, {cores} cores; decision steps/s by pool threads (ratio to 1 thread)")
    print("| set | " + " | ".join(f"{w} thread(s)" for w in pools) + " |")
    print("|---|" + "---|" * len(pools))
    for name in args.sets.split(","):
        problems = atrs.load_problem_set(os.path.join(here, "..", "data", "problems", name + ".json"))
        rates = [max(run(problems, args.envs, w, args.steps, seed=11) for _ in range(args.repeats)) for w in pools]
        cells = [f"{r:.0f}" + ("" if w == 1 else f" ({r / rates[0]:.2f}x)") for w, r in zip(pools, rates)]
        print(f"| {name} | " + " | ".join(cells) + " |", flush=True)


if __name__ == "__main__":
    main()
