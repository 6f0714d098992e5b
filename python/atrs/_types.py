"""Result records and the input error of the atrs module.

Every result the C++ core returns is a record: a ``dict`` whose keys are also attributes, so that
``r.success`` and ``r["success"]`` are the same value (dict access is kept for existing code, and a
record serializes with ``json.dumps`` once its trajectory is removed). The fields of each record are
listed in its class docstring, with units.
"""
from __future__ import annotations

import re
from typing import TYPE_CHECKING, Any, List, Optional

if TYPE_CHECKING:
    import numpy as np
    import numpy.typing as npt

    from ._atrs import Trajectory


class Record(dict):  # type: ignore[type-arg]
    """A dict whose keys are also read-only attributes."""

    __slots__ = ()

    def __getattr__(self, name: str) -> Any:
        try:
            return self[name]
        except KeyError:
            raise AttributeError(f"{type(self).__name__} has no field '{name}' (fields: {', '.join(self)})") from None

    def __dir__(self) -> List[str]:
        return list(super().__dir__()) + list(self.keys())

    def __repr__(self) -> str:
        inner = ", ".join(f"{k}={v!r}" for k, v in self.items() if k != "trajectory")
        return f"{type(self).__name__}({inner})"


class SolverInfo(Record):
    """The solver's state after a solve or a step.

    status (str): 'unsolved', 'solved', 'max_iterations', 'diverged', 'time_limit';
    iterations (int): ADMM iterations run; num_segments (int); num_splits (int);
    primal_residual (float, m) and dual_residual (float): the last check's residuals;
    energy (float, m^2/s^5): the jerk energy of the returned trajectory;
    lower_bound (float): the certified lower bound on the optimal energy (0 if none);
    relative_gap (float): (energy - lower_bound) / max(lower_bound, stop.gap_abs), an upper bound
    on the energy's suboptimality;
    sample_violation (float): the worst violation at the samples as a fraction of its success
    tolerance (<= 1: within);
    dense_checks (int): dense feasibility checks run by the stopping test;
    refinements (int): the certificate's dual refinements run; refine_rounds (int) and
    refine_iterations (int): their cutting-plane rounds and interior-point iterations;
    refine_rows (int): rows and balls in the last refinement's working set;
    refined (bool): the returned trajectory is the refinement's QP solution (polishing);
    setup_time, solve_time (float, s); refine_time (float, s): the part of solve_time spent in
    the refinements; message (str): why the solver diverged.
    """

    status: str
    iterations: int
    num_segments: int
    num_splits: int
    primal_residual: float
    dual_residual: float
    energy: float
    lower_bound: float
    relative_gap: float
    sample_violation: float
    dense_checks: int
    refinements: int
    refine_rounds: int
    refine_iterations: int
    refine_rows: int
    refined: bool
    setup_time: float
    solve_time: float
    refine_time: float
    message: str


class SolveResult(SolverInfo):
    """A finished solve: the SolverInfo fields and

    success (bool): solved and the dense feasibility re-check within tolerances;
    feasibility (str): the dense re-check's report; trajectory (Trajectory).
    """

    success: bool
    feasibility: str
    trajectory: "Trajectory"


class PlanResult(SolverInfo):
    """Planner.plan: the SolverInfo fields and success (bool), iterations (int), num_splits (int),
    inference_ms (float, ms of policy inference), total_ms (float, ms of the whole plan) and
    trajectory (Trajectory)."""

    success: bool
    inference_ms: float
    total_ms: float
    trajectory: "Trajectory"


class MapPlanResult(Record):
    """Planner.plan_map: success (bool), front_end (str: the front end's status), message (str),
    iterations (int) and trajectory (Trajectory)."""

    success: bool
    front_end: str
    message: str
    iterations: int
    trajectory: "Trajectory"


class EpisodeResult(Record):
    """run_episode: success (bool), iterations (int: ADMM iterations of the episode), splits (int),
    segments (int: N at the end), energy (float, m^2/s^5), segments_per_step (list of int: N after the
    first decision interval and after every decision step) and trajectory (Trajectory)."""

    success: bool
    iterations: int
    splits: int
    segments: int
    energy: float
    segments_per_step: List[int]
    trajectory: "Trajectory"


class StepResult(Record):
    """ResplitEnv.step: rewards (list of float, one per agent of the step, in the order of the
    actions), split (int or None: the segment that was split), next_index (list of int: agent i's
    row in the next observation), done (bool) and success (bool)."""

    rewards: List[float]
    split: Optional[int]
    next_index: List[int]
    done: bool
    success: bool


class ReplanResult(Record):
    """Replanner.replan: success (bool), front_end (str), message (str), iterations (int),
    splits (int), route_s (float, m along the route), braking_piece (bool), and the cycle's
    astar_ms, corridor_ms, solve_ms, inference_ms and total_ms (float, ms)."""

    success: bool
    front_end: str
    message: str
    iterations: int
    splits: int
    route_s: float
    braking_piece: bool
    astar_ms: float
    corridor_ms: float
    solve_ms: float
    inference_ms: float
    total_ms: float


class SegmentMetrics(Record):
    """Solver.segment_metrics: one (N,) float64 array per field. primal_residual (m),
    dual_residual, epsilon (squared boundary residual), dual_norm, energy (m^2/s^5),
    duration (s), left_residual, right_residual, constraint_residual, corridor_multiplier,
    velocity_multiplier, acceleration_multiplier, peak_speed_ratio, peak_acceleration_ratio and
    mean_speed_ratio (over the limits v_max and a_max)."""

    primal_residual: "npt.NDArray[np.float64]"
    dual_residual: "npt.NDArray[np.float64]"
    epsilon: "npt.NDArray[np.float64]"
    dual_norm: "npt.NDArray[np.float64]"
    energy: "npt.NDArray[np.float64]"
    duration: "npt.NDArray[np.float64]"
    left_residual: "npt.NDArray[np.float64]"
    right_residual: "npt.NDArray[np.float64]"
    constraint_residual: "npt.NDArray[np.float64]"
    corridor_multiplier: "npt.NDArray[np.float64]"
    velocity_multiplier: "npt.NDArray[np.float64]"
    acceleration_multiplier: "npt.NDArray[np.float64]"
    peak_speed_ratio: "npt.NDArray[np.float64]"
    peak_acceleration_ratio: "npt.NDArray[np.float64]"
    mean_speed_ratio: "npt.NDArray[np.float64]"



_FIELD = re.compile(r"^([A-Za-z_][\w.\[\]]*):")


class InputError(ValueError):
    """Bad input: a ValueError whose message starts with the name of the bad field.

    field (str or None): that name (e.g. 'actions', 'problems[0].segments[0].duration',
    'rate_hz'), or None when the message does not start with one.
    """

    def __init__(self, message: str) -> None:
        super().__init__(message)
        m = _FIELD.match(message)
        self.field: Optional[str] = m.group(1) if m else None
