#!/usr/bin/python3
"""The Python module against independent oracles (run by CTest: python_bindings).

  test_atrs.py MODULE_DIR ATRS_BINARY SOURCE_DIR

- a bundled instance solves through the bindings in exactly the iterations `atrs plan` reports;
- a Python-driven re-splitting loop (the heuristic written in Python, stepping ResplitEnv) gives
  the iterations, splits and success of the same policy run in C++ (run_episode);
- the solver's step/split API: a neutral split keeps the trajectory's energy (re-evaluated from
  NumPy samples), and the split is visible in the per-segment metrics;
- trajectories sample as (M, 13) arrays consistent with their duration;
- bad input raises ValueError naming the field, an empty problem set included: actions that are
  not finite, outside [-1, 1] or of the wrong shape, iteration counts below 1, unknown method
  names, point-cloud sizes beyond the caps.
"""
import json
import os
import re
import subprocess
import sys
import tempfile

sys.path.insert(0, sys.argv[1])
import numpy as np  # noqa: E402

import atrs  # noqa: E402

binary, source = sys.argv[2], sys.argv[3]
short = os.path.join(source, "data", "problems", "perlin_0.2_short.json")
problems = atrs.load_problem_set(short)
assert len(problems) == 20, len(problems)

# 1. Same iterations as the command-line tool.
for i in range(3):
    r = atrs.solve(problems[i])
    out = subprocess.run([binary, "plan", "--problems", short, "--index", str(i)], capture_output=True, text=True,
                         check=True).stdout
    cli = int(re.search(r"iterations (\d+)", out).group(1))
    assert r["success"], r
    assert r["iterations"] == cli, (i, r["iterations"], cli)

# 2. A Python-driven split loop equals the C++ one for the same actions.
admm = atrs.admm_only_settings_json()
for i in range(4):
    env = atrs.ResplitEnv(problems[i], 0, admm)
    splits = 0
    while not env.done:
        obs = env.observations()
        assert obs.shape == (env.num_segments, 16) and obs.dtype == np.float32
        act = np.tile(np.array([-1.0, 0.0, 0.0, -1.0], dtype=np.float32), (env.num_segments, 1))
        act[int(np.argmax(obs[:, 0])), 0] = 1.0  # the heuristic: split the largest residual
        step = env.step(act)
        splits += step["split"] is not None
    cpp = atrs.run_episode(problems[i], "heuristic", admm)
    assert (env.iterations, splits, env.success) == (cpp["iterations"], cpp["splits"], cpp["success"]), (
        i, env.iterations, splits, cpp)
    # The episode's trajectory comes with it: its pieces and energy are the episode's.
    assert cpp["trajectory"].num_segments == cpp["segments"], cpp
    assert abs(float(np.sum(cpp["trajectory"].piece_energies)) - cpp["energy"]) <= 1e-9 * max(1.0, cpp["energy"]), cpp

# 3. The step/split API: a neutral split (no inflation, time ratio from the arc length) keeps the
# trajectory; its energy re-evaluated from samples agrees with the closed form.
solver = atrs.Solver(admm)
solver.setup(problems[1])
while solver.step(50) == "unsolved":
    pass
assert solver.info["status"] == "solved"
before = solver.trajectory()
n0 = solver.num_segments
solver.split(1, 0.5)
after = solver.trajectory()
assert solver.num_segments == n0 + 1
assert len(solver.segment_metrics["epsilon"]) == n0 + 1
for key in ("constraint_residual", "corridor_multiplier", "velocity_multiplier", "acceleration_multiplier"):
    col = solver.segment_metrics[key]
    assert len(col) == n0 + 1 and np.all(np.isfinite(col)) and np.all(col >= 0), key
assert abs(after.duration - before.duration) < 1e-9
s1, s2 = before.sample(200.0), after.sample(200.0)
assert s1.shape == s2.shape and s1.shape[1] == 13
gap = np.max(np.abs(s1[:, 1:4] - s2[:, 1:4]))
assert gap < 5e-3, gap  # the split keeps the converged trajectory (to the consensus residual)
print("neutral split: largest position change %.2e m" % gap)
jerk = s2[:, 10:13]
numeric = float(np.sum(np.sum(jerk ** 2, axis=1)[:-1]) / 200.0)
assert abs(numeric - after.energy) <= 0.05 * after.energy, (numeric, after.energy)
# Each piece's closed-form energy against its own samples (the jerk integrated at 2 kHz).
fine = after.sample(2000.0)
kt = np.asarray(after.knot_times)
pieces = np.asarray(after.piece_energies)
assert len(pieces) == after.num_segments
for i in range(after.num_segments):
    m = (fine[:, 0] >= kt[i]) & (fine[:, 0] < kt[i + 1])
    num_i = float(np.sum(fine[m, 10:13] ** 2) / 2000.0)
    assert abs(num_i - pieces[i]) <= 0.02 * pieces[i] + 1e-9 * after.energy, (i, num_i, pieces[i])
while solver.step(50) == "unsolved" and solver.info["iterations"] < 2000:
    pass
assert solver.result()["success"]

