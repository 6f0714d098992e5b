"""ATRS: long-horizon quadrotor trajectory optimization by consensus ADMM over corridor chains,
with a learned policy that re-splits segments while the solver runs.

Units everywhere: positions m, velocities m/s, accelerations m/s^2, durations and times s (the
``*_ms`` fields of results are ms), energy the integral of |jerk|^2 (m^2/s^5).

Main entry points:

- ``load_problem_set(path) -> list[Problem]``; ``solve(problem, settings=None) -> SolveResult``
- ``Planner(method, policy_path)``: front end + solver + policy (``plan``, ``plan_map``)
- ``Replanner``: receding-horizon replanning on a point-cloud map
- ``Solver``: the step-wise solver with ``split``
- ``ResplitGymEnv`` / ``VectorResplitGymEnv``: the re-splitting MDP in Gymnasium's protocol;
  ``ResplitEnv`` is the C++ loop it wraps; ``Policy(name)`` evaluates a built-in or TorchScript policy
- ``run_episode(problem, policy)``: one episode in C++

Results are records (``SolveResult``, ``PlanResult``, ...): dicts whose keys are also attributes.
Bad input raises ``InputError`` (a ``ValueError``) whose message, and ``field``, name the argument.
"""
from ._types import (EpisodeResult, InputError, MapPlanResult, PlanResult, Record, ReplanResult, SegmentMetrics,
                     SolveResult, SolverInfo, StepResult)
from ._atrs import (ACT_DIM, ACTION_NAMES, OBS_DIM, OBSERVATION_NAMES, PAPER_OBS_DIM, Planner, PlanningMap, Policy,
                    Problem, Replanner, ResplitEnv, Solver, State, Trajectory, admm_only_settings_json,
                    default_settings_json, load_problem_set, run_episode, save_problem_set, solve,
                    tight_settings_json)
from .env import AgentBox, ResplitGymEnv, VectorResplitGymEnv

__version__ = "0.1.0"


def shipped_policy(name: str = "atrs_policy") -> str:
    """Path of a policy shipped with the package: "atrs_policy" (the one policy for every regime,
    data/models/atrs_policy.pt) or "atrs_policy_limit" (the at-limit specialist). For Planner,
    Replanner, Policy and run_episode."""
    import os

    path = os.path.join(os.path.dirname(__file__), "models", name + ".pt")
    if name not in ("atrs_policy", "atrs_policy_limit"):
        raise InputError(f"name: expected 'atrs_policy' or 'atrs_policy_limit', got {name!r}")
    if not os.path.exists(path):
        raise InputError(f"name: {path} is missing (the package was assembled without its models)")
    return path


__all__ = [
    "ACT_DIM", "ACTION_NAMES", "OBS_DIM", "OBSERVATION_NAMES", "PAPER_OBS_DIM",
    "AgentBox", "EpisodeResult", "InputError", "MapPlanResult", "PlanResult", "Planner", "PlanningMap", "Policy",
    "Problem", "Record", "ReplanResult", "Replanner", "ResplitEnv", "ResplitGymEnv", "SegmentMetrics",
    "SolveResult", "Solver", "SolverInfo", "State", "StepResult", "Trajectory", "VectorResplitGymEnv",
    "admm_only_settings_json", "default_settings_json", "load_problem_set", "run_episode", "save_problem_set",
    "shipped_policy", "solve", "tight_settings_json",
]
