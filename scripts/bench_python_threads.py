#!/usr/bin/python3
"""Throughput of VectorResplitGymEnv from Python threads: 8 environments stepped by a pool of
1 thread, of one thread per core (the default) and of 8 threads (the solver runs without the GIL,
so the pool can use every core).

  PYTHONPATH=build/python scripts/bench_python_threads.py [--sets perlin_0.2_short,perlin_0.2_medium,perlin_0.2_long]
      [--envs 8] [--steps 320] [--repeats 3]

Each environment solves with one solver thread; the actions (the heuristic: split the largest
residual) are computed in Python between steps. Prints decision steps per second for each pool
size and the ratios to one thread (best of --repeats, measured in one run), one row per bundled set,
and the machine's ceiling in that run: the same environments in independent raw loops (no
barrier between environments, no wrapper) on one thread per core against one thread.
"""
import argparse
import json
import os
import threading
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


def raw_rate(problems, envs, threads, steps):
    """Decision steps/s of envs ResplitEnv in independent loops, split over `threads` threads."""
    st = json.loads(atrs.admm_only_settings_json())
    st["num_threads"] = 1
    st = json.dumps(st)
    counts = []

    def work(idx):
        es = [atrs.ResplitEnv(problems[i % len(problems)], 0, st) for i in idx]
        n = 0
        for _ in range(steps // envs):
            for j, e in enumerate(es):
                if e.done:
                    es[j] = e = atrs.ResplitEnv(problems[idx[j] % len(problems)], 0, st)
                e.step(heuristic(e.observations()))
                n += 1
        counts.append(n)

    groups = [list(range(t, envs, threads)) for t in range(threads)]
    ts = [threading.Thread(target=work, args=(g,)) for g in groups]
    t0 = time.perf_counter()
    for t in ts:
        t.start()
    for t in ts:
        t.join()
    return sum(counts) / (time.perf_counter() - t0)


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
    print("| set | " + " | ".join(f"{w} thread(s)" for w in pools) + f" | ceiling: raw loops, {pools[1]} threads |")
    print("|---|" + "---|" * (len(pools) + 1))
    for name in args.sets.split(","):
        problems = atrs.load_problem_set(os.path.join(here, "..", "data", "problems", name + ".json"))
        rates = [max(run(problems, args.envs, w, args.steps, seed=11) for _ in range(args.repeats)) for w in pools]
        cells = [f"{r:.0f}" + ("" if w == 1 else f" ({r / rates[0]:.2f}x)") for w, r in zip(pools, rates)]
        raw1 = max(raw_rate(problems, args.envs, 1, args.steps) for _ in range(args.repeats))
        rawn = max(raw_rate(problems, args.envs, pools[1], args.steps) for _ in range(args.repeats))
        print(f"| {name} | " + " | ".join(cells) + f" | {rawn / raw1:.2f}x |", flush=True)


if __name__ == "__main__":
    main()
