"""Gymnasium-style environments over the C++ re-splitting MDP (``atrs.ResplitEnv``).

The MDP is multi-agent with a variable number of agents: every segment of the chain is an agent
with the same policy, and a split adds one. So an observation is an ``(N, OBS_DIM)`` float32 array
(one row per segment, ``atrs.OBSERVATION_NAMES``) and an action is an ``(N, 4)`` float32 array
(one row ``[gate, ratio, bias, inflation]`` in ``[-1, 1]`` per segment), with N the current
segment count (``info["num_segments"]``). One step runs ``decision_interval`` ADMM iterations.

The protocol is Gymnasium's (``reset(seed, options) -> (obs, info)``,
``step(actions) -> (obs, rewards, terminated, truncated, info)``), without needing ``gymnasium``:

- ``rewards`` is a ``(N,)`` float32 array, one per agent of the step (the rows of ``actions``);
- ``terminated``: the solver stopped by itself, solved (``info["success"]`` says whether it is
  certified) or diverged; ``truncated``: the iteration budget (``max_iterations`` of the solver
  settings) or the time limit ran out first;
- ``info["next_index"][i]``: agent i's row in the next observation (after a split both children
  follow the parent; this is the child with the larger residual).

When ``gymnasium`` is installed, ``ResplitGymEnv`` is a ``gymnasium.Env``, its spaces are
``gymnasium.spaces.Sequence`` of per-agent ``Box`` spaces (``gym_observation_space``), and
``atrs/Resplit-v0`` is registered with ``gymnasium.make``.
"""
from __future__ import annotations

import json
import os
from concurrent.futures import ThreadPoolExecutor
from typing import Any, Dict, List, Optional, Sequence, Tuple, Union

import numpy as np

from . import _atrs
from ._types import InputError

try:  # optional: the protocol is followed without it
    import gymnasium as _gym  # type: ignore[import]
except ImportError:  # pragma: no cover - gymnasium is not a Debian package
    _gym = None

_inf = np.inf
#: Per-entry bounds of one agent's observation (the order of ``atrs.OBSERVATION_NAMES``).
OBSERVATION_LOW = np.array([-_inf, -_inf, -_inf, -1, 0, -1, -_inf, -_inf, -_inf, -_inf, 0, 0, 0, 0, 0, 0],
                           dtype=np.float32)
OBSERVATION_HIGH = np.array([_inf, _inf, _inf, 1, _inf, 1, _inf, _inf, _inf, _inf, _inf, 4, 4, 4, 4, 4],
                            dtype=np.float32)


class AgentBox:
    """The space of a variable number of agents, each in the same box.

    A member is an array of shape ``(n, *agent_shape)`` with ``n >= 1`` (the number of agents,
    i.e. segments) and every row within ``[low, high]``. ``shape`` is ``(None, *agent_shape)``.
    """

    def __init__(self, low: np.ndarray, high: np.ndarray, dtype: Any = np.float32) -> None:
        self.low = np.asarray(low, dtype=dtype)
        self.high = np.asarray(high, dtype=dtype)
        if self.low.shape != self.high.shape:
            raise ValueError("low, high: shapes differ")
        self.dtype = np.dtype(dtype)
        self.agent_shape: Tuple[int, ...] = tuple(self.low.shape)
        self.shape: Tuple[Optional[int], ...] = (None,) + self.agent_shape

    def contains(self, x: Any) -> bool:
        """Whether x is an (n, *agent_shape) array of this dtype, n >= 1, finite rows within the bounds."""
        if not isinstance(x, np.ndarray) or x.dtype != self.dtype or x.ndim != 1 + len(self.agent_shape):
            return False
        if x.shape[0] < 1 or tuple(x.shape[1:]) != self.agent_shape:
            return False
        return bool(np.all(np.isfinite(x)) and np.all(x >= self.low) and np.all(x <= self.high))

    def sample(self, num_agents: int, rng: Optional[np.random.Generator] = None) -> np.ndarray:
        """A member with num_agents rows: uniform in the bounded entries, standard normal in the others."""
        rng = rng or np.random.default_rng()
        x = rng.standard_normal((num_agents,) + self.agent_shape)
        lo, hi = np.broadcast_to(self.low, x.shape), np.broadcast_to(self.high, x.shape)
        both = np.isfinite(lo) & np.isfinite(hi)
        x[both] = rng.uniform(lo[both], hi[both])
        x = np.where(np.isfinite(lo) & ~np.isfinite(hi), lo + np.abs(x), x)
        return x.astype(self.dtype)

    def to_gymnasium(self) -> Any:
        """``gymnasium.spaces.Sequence(Box(low, high), stack=True)``; needs gymnasium."""
        if _gym is None:
            raise ImportError("to_gymnasium: gymnasium is not installed")
        return _gym.spaces.Sequence(_gym.spaces.Box(self.low, self.high, dtype=self.dtype), stack=True)

    def __repr__(self) -> str:
        return f"AgentBox(shape={self.shape}, dtype={self.dtype})"


