"""What every planner shares: state checks, the start matrix, TSPTW solves, decisions, fallback.

Node ids follow :mod:`forehand.hrc.arm.travel`: 0 is home, node ``i`` workpiece ``i - 1``; the
planners build matrices whose row 0 is the move from the robot's *current* pose (its service
there finished) and whose column 0 is the return home. Orders that no window allows degrade
gracefully: the workpieces that can be served in time come first, the late ones after them in
the solver's order, listed in ``PlanDecision.infeasible``. ``planned_starts`` are absolute
simulation seconds.
"""

from __future__ import annotations

import dataclasses
import math
import time
from collections.abc import Sequence
from dataclasses import replace
from typing import Any, Protocol, TypeVar

import numpy as np

from forehand.hrc.planning.contract import PlanDecision, PlanningState
from forehand.sequencing.exact import solve_exact
from forehand.sequencing.params import GVNSParams
from forehand.sequencing.plan import Plan, evaluate
from forehand.sequencing.problem import ProblemData
from forehand.sequencing.solve import solve

OPEN = ((0.0, math.inf),)
# Planners replan every period: a short GVNS (the default is for one-off benchmark solves).
FAST_GVNS = GVNSParams(num_starts=3, level_max=6, tries_per_level=5)

S = TypeVar("S")


def with_overrides(settings: S, overrides: dict[str, Any], owner: str) -> S:
    """``settings`` (a frozen dataclass) with the fields in ``overrides`` replaced (a None value
    keeps the setting, as the planners' keyword arguments always did); a TypeError naming
    ``owner`` and the known fields for a name that is not one of them."""
    overrides = {name: value for name, value in overrides.items() if value is not None}
    known = {f.name for f in dataclasses.fields(settings) if f.init}
    unknown = sorted(set(overrides) - known)
    if unknown:
        raise TypeError(f"{owner}: unknown settings {unknown}; known: {', '.join(sorted(known))}")
    return replace(settings, **overrides) if overrides else settings


def check_number(owner: str, name: str, value: float, *, positive: bool = False) -> None:
    """ValueError naming ``owner.name`` unless ``value`` is a finite number >= 0 (> 0)."""
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise ValueError(f"{owner}.{name} must be a number, got {value!r}")
    if not math.isfinite(value) or value < 0 or (positive and value == 0):
        kind = "positive" if positive else "non-negative"
        raise ValueError(f"{owner}.{name} must be finite and {kind}, got {value}")


def checked_state(state: PlanningState, num_workpieces: int) -> tuple[int, ...]:
    """The remaining workpieces as ints; ValueError naming the bad field otherwise."""
    remaining = tuple(int(w) for w in state.remaining)
    bad = [w for w in remaining if not 0 <= w < num_workpieces]
    if bad:
        raise ValueError(f"state.remaining has workpieces {bad} outside 0..{num_workpieces - 1}")
    if len(set(remaining)) != len(remaining):
        raise ValueError(f"state.remaining lists a workpiece twice: {sorted(remaining)}")
    if not 0 <= int(state.robot_node) <= num_workpieces:
        raise ValueError(
            f"state.robot_node must be in 0..{num_workpieces} (0 home, i workpiece i-1), "
            f"got {state.robot_node}"
        )
    if not math.isfinite(state.time):
        raise ValueError(f"state.time must be finite, got {state.time}")
    return remaining


def start_matrix(full: np.ndarray, service: np.ndarray, robot_node: int) -> np.ndarray:
    """``full`` with row 0 the bare move from the robot's pose (``robot_node``, service done)."""
    matrix = np.array(full, dtype=np.float64)
    if robot_node != 0:
        matrix[0, 1:] = full[robot_node, 1:] - service[robot_node]
        matrix[0, robot_node] = 0.0  # already there
    return matrix


def feasible_first(
    data: ProblemData, nodes: Sequence[int], plan: Plan
) -> tuple[tuple[int, ...], tuple[float, ...], tuple[int, ...]]:
    """(order, starts, infeasible) in global node ids; late customers moved to the end.

    ``nodes[c]`` is the global id of the plan's local node ``c`` (the depot is ``nodes[0]``).
    Dropping late customers from the front never makes the others later (a service starts no
    later when the robot arrives earlier), so the rest keep their windows.
    """
    late = {c for c in plan.late_nodes if c != 0}
    if late:
        tour = [c for c in plan.tour if c not in late] + [c for c in plan.tour if c in late]
        plan = evaluate(data, tour)
    order = tuple(int(nodes[c]) for c in plan.tour)
    starts = tuple(float(s) for s in plan.start[1:-1])
    infeasible = tuple(int(nodes[c]) for c in plan.tour if c in late)
    return order, starts, infeasible


def solve_tsptw(
    matrix: np.ndarray,
    nodes: Sequence[int],
    windows: Sequence[tuple[tuple[float, float], ...]],
    *,
    exact_up_to: int,
    gvns: GVNSParams | None,
    seed: int,
) -> tuple[tuple[int, ...], tuple[float, ...], tuple[int, ...]]:
    """Order ``nodes`` (global ids) from node 0 of ``matrix``; exact DP for few, else GVNS."""
    if not nodes:
        return (), (), ()
    index = [0, *nodes]
    data = ProblemData(matrix[np.ix_(index, index)], (OPEN, *windows))
    if len(nodes) <= exact_up_to:
        result = solve_exact(data)
    else:
        result = solve(data, params=gvns, seed=seed)
    return feasible_first(data, index, result.plan)


def decision(
    order_nodes: Sequence[int],
    starts: Sequence[float],
    infeasible_nodes: Sequence[int],
    now: float,
    started: float,
    note: str = "",
    extras: dict | None = None,
) -> PlanDecision:
    """A decision in workpiece indices from node ids and relative start times."""
    return PlanDecision(
        order=tuple(v - 1 for v in order_nodes),
        planned_starts=tuple(now + s for s in starts),
        infeasible=tuple(v - 1 for v in infeasible_nodes),
        note=note,
        solve_seconds=time.perf_counter() - started,
        extras=extras or {},
    )


class _Plans(Protocol):
    def plan(self, state: PlanningState) -> PlanDecision: ...


def fallback(planner: _Plans, state: PlanningState, started: float, why: str) -> PlanDecision:
    """``planner``'s (the reactive planner's) decision, noting ``why`` the caller fell back."""
    decision = planner.plan(state)
    return replace(
        decision,
        note=f"{why}: planned reactively (hands seen now only)",
        solve_seconds=time.perf_counter() - started,
        extras={**decision.extras, "fallback": "reactive"},
    )
