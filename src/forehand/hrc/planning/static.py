"""The static planner: the shortest tour of the empty table, computed once.

Every call returns that tour restricted to the remaining workpieces; the safety supervisor alone
handles the hands. The baseline every other planner is measured against.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from forehand.hrc.arm.travel import service_times, travel_time_matrix
from forehand.hrc.cell.workcell import Workcell
from forehand.hrc.planning.common import (
    OPEN,
    check_number,
    checked_state,
    decision,
    solve_tsptw,
    start_matrix,
    with_overrides,
)
from forehand.hrc.planning.contract import PlanDecision, PlanningState
from forehand.sequencing.params import GVNSParams
from forehand.sequencing.plan import evaluate
from forehand.sequencing.problem import ProblemData


@dataclass(frozen=True)
class StaticConfig:
    """The static planner's one solve: exact DP up to ``exact_up_to`` workpieces, else GVNS."""

    exact_up_to: int = 12
    gvns: GVNSParams = field(default_factory=GVNSParams)  # once per run: the full search
    seed: int = 0

    def __post_init__(self) -> None:
        check_number("static", "exact_up_to", self.exact_up_to)
        check_number("static", "seed", self.seed)


class StaticPlanner:
    """The shortest tour of the empty table from home, computed once, restricted each call.

    ``settings`` (:class:`StaticConfig`); keyword ``overrides`` replace its fields."""

    name = "static"

    def __init__(
        self, workcell: Workcell, *, settings: StaticConfig | None = None, **overrides
    ) -> None:
        self.settings = with_overrides(settings or StaticConfig(), overrides, "StaticPlanner")
        self.workcell = workcell
        self._full = travel_time_matrix(workcell)
        self._service = service_times(workcell)
        nodes = list(range(1, len(workcell.workpieces) + 1))
        s = self.settings
        order, _, _ = solve_tsptw(
            self._full, nodes, [OPEN] * len(nodes), exact_up_to=s.exact_up_to, gvns=s.gvns,
            seed=s.seed,
        )  # fmt: skip
        self.order: tuple[int, ...] = tuple(v - 1 for v in order)

    def plan(self, state: PlanningState) -> PlanDecision:
        started = time.perf_counter()
        remaining = set(checked_state(state, len(self.workcell.workpieces)))
        nodes = [w + 1 for w in self.order if w in remaining]
        if not nodes:
            return decision((), (), (), state.time, started)
        matrix = start_matrix(self._full, self._service, int(state.robot_node))
        index = [0, *nodes]
        data = ProblemData(matrix[np.ix_(index, index)], (OPEN,) * len(index))
        plan = evaluate(data, range(1, len(index)))
        return decision(nodes, plan.start[1:-1].tolist(), (), state.time, started)
