"""The paper's planner: its mapping (4 image regions, pixel distances) and 5-keyframe chain.

The order is the last keyframe's plan (:func:`forehand.hrc.planning.paper_mapping.paper_instance`,
solved by the warm-started DynamicVNS chain), region r mapped to the r-th workpiece from the left
in the image. ``planned_starts`` stay empty: the paper's times are not seconds.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from forehand.hrc.cell.workcell import Workcell
from forehand.hrc.planning.common import (
    check_number,
    checked_state,
    decision,
    fallback,
    feasible_first,
    with_overrides,
)
from forehand.hrc.planning.contract import PlanDecision, PlanningState
from forehand.hrc.planning.occupancy_config import OccupancyConfig
from forehand.hrc.planning.paper_mapping import PAPER_NUM_REGIONS, paper_instance
from forehand.hrc.planning.reactive import ReactivePlanner
from forehand.sequencing.dynamic_vns import DynamicVNSParams, solve_dynamic


@dataclass(frozen=True)
class PaperConfig:
    """The sequencer's ``params`` and ``seed``; the reactive fallback's ``hold_seconds`` and
    ``occupancy`` (used without a forecast)."""

    params: DynamicVNSParams = field(default_factory=DynamicVNSParams)
    seed: int = 0
    hold_seconds: float = 2.0
    occupancy: OccupancyConfig = field(default_factory=OccupancyConfig)

    def __post_init__(self) -> None:
        check_number("paper", "hold_seconds", self.hold_seconds)
        check_number("paper", "seed", self.seed)


class PaperPlanner:
    """The paper's mapping and 5-keyframe chain; region r is the r-th workpiece from the left.

    Needs a 4-workpiece cell (the paper's 4 fixed regions). The regions are fixed image strips
    whatever the workcell looks like, as in the paper; only their left-to-right rank is matched
    to the workpieces' image x. The robot's position is ignored (the paper's depot is fixed).
    ``extras["plan"]``: the 5 keyframes' region tours (the paper's 5 x 5 plan, region ids 1..4).

    ``settings`` (:class:`PaperConfig`); keyword ``overrides`` replace its fields, ``config``
    its ``occupancy``.
    """

    name = "paper"

    def __init__(
        self,
        workcell: Workcell,
        *,
        settings: PaperConfig | None = None,
        config: OccupancyConfig | None = None,
        **overrides,
    ) -> None:
        n = len(workcell.workpieces)
        if n != PAPER_NUM_REGIONS:
            raise ValueError(
                f"the paper's mapping has {PAPER_NUM_REGIONS} regions; the workcell has {n} "
                "workpieces"
            )
        overrides["occupancy"] = config
        self.settings = with_overrides(settings or PaperConfig(), overrides, "PaperPlanner")
        self.workcell = workcell
        xs = workcell.workpiece_pixels()[:, 0]
        self.region_workpiece: tuple[int, ...] = tuple(
            int(w) for w in np.argsort(xs, kind="stable")
        )
        self._previous: tuple[int, ...] | None = None
        self._reactive = ReactivePlanner(
            workcell, config=self.settings.occupancy, hold_seconds=self.settings.hold_seconds
        )

    def reset(self) -> None:
        self._previous = None

    def plan(self, state: PlanningState) -> PlanDecision:
        started = time.perf_counter()
        remaining = set(checked_state(state, len(self.workcell.workpieces)))
        forecast = state.forecast
        if forecast is None:
            return fallback(self._reactive, state, started, "no forecast")
        times = np.concatenate([[float(forecast.t0)], np.ravel(forecast.key_offsets)])
        if not np.isfinite(times).all() or not np.isfinite(forecast.positions_px).all():
            return fallback(self._reactive, state, started, "forecast pixels or times are NaN")
        if not remaining:
            return decision((), (), (), state.time, started)
        visited = [r + 1 for r, w in enumerate(self.region_workpiece) if w not in remaining]
        instance = paper_instance(forecast, int(forecast.frame_size[1]), visited)
        s = self.settings
        result = solve_dynamic(instance, params=s.params, seed=s.seed, initial_tour=self._previous)
        last = result.cycles[-1]
        data = instance.cycle_problem(instance.num_cycles - 1)
        regions, _, late = feasible_first(data, last.nodes, last.plan)
        self._previous = regions
        to_piece = self.region_workpiece
        return PlanDecision(
            order=tuple(to_piece[r - 1] for r in regions),
            infeasible=tuple(to_piece[r - 1] for r in late),
            solve_seconds=time.perf_counter() - started,
            extras={"plan": result.tours},
        )
