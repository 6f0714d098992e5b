#!/usr/bin/python3
"""The Gymnasium-style environments against their declared contract and the C++ episode loop
(run by CTest: python_env).

  test_env.py MODULE_DIR SOURCE_DIR

- the contract: reset() -> (obs, info) and step(a) -> (obs, rewards, terminated, truncated, info);
  observations are (N, OBS_DIM) float32 members of the declared observation space, rewards (N,)
  float32 for the N agents of the step, sampled actions are members of the action space;
- an episode ends terminated (the solver stopped: solved or diverged) or truncated (the iteration
  budget ran out), never both; stepping after the end is an InputError until reset;
- the same seed gives the same episode (problem, observations, rewards), another seed another draw;
- 3 episodes driven through reset/step with the shipped policy equal the C++ run_episode of the
  same policy action for action: the segment count after every decision step, the iterations,
  the splits and the final energy;
- VectorResplitGymEnv: each environment equals the single one with its seed, autoreset returns
  the ended episode's last observation in info.
"""
import json
import os
import sys

sys.path.insert(0, sys.argv[1])
import numpy as np  # noqa: E402

import atrs  # noqa: E402

source = sys.argv[2]
limit = atrs.load_problem_set(os.path.join(source, "data", "problems", "perlin_0.2_short_limit.json"))
short = atrs.load_problem_set(os.path.join(source, "data", "problems", "perlin_0.2_short.json"))
settings = json.loads(atrs.admm_only_settings_json())
settings["num_threads"] = 1
settings = json.dumps(settings)


def raises(fn, text):
    try:
        fn()
    except atrs.InputError as e:
        assert text in str(e), (text, str(e))
        return e
    raise AssertionError("no InputError for " + text)


# 1. Contract: shapes, dtypes and bounds against the declared spaces.
env = atrs.ResplitGymEnv(short[:6], k_base=0)
osp, asp = env.observation_space, env.action_space
assert osp.shape == (None, atrs.OBS_DIM) and asp.shape == (None, atrs.ACT_DIM), (osp.shape, asp.shape)
assert np.all(asp.low == -1) and np.all(asp.high == 1)
rng = np.random.default_rng(5)
for episode in range(3):
    obs, info = env.reset(seed=100 + episode)
    assert osp.contains(obs) and obs.shape == (info["num_segments"], atrs.OBS_DIM), (obs.shape, info)
    steps, ended = 0, False
    while not ended:
        act = asp.sample(obs.shape[0], rng)
        assert asp.contains(act)
        n_before = obs.shape[0]
        obs, rew, term, trunc, info = env.step(act)
        steps += 1
        assert isinstance(term, bool) and isinstance(trunc, bool) and not (term and trunc)
        assert rew.dtype == np.float32 and rew.shape == (n_before,), (rew.shape, n_before)
        assert osp.contains(obs) and obs.shape[0] == info["num_segments"] == n_before + (info["split"] is not None)
        assert len(info["next_index"]) == n_before and all(0 <= k < obs.shape[0] for k in info["next_index"])
        ended = term or trunc
    assert term == (info["status"] in ("solved", "diverged")), info
    raises(lambda: env.step(act), "actions: the episode is over")
# A point outside the declared spaces is refused by them and by step().
bad = np.zeros((obs.shape[0], 4), np.float32)
bad[0, 0] = 1.5
assert not asp.contains(bad) and not asp.contains(bad[:, :3]) and not asp.contains(bad.astype(np.float64))
obs, info = env.reset(seed=1)
raises(lambda: env.step(np.full((obs.shape[0], 4), 1.5, np.float32)), "expected a finite value in [-1, 1]")
raises(lambda: env.reset(options={"index": 99}), "options.index")
raises(lambda: atrs.ResplitGymEnv([]), "problems: the list is empty")
raises(lambda: atrs.ResplitGymEnv(short, k_base=-2), "k_base")