# 3b. The Replanner on a point cloud: a few cycles along a straight route, a wall that blocks the
# active trajectory, then the previous trajectory is kept.
with tempfile.TemporaryDirectory() as d:
    ply = os.path.join(d, "box.ply")
    with open(ply, "w") as f:  # a 40 x 10 x 4 m box whose only points are two corner posts
        f.write("ply\nformat ascii 1.0\ncomment atrs bounds 0 0 0 40 10 4\nelement vertex 2\nproperty float x\n"
                "property float y\nproperty float z\nend_header\n0.125 0.125 0.125\n39.875 9.875 3.875\n")
    rp = atrs.Replanner(ply, np.array([[2.0, 5, 2], [36, 5, 2]]), resolution=0.25)
    p, v, a = rp.reference(0.0)
    for c in range(4):
        r = rp.replan(p, v, a, 0.25 * c)
        assert r["success"], r
        p, v, a = rp.reference(0.25 * (c + 1))
    assert np.linalg.norm(v) > 0.3
    start = rp.trajectory_start
    rp.update_map(np.array([p[0] + 4, 0, 0]), np.array([p[0] + 4.5, 10, 4]), True)
    assert rp.trajectory_blocked(1.0)
    r = rp.replan(p, v, a, 1.0)
    assert not r["success"] and r["message"], r
    assert rp.trajectory_start == start

# 4. Errors: ValueError with the field named.
def raises(fn, text):
    try:
        fn()
    except ValueError as e:
        assert text in str(e), (text, str(e))
        return
    raise AssertionError("no ValueError for " + text)

with tempfile.TemporaryDirectory() as d:
    empty = os.path.join(d, "empty.json")
    with open(empty, "w") as f:
        json.dump({"format": "atrs-problems/1", "problems": []}, f)
    raises(lambda: atrs.load_problem_set(empty), "problems: the set is empty")
    bad = json.load(open(short))
    bad["problems"][0]["segments"][0]["duration"] = -1
    path = os.path.join(d, "bad.json")
    json.dump(bad, open(path, "w"))
    raises(lambda: atrs.load_problem_set(path), "problems[0].segments[0].duration")
raises(lambda: atrs.solve(problems[0], '{"max_iterations": -3}'), "max_iterations")
raises(lambda: atrs.Planner("magic"), "magic")
raises(lambda: before.sample(0.0), "rate_hz")
raises(lambda: before.sample(1e12), "rate_hz: ")  # the sample cap, before allocating

# Actions: finite, in [-1, 1], one (4,) row per segment; nothing is clipped, nothing is stepped.
env = atrs.ResplitEnv(problems[0], 0, admm)
n = env.num_segments
ok = np.tile(np.array([-1.0, 0.0, 0.0, -1.0], dtype=np.float32), (n, 1))
for value in (np.nan, np.inf, -np.inf, 1.5, -1.01):
    act = ok.copy()
    act[n // 2, 1] = value
    raises(lambda: env.step(act), "actions: entry [%d, 1]" % (n // 2))
    raises(lambda: env.step(np.full((n, 4), value, dtype=np.float32)), "expected a finite value in [-1, 1]")
raises(lambda: env.step(ok[:, :3]), "actions: expected shape (N, 4) = (%d, 4), got (%d, 3)" % (n, n))
raises(lambda: env.step(ok[:-1]), "actions: expected shape (N, 4) = (%d, 4), got (%d, 4)" % (n, n - 1))
raises(lambda: env.step(ok.ravel()), "actions: expected shape (N, 4) = (%d, 4), got (%d,)" % (n, 4 * n))
assert env.iterations == atrs.ResplitEnv(problems[0], 0, admm).iterations  # the refused steps ran nothing
assert env.step(ok)["split"] is None  # the range's ends are accepted
raises(lambda: atrs.ResplitEnv(problems[0], -1, admm), "k_base")

# Counts: k >= 1.
solver = atrs.Solver(admm)
solver.setup(problems[0])
for k in (0, -5):
    raises(lambda: solver.step(k), "k: the iteration count must be >= 1 (got %d)" % k)
assert solver.info["iterations"] == 0

# Method names are checked before anything is read as a file; a path still reaches the loader.
raises(lambda: atrs.run_episode(problems[0], "bogus"), "policy: unknown method 'bogus'")
raises(lambda: atrs.run_episode(problems[0], "Heuristic"), "expected 'none' (or 'top'), 'heuristic', 'rule'")
with tempfile.TemporaryDirectory() as d:
    missing = os.path.join(d, "missing.pt")
    raises(lambda: atrs.run_episode(problems[0], missing), missing)
    assert atrs.run_episode(problems[0], "top", admm)["splits"] == 0

# Point-cloud sizes: the resolution range and the inflation cap.
with tempfile.TemporaryDirectory() as d:
    ply = os.path.join(d, "two.ply")
    with open(ply, "w") as f:
        f.write("ply\nformat ascii 1.0\nelement vertex 2\nproperty float x\nproperty float y\nproperty float z\n"
                "end_header\n0 0 0\n4 4 2\n")
    raises(lambda: atrs.PlanningMap.from_ply(ply, resolution=-1.0), "resolution: must be in [0.01, 10] m")
    raises(lambda: atrs.PlanningMap.from_ply(ply, robot_radius=1e6), "robot_radius: 1e+06 m is 4000000 voxels")
    raises(lambda: atrs.PlanningMap.from_ply(ply, clearance=np.nan), "clearance: must be finite")
    route = np.array([[1.0, 1, 1], [3, 3, 1]])
    raises(lambda: atrs.Replanner(ply, route, resolution=0.001), "resolution: must be in [0.01, 10] m")
    raises(lambda: atrs.Replanner(ply, route, robot_radius=1e6), "robot_radius")
    raises(lambda: atrs.Replanner(ply, route[:, :2]), "route: expected shape (M, 3), got (2, 2)")
    atrs.PlanningMap.from_ply(ply)  # within the caps it loads
print("python bindings: all checks passed")