def _settings_with_threads(settings: Optional[str], threads: int) -> str:
    base = json.loads(settings) if settings is not None else json.loads(_atrs.admm_only_settings_json())
    base["num_threads"] = threads
    return json.dumps(base)


def _load(problems: Union[str, Sequence[Any]]) -> List[Any]:
    if isinstance(problems, str):
        return list(_atrs.load_problem_set(problems))
    out = list(problems)
    if not out:
        raise InputError("problems: the list is empty")
    return out


_Base: Any = _gym.Env if _gym is not None else object


class ResplitGymEnv(_Base):  # type: ignore[misc]
    """The re-splitting MDP over a set of problems, one episode per ``reset``.

    ResplitGymEnv(problems, settings=None, k_base="auto", decision_interval=20,
                  observation="extended", threads=1)

    problems: a list of ``Problem`` or the path of a problem-set JSON file; ``reset`` draws one
    uniformly (from the generator seeded by ``reset(seed=...)``) unless ``options={"index": i}``.
    settings: solver settings JSON (default: ``admm_only_settings_json()``, the MDP's: certified
    stop, no polishing); ``max_iterations`` in it is the episode budget.
    k_base: the reward's baseline, the iterations the fixed structure needs on the problem;
    "auto" solves each problem once without splits (cached), an int uses that for every problem.
    decision_interval: ADMM iterations per step. observation: "extended" (16 features) or "paper"
    (the paper's 11; entries 11-15 are 0). threads: solver threads per environment (1: the
    parallelism is across environments, see VectorResplitGymEnv).
    """

    metadata: Dict[str, Any] = {"render_modes": []}
    render_mode = None

    def __init__(self, problems: Union[str, Sequence[Any]], settings: Optional[str] = None,
                 k_base: Union[str, int] = "auto", decision_interval: int = 20, observation: str = "extended",
                 threads: int = 1, _k_base_cache: Optional[Dict[int, int]] = None) -> None:
        self.problems = _load(problems)
        if not (k_base == "auto" or (isinstance(k_base, int) and k_base >= 0)):
            raise InputError(f"k_base: expected 'auto' or an int >= 0, got {k_base!r}")
        if not isinstance(threads, int) or threads < 0:
            raise InputError(f"threads: expected an int >= 0, got {threads!r}")
        self.settings = _settings_with_threads(settings, threads)
        self.k_base = k_base
        self.decision_interval = decision_interval
        self.observation = observation
        self._k_base_cache: Dict[int, int] = _k_base_cache if _k_base_cache is not None else {}
        self._rng = np.random.default_rng()
        self._env: Optional[_atrs.ResplitEnv] = None
        self._index = -1
        #: Space of one observation: (N, OBS_DIM) float32, N >= 1 segments.
        self.single_agent_observation_space = AgentBox(OBSERVATION_LOW, OBSERVATION_HIGH)
        #: Space of one action: (N, 4) float32 in [-1, 1].
        self.single_agent_action_space = AgentBox(-np.ones(4, np.float32), np.ones(4, np.float32))
        if _gym is not None:
            self.observation_space = self.single_agent_observation_space.to_gymnasium()
            self.action_space = self.single_agent_action_space.to_gymnasium()
        else:
            self.observation_space = self.single_agent_observation_space
            self.action_space = self.single_agent_action_space

    def baseline_iterations(self, index: int) -> int:
        """The k_base of problem `index`: the fixed structure's iterations (its budget if it fails)."""
        if self.k_base != "auto":
            return int(self.k_base)
        if index not in self._k_base_cache:
            r = _atrs.run_episode(self.problems[index], "none", self.settings, self.decision_interval)
            self._k_base_cache[index] = int(r["iterations"])
        return self._k_base_cache[index]

    def reset(self, *, seed: Optional[int] = None,
              options: Optional[Dict[str, Any]] = None) -> Tuple[np.ndarray, Dict[str, Any]]:
        """Starts an episode: returns (obs (N, OBS_DIM) float32, info).

        seed re-seeds the problem draw; options {"index": i} picks problem i instead.
        info: index, num_segments, n_max, iterations, k_base.
        """
        if seed is not None:
            self._rng = np.random.default_rng(seed)
        options = options or {}
        if "index" in options:
            index = options["index"]
            if not isinstance(index, (int, np.integer)) or not 0 <= index < len(self.problems):
                raise InputError(f"options.index: expected an int in [0, {len(self.problems)}), got {index!r}")
        else:
            index = int(self._rng.integers(len(self.problems)))
        self._index = int(index)
        k = self.baseline_iterations(self._index)
        self._env = _atrs.ResplitEnv(self.problems[self._index], k, self.settings, self.decision_interval,
                                     self.observation)
        return self._env.observations(), self._info(k_base=k)

    def step(self, actions: np.ndarray) -> Tuple[np.ndarray, np.ndarray, bool, bool, Dict[str, Any]]:
        """One decision step: returns (obs, rewards (N,) float32, terminated, truncated, info).

        actions: (N, 4) float32, N the rows of the last observation. info: split (int or None),
        next_index (list of int), num_segments, n_max, iterations, status, success.
        InputError (a ValueError) for actions of another shape or outside [-1, 1], or after the
        episode has ended (call reset).
        """
        env = self._require()
        r = env.step(actions)
        status = env.status
        terminated = bool(env.done and status in ("solved", "diverged"))
        truncated = bool(env.done and not terminated)
        info = self._info(split=r["split"], next_index=r["next_index"], status=status, success=bool(r["success"]))
        return env.observations(), np.asarray(r["rewards"], dtype=np.float32), terminated, truncated, info

    @property
    def num_agents(self) -> int:
        """N, the current number of segments (agents)."""
        return self._require().num_segments

    @property
    def core(self) -> "_atrs.ResplitEnv":
        """The C++ ResplitEnv of the current episode."""
        return self._require()

    def close(self) -> None:
        """Drops the current episode (reset starts a new one)."""
        self._env = None

    def _require(self) -> "_atrs.ResplitEnv":
        if self._env is None:
            raise InputError("reset: call reset() before step()")
        return self._env

    def _info(self, **extra: Any) -> Dict[str, Any]:
        env = self._require()
        info: Dict[str, Any] = {"index": self._index, "num_segments": env.num_segments, "n_max": env.n_max,
                                "iterations": env.iterations}
        info.update(extra)
        return info


