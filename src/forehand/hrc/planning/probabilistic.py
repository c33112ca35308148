"""Planning with probabilities: occupancy at a risk level, orders by expected cost.

A probabilistic forecast (the track forecaster's) gives, at each replan, per workpiece the
probability it is occupied in each 0.25 s bin ahead (a
:class:`~forehand.forecasting.forecast.WorkpieceOccupancy`) and a few futures of both hands with
their probabilities. The :class:`ProbabilisticPlanner` is the proactive planner on them:

- **windows at a risk level**: a bin whose occupancy probability is at least ``risk`` is busy,
  so a workpiece gets as many service windows as free stretches between its busy runs (the
  D-TSPTW takes several windows per node); past the occupancy's horizon nothing is busy;
- **rollouts by expected cost**: each candidate order is simulated against every future whose
  probability is at least ``min_future_weight`` (renormalised) with the supervisor in the
  loop, and the order of least expected finish time plus stop cost wins.

The forecast comes through the constructor (``predict(now)``), as the oracle's truth does; it
must have ``t0``, ``occupancy`` and ``futures``: a list of (probability, points (K, 2, 3),
times (K,)), NaN rows for a hand not expected in view.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from forehand.hrc.planning.common import OPEN, check_number
from forehand.hrc.planning.contract import PlanningState
from forehand.hrc.planning.intervals import free_windows, relative_intervals
from forehand.hrc.planning.oracle import OracleConfig, OraclePlanner, dense_future
from forehand.hrc.planning.tracks import Track
from forehand.sequencing.dynamic import Cycle, DynamicInstance

Predict = Callable[[float], Any]


@dataclass(frozen=True)
class ProbabilisticConfig(OracleConfig):
    """The proactive planner's settings plus ``risk`` (the occupancy probability that makes a
    bin busy) and ``min_future_weight`` (futures less likely than this are not rolled out)."""

    risk: float = 0.7  # tuned on development shifts: benchmarks/results/track_planner_tuning.md
    min_future_weight: float = 0.15

    def __post_init__(self) -> None:
        super().__post_init__()
        check_number("probabilistic", "risk", self.risk)
        check_number("probabilistic", "min_future_weight", self.min_future_weight)
        if not 0.0 < self.risk <= 1.0:
            raise ValueError(f"probabilistic.risk must be in (0, 1], got {self.risk}")
        if self.min_future_weight >= 1.0:
            raise ValueError(
                f"probabilistic.min_future_weight must be < 1, got {self.min_future_weight}"
            )


class ProbabilisticPlanner(OraclePlanner):
    """The proactive planner on a probabilistic forecast (module docstring)."""

    name = "probabilistic"
    settings_type = ProbabilisticConfig

    def __init__(self, workcell, camera=None, *, predict: Predict | None = None, **kwargs):
        super().__init__(workcell, camera, truth=None, **kwargs)
        self.predict = predict
        self._prediction = None
        self._weighted: list[tuple[float, tuple[np.ndarray, np.ndarray]]] = []

    def _issue(self, state: PlanningState) -> str | None:
        if self.predict is None:
            return "no probabilistic forecast (ProbabilisticPlanner(predict=...) not given)"
        prediction = self.predict(state.time)
        if prediction is None:
            return "no forecast yet"
        futures = list(prediction.futures)
        if not futures:
            return "the forecast has no futures"
        weights = np.array([float(w) for w, _, _ in futures])
        if not np.isfinite(weights).all() or (weights < 0).any() or weights.sum() <= 0:
            raise ValueError(f"future probabilities must be finite, >= 0 and not all 0: {weights}")
        keep = weights >= min(self.settings.min_future_weight, weights.max())
        weights = weights[keep] / weights[keep].sum()
        kept = [f for f, k in zip(futures, keep) if k]
        self._weighted = [(float(w), dense_future(p, t, state, "a future"))
                          for w, (_, p, t) in zip(weights, kept)]  # fmt: skip
        self._prediction = prediction
        self._future = self._weighted[int(np.argmax(weights))][1]  # the most likely
        return None

    def _futures(self, state: PlanningState) -> list[tuple[float, list[Track]]]:
        return [(w, [(times, points[h]) for h in range(2)]) for w, (points, times) in
                self._weighted]  # fmt: skip

    def _instance(self, state: PlanningState, matrix: np.ndarray, visited: list[int]):
        occupancy = self._prediction.occupancy
        n = len(self.workcell.workpieces)
        if occupancy.probabilities.shape[0] != n:
            raise ValueError(
                f"occupancy has {occupancy.probabilities.shape[0]} workpieces, the workcell {n}"
            )
        busy = occupancy.busy_intervals(float(self._prediction.t0), self.settings.risk)
        present = [i for i in range(1, n + 1) if i not in set(visited)]
        windows = [OPEN]
        for i in present:
            relative = relative_intervals(busy[i - 1], state.time)
            windows.append(tuple(free_windows(relative, 0.0, self.config.horizon,
                                              self._service[i])))  # fmt: skip
        cycle = Cycle((0, *present), tuple(windows))
        return DynamicInstance(matrix, (cycle,), name=f"probabilistic@{state.time:.3f}")


__all__ = ["ProbabilisticConfig", "ProbabilisticPlanner"]
