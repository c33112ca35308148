"""The oracle planner: the proactive planner on the true future hands instead of a forecast.

A reference for what planning on the truth gives (not an upper bound: the windows and rollouts
are heuristics). The truth comes through the constructor, never through the planning state: a
callable ``truth(now) -> (points (K, 2, 3), times (K,))`` giving both hands' true palm centres
(metres, NaN rows for absent hands) at K future times (absolute seconds, the planning state's
clock), e.g. the simulator's episode every 0.1 s for 8 s.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from forehand.hrc.cell.camera import Camera
from forehand.hrc.cell.workcell import Workcell
from forehand.hrc.planning.common import OPEN
from forehand.hrc.planning.contract import PlanningState
from forehand.hrc.planning.intervals import busy_intervals, free_windows, relative_intervals
from forehand.hrc.planning.occupancy_config import OccupancyConfig
from forehand.hrc.planning.proactive import ProactiveConfig, ProactivePlanner
from forehand.hrc.planning.tracks import Track
from forehand.sequencing.dynamic import Cycle, DynamicInstance

Truth = Callable[[float], tuple[np.ndarray, np.ndarray]]


def _known_future() -> OccupancyConfig:
    return OccupancyConfig(uncertainty_growth=0.0)  # the future is known: no growth


def dense_future(
    points: np.ndarray, times: np.ndarray, state: PlanningState, what: str
) -> tuple[np.ndarray, np.ndarray]:
    """Dense hand tracks (points (K, 2, 3) at times (K,), NaN rows = hand absent) as the
    planner plans on them: (2, K', 2) table points and (K',) times, the hands seen now
    prepended when the tracks start later than now. ValueError naming ``what`` for tracks of
    the wrong shape or with unordered times."""
    points = np.asarray(points, dtype=np.float64)
    times = np.asarray(times, dtype=np.float64)
    if points.ndim != 3 or points.shape[1:] != (2, 3) or times.shape != points.shape[:1]:
        raise ValueError(
            f"{what} must give points (K, 2, 3) and times (K,), got {points.shape} and "
            f"{times.shape}"
        )
    if not np.isfinite(times).all() or (np.diff(times) < 0).any():
        raise ValueError(f"{what} times must be finite and non-decreasing")
    points = points[..., :2]
    if len(times) == 0 or times[0] > state.time:
        now = np.asarray(state.hands_now_m, dtype=np.float64).reshape(1, 2, -1)[..., :2]
        points = np.concatenate([now, points])
        times = np.concatenate([[state.time], times])
    return points.transpose(1, 0, 2), times


@dataclass(frozen=True)
class OracleConfig(ProactiveConfig):
    """The proactive planner's settings; by default without uncertainty growth."""

    occupancy: OccupancyConfig = field(default_factory=_known_future)


class OraclePlanner(ProactivePlanner):
    """The proactive planner on the true future hands of ``truth`` (module docstring).

    The true palm tracks (K samples, any K, both hands; NaN = hand absent) go through the same
    busy-interval rule as a forecast (:mod:`forehand.hrc.planning.intervals`, without the
    contact hold and, by default, without uncertainty growth), as one planning cycle; the
    rollouts see them as far as they go. The hands seen now are prepended when the true future
    starts later than now. Without ``truth`` it plans reactively and says so.
    """

    name = "oracle"
    settings_type = OracleConfig

    def __init__(
        self,
        workcell: Workcell,
        camera: Camera | None = None,
        *,
        truth: Truth | None = None,
        **kwargs,
    ) -> None:
        super().__init__(workcell, camera, **kwargs)
        self.truth = truth
        # The truth fetched for the plan call under way: (2, K, 2) points and (K,) times.
        self._future: tuple[np.ndarray, np.ndarray] | None = None

    def _issue(self, state: PlanningState) -> str | None:
        if self.truth is None:
            return "no true future hands (OraclePlanner(truth=...) not given)"
        self._future = dense_future(*self.truth(state.time), state, "truth(now)")
        return None

    def _prepared(self, state: PlanningState) -> PlanningState:
        return state  # no forecast to anchor: the truth is where the hands are

    def _tracks(self, state: PlanningState) -> list[Track]:
        points, times = self._future
        return [(times, points[h]) for h in range(2)]

    def _instance(self, state: PlanningState, matrix: np.ndarray, visited: list[int]):
        points, times = self._future
        usable = np.isfinite(points).all(axis=-1)
        busy = busy_intervals(
            points, times, usable, state.time, self.workcell, self.config, hold=False,
            clearance=self.clearance,
        )  # fmt: skip
        n = len(self.workcell.workpieces)
        present = [i for i in range(1, n + 1) if i not in set(visited)]
        windows = [OPEN]
        for i in present:
            relative = relative_intervals(busy[i - 1], state.time)
            horizon = self.config.horizon
            windows.append(tuple(free_windows(relative, 0.0, horizon, self._service[i])))
        cycle = Cycle((0, *present), tuple(windows))
        return DynamicInstance(matrix, (cycle,), name=f"oracle@{state.time:.3f}")

    def _horizon_end(self, state: PlanningState) -> float:
        return self.config.horizon


__all__ = ["OracleConfig", "OraclePlanner", "Truth", "dense_future"]