class VectorResplitGymEnv:
    """num_envs ResplitGymEnv stepped together, each on a thread of a pool (the solver runs without
    the GIL, so the environments use several cores).

    VectorResplitGymEnv(problems, num_envs, workers=None, autoreset=True, **kwargs)

    kwargs go to every ResplitGymEnv (settings, k_base, decision_interval, observation, threads);
    the k_base cache is shared. workers: pool threads (default: one per core, at most num_envs; more
threads than cores only contend for the GIL). Since N differs between
    environments, observations and rewards are lists of arrays; terminated and truncated are (num_envs,)
    bool arrays. With autoreset, an environment that ends is reset in the same step: its entry
    of obs is the new episode's first observation, and its info holds "final_observation" and
    "final_info" of the episode that ended.
    """

    def __init__(self, problems: Union[str, Sequence[Any]], num_envs: int, workers: Optional[int] = None,
                 autoreset: bool = True, **kwargs: Any) -> None:
        if not isinstance(num_envs, int) or num_envs < 1:
            raise InputError(f"num_envs: expected an int >= 1, got {num_envs!r}")
        loaded = _load(problems)
        cache: Dict[int, int] = {}
        self.envs = [ResplitGymEnv(loaded, _k_base_cache=cache, **kwargs) for _ in range(num_envs)]
        self.num_envs = num_envs
        self.autoreset = autoreset
        self._pool = ThreadPoolExecutor(max_workers=workers or min(num_envs, os.cpu_count() or 1))
        self.single_observation_space = self.envs[0].single_agent_observation_space
        self.single_action_space = self.envs[0].single_agent_action_space

    def reset(self, *, seed: Optional[int] = None,
              options: Optional[Dict[str, Any]] = None) -> Tuple[List[np.ndarray], List[Dict[str, Any]]]:
        """Resets every environment (environment i with seed + i); returns (obs list, info list)."""
        seeds = [None if seed is None else seed + i for i in range(self.num_envs)]
        out = list(self._pool.map(lambda e, s: e.reset(seed=s, options=options), self.envs, seeds))
        return [o for o, _ in out], [i for _, i in out]

    def step(self, actions: Sequence[np.ndarray]) -> Tuple[List[np.ndarray], List[np.ndarray], np.ndarray,
                                                           np.ndarray, List[Dict[str, Any]]]:
        """Steps every environment with its (N_i, 4) actions; see the class docstring for the results."""
        if len(actions) != self.num_envs:
            raise InputError(f"actions: expected {self.num_envs} arrays, one per environment, got {len(actions)}")

        def one(env: ResplitGymEnv, act: np.ndarray) -> Tuple[Any, ...]:
            obs, rew, term, trunc, info = env.step(act)
            if self.autoreset and (term or trunc):
                info = dict(info, final_observation=obs, final_info=dict(info))
                obs, _ = env.reset()
            return obs, rew, term, trunc, info

        # Longest first (by the agents of the step), so that the pool's threads finish together.
        order = sorted(range(self.num_envs), key=lambda i: -len(actions[i]))
        futures = {i: self._pool.submit(one, self.envs[i], actions[i]) for i in order}
        out = [futures[i].result() for i in range(self.num_envs)]
        return ([o[0] for o in out], [o[1] for o in out], np.array([o[2] for o in out], dtype=bool),
                np.array([o[3] for o in out], dtype=bool), [o[4] for o in out])

    def close(self) -> None:
        """Stops the thread pool and drops the episodes."""
        self._pool.shutdown(wait=True)
        for e in self.envs:
            e.close()


if _gym is not None:  # pragma: no cover - exercised only where gymnasium is installed
    try:
        _gym.register(id="atrs/Resplit-v0", entry_point="atrs.env:ResplitGymEnv", disable_env_checker=True)
    except Exception:  # already registered (module reloaded)
        pass