# Truncated: a budget of 40 iterations on a problem that needs more.
budget = json.loads(settings)
budget["max_iterations"] = 40
tenv = atrs.ResplitGymEnv(short[:1], settings=json.dumps(budget), k_base=0)
obs, _ = tenv.reset(seed=0)
term = trunc = False
while not (term or trunc):
    obs, _, term, trunc, info = tenv.step(np.tile(np.float32([-1, 0, 0, -1]), (obs.shape[0], 1)))
assert trunc and not term and info["iterations"] == 40 and not info["success"], info

# 2. The same seed gives the same episode; the draw depends on it.
def trace(e, seed):
    obs, info = e.reset(seed=seed)
    out = [info["index"], obs.copy()]
    done = False
    while not done:
        act = np.tile(np.float32([-1, 0, 0, -1]), (obs.shape[0], 1))
        act[int(np.argmax(obs[:, 0])), 0] = 1.0
        obs, rew, term, trunc, info = e.step(act)
        out += [obs.copy(), rew.copy()]
        done = term or trunc
    return out


auto = atrs.ResplitGymEnv(short[:6])  # k_base from the fixed structure's solve
a, b = trace(auto, 7), trace(auto, 7)
assert len(a) == len(b) and all(np.array_equal(x, y) for x, y in zip(a, b))
draws = {atrs.ResplitGymEnv(short, k_base=0).reset(seed=s)[1]["index"] for s in range(12)}
assert len(draws) > 3, draws
assert auto.baseline_iterations(a[0]) == atrs.run_episode(short[a[0]], "none", auto.settings).iterations

# 3. Action for action against run_episode (the shipped policy splits on these at-limit chains).
policy = atrs.Policy(atrs.shipped_policy())
genv = atrs.ResplitGymEnv(limit, settings=settings, k_base=0)
split_episodes = 0
for index in (1, 4, 5):
    obs, info = genv.reset(options={"index": index})
    segments, splits = [info["num_segments"]], 0
    done = False
    while not done:
        obs, rew, term, trunc, info = genv.step(policy.act(obs))
        segments.append(info["num_segments"])
        splits += info["split"] is not None
        done = term or trunc
    cpp = atrs.run_episode(limit[index], atrs.shipped_policy(), settings)
    got = (segments, info["iterations"], splits, info["success"], genv.core.solver.trajectory().energy)
    want = (cpp.segments_per_step, cpp.iterations, cpp.splits, cpp.success, cpp.energy)
    assert got == want, (index, got, want)
    split_episodes += splits > 0
assert split_episodes >= 2, split_episodes  # the comparison covers splits, not only "never split"
print("3 episodes equal run_episode action for action (%d with splits)" % split_episodes)

# 4. The vector env: environment i is the single env with seed + i; autoreset.
venv = atrs.VectorResplitGymEnv(short[:6], 3, k_base=0)
obs_list, infos = venv.reset(seed=40)
for i in range(3):
    o, inf = atrs.ResplitGymEnv(short[:6], k_base=0).reset(seed=40 + i)
    assert np.array_equal(o, obs_list[i]) and inf["index"] == infos[i]["index"]
ended = np.zeros(3, bool)
for _ in range(200):
    acts = [np.tile(np.float32([-1, 0, 0, -1]), (o.shape[0], 1)) for o in obs_list]
    obs_list, rews, term, trunc, infos = venv.step(acts)
    assert term.shape == (3,) and trunc.shape == (3,) and len(rews) == 3
    for i in np.flatnonzero(term | trunc):
        assert "final_observation" in infos[i] and infos[i]["final_info"]["status"] != "unsolved"
        assert env.observation_space.contains(obs_list[i]) and infos[i]["final_info"]["iterations"] > 0
    ended |= term | trunc
    if ended.all():
        break
assert ended.all()
raises(lambda: venv.step(acts[:2]), "actions: expected 3 arrays")
venv.close()
print("python env: all checks passed")
