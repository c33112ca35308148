"""The reactive planner: free workpieces first, then those with a hand on them now.

A workpiece is busy when a hand seen now would stop the robot serving it (robot-aware,
:class:`~forehand.hrc.safety.clearance.ArmClearance`) or is within the safety radius of its
footprint; busy workpieces may start only ``hold_seconds`` from now. It also is what the
forecast-driven planners fall back to when they have no usable forecast.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np

from forehand.hrc.arm.travel import service_times, travel_time_matrix
from forehand.hrc.cell.workcell import Workcell
from forehand.hrc.planning.common import (
    FAST_GVNS,
    OPEN,
    check_number,
    checked_state,
    decision,
    solve_tsptw,
    start_matrix,
    with_overrides,
)
from forehand.hrc.planning.contract import PlanDecision, PlanningState
from forehand.hrc.planning.occupancy_config import OccupancyConfig
from forehand.hrc.safety.clearance import ArmClearance
from forehand.hrc.safety.supervisor import SafetyConfig, footprint_distance
from forehand.sequencing.params import GVNSParams


@dataclass(frozen=True)
class ReactiveConfig:
    """``occupancy``: the radius (or, robot-aware, the clearance margin) that makes a hand seen
    now busy its workpiece; ``hold_seconds``: how long it stays busy; the solver's settings."""

    occupancy: OccupancyConfig = field(default_factory=OccupancyConfig)
    hold_seconds: float = 2.0
    exact_up_to: int = 8
    gvns: GVNSParams = FAST_GVNS
    seed: int = 0
    robot_aware: bool = True

    def __post_init__(self) -> None:
        check_number("reactive", "hold_seconds", self.hold_seconds)
        check_number("reactive", "exact_up_to", self.exact_up_to)
        check_number("reactive", "seed", self.seed)


class ReactivePlanner:
    """Free workpieces first, then those with a hand on them now (each after ``hold_seconds``).

    A workpiece is busy when a hand seen now (a finite row of ``state.hands_now_m``) would stop
    the robot serving it (or, ``robot_aware=False``, is within ``occupancy.safety_radius`` of its
    footprint on the table plane). Both groups are ordered by the sequencer: the free ones as
    the shortest tour from the robot's pose, the busy ones from the last free one (or the
    robot), with windows that open ``hold_seconds`` from now.

    ``settings`` (:class:`ReactiveConfig`); keyword ``overrides`` replace its fields, ``config``
    its ``occupancy``. ``safety``: the supervisor's settings the clearance measures against.
    """

    name = "reactive"

    def __init__(
        self,
        workcell: Workcell,
        *,
        settings: ReactiveConfig | None = None,
        safety: SafetyConfig | None = None,
        config: OccupancyConfig | None = None,
        **overrides,
    ) -> None:
        overrides["occupancy"] = config
        self.settings = with_overrides(settings or ReactiveConfig(), overrides, "ReactivePlanner")
        self.workcell = workcell
        self.config = self.settings.occupancy
        self.clearance = ArmClearance(workcell, safety) if self.settings.robot_aware else None
        self._full = travel_time_matrix(workcell)
        self._service = service_times(workcell)

    @property
    def hold_seconds(self) -> float:
        return self.settings.hold_seconds

    def busy_now(self, hands_now_m: np.ndarray) -> np.ndarray:
        """(n,) bool: a hand seen now would stop the robot serving the workpiece (robot-aware,
        :class:`~forehand.hrc.safety.clearance.ArmClearance`), or is within the safety radius of its
        footprint (``robot_aware=False``)."""
        hands = np.asarray(hands_now_m, dtype=np.float64).reshape(-1, 3)[:, :2]
        hands = hands[np.isfinite(hands).all(axis=1)]
        busy = np.zeros(len(self.workcell.workpieces), dtype=bool)
        if len(hands) and self.clearance is not None:
            margin = self.clearance.serving_all(hands)  # (n, hands)
            busy = (margin <= self.config.clearance_margin).any(axis=1)
        elif len(hands):
            for w, piece in enumerate(self.workcell.workpieces):
                distance = footprint_distance(hands, piece.footprint())
                busy[w] = bool((distance <= self.config.safety_radius).any())
        return busy

    def plan(self, state: PlanningState) -> PlanDecision:
        started = time.perf_counter()
        remaining = checked_state(state, len(self.workcell.workpieces))
        busy = self.busy_now(state.hands_now_m)
        free_nodes = [w + 1 for w in remaining if not busy[w]]
        busy_nodes = [w + 1 for w in remaining if busy[w]]
        matrix = start_matrix(self._full, self._service, int(state.robot_node))
        s = self.settings
        solve_args = dict(exact_up_to=s.exact_up_to, gvns=s.gvns, seed=s.seed)
        order, starts, late = solve_tsptw(
            matrix, free_nodes, [OPEN] * len(free_nodes), **solve_args
        )
        if busy_nodes:
            offset = 0.0
            if order:  # continue from the last free workpiece, once its service has started
                last, offset = order[-1], starts[-1]
                matrix = matrix.copy()
                matrix[0] = self._full[last]
                matrix[0, 0] = matrix[0, last] = 0.0
            opens = max(0.0, s.hold_seconds - offset)
            windows = [((opens, math.inf),)] * len(busy_nodes)
            more, more_starts, more_late = solve_tsptw(matrix, busy_nodes, windows, **solve_args)
            order, late = order + more, late + more_late
            starts = starts + tuple(offset + s for s in more_starts)
        note = f"hands on workpieces {[v - 1 for v in busy_nodes]}" if busy_nodes else ""
        return decision(order, starts, late, state.time, started, note)
