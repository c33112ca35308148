"""PyVRP 0.14 (iterated local search) as a TSPTW peer.

The TSPTW maps to one vehicle whose shift is the depot window ``[a_0, b_0]``; customers are
clients with their window, service duration 0 (the matrix already holds the service time of
the origin) and the matrix serves as both distance and duration. PyVRP waits for free at an
early client, which is the TSPTW's timing rule.

Several windows per node: a PyVRP client has one window, so the adapter uses the envelope
``[first ready, last due]``. That relaxes the gaps, so PyVRP may serve a node inside a gap; the
returned plan is always forehand's exact evaluation, which waits for the next window and
reports any lateness this causes. Treat PyVRP results on multi-window instances as approximate.
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from typing import Any

import numpy as np

from ..plan import evaluate
from ..problem import ProblemData
from ..result import Result
from ._common import (
    IntegerInstance,
    check_time_limit,
    check_tour,
    complete_tour,
    exact_history,
    require,
    to_integers,
    trivial_result,
)

SOLVER = "pyvrp"


def solve_pyvrp(
    data: ProblemData,
    *,
    time_limit: float = 10.0,
    seed: int = 0,
    initial_tour: Sequence[int] | None = None,
    scale: int | None = None,
    target_cost: float | None = None,
) -> Result:
    """Best tour PyVRP finds in ``time_limit`` seconds, timed exactly by forehand.

    ``initial_tour`` (customers, depot omitted) is PyVRP's warm start. ``scale`` multiplies the
    matrix and windows before rounding to PyVRP's integers (default: 1 for integer instances,
    10000 otherwise). ``history`` lists (seconds, cost) at each improvement of the best feasible
    cost, in original units; the plan is infeasible, with its late nodes, if PyVRP found no
    feasible tour. ``target_cost`` stops the search once a feasible tour of at most that cost
    is found, on integer instances only (scale 1): on scaled ones PyVRP's rounded cost is not
    the exact cost, and stopping on it could stop short of the target.
    """
    pyvrp = require("pyvrp", SOLVER)
    stop = require("pyvrp.stop", SOLVER)
    check_time_limit(time_limit)
    started = time.perf_counter()
    if data.num_customers <= 1:
        return trivial_result(data, SOLVER, seed, time.perf_counter() - started)
    warm = check_tour(data, initial_tour)
    ints = to_integers(data, scale)
    model = _model(pyvrp, ints)
    initial = None if warm is None else pyvrp.Solution(model, [[c - 1 for c in warm]])

    criterion = stop.MaxRuntime(time_limit)
    if target_cost is not None and ints.scale == 1:
        criterion = _StopAtCost(criterion, target_cost)
    found = pyvrp.solve(
        model,
        criterion,
        seed=seed % 2**32,
        collect_stats=True,
        initial_solution=initial,
    )
    # The ILS loop (whose per-iteration clock the statistics use) ran last, for found.runtime
    # seconds; everything before it (model, initial local search) is this offset.
    loop_start = time.perf_counter() - found.runtime - started

    # An infeasible best may lack clients; complete_tour appends them so the plan shows them late.
    visited = [
        activity.idx + 1  # client indices are 0-based, forehand's customers start at 1
        for route in found.best.routes()
        for activity in route
        if activity.is_client()
    ]
    plan = evaluate(data, complete_tour(data, visited))
    history = _improvements(found.stats, loop_start, ints.scale) if found.is_feasible() else []
    if found.is_feasible() and not history:  # stopped before its first iteration: the initial
        history = [(loop_start, found.cost() / ints.scale)]  # solution was already the target
    runtime = time.perf_counter() - started
    return Result(plan, runtime, SOLVER, seed, 1, exact_history(history, plan))


class _StopAtCost:
    """PyVRP stopping criterion: ``limit`` or a best cost <= ``target`` (PyVRP passes the
    best solution's cost, infinite while it is infeasible)."""

    def __init__(self, limit: Any, target: float) -> None:
        self.limit, self.target = limit, target

    def __call__(self, best_cost: float) -> bool:
        return best_cost <= self.target or self.limit(best_cost)


def _model(pyvrp: Any, ints: IntegerInstance) -> Any:
    n = len(ints.ready)
    depot_window = {"tw_early": int(ints.ready[0]), "tw_late": int(ints.due[0])}
    return pyvrp.ProblemData(
        # Coordinates are unused: PyVRP reads every distance and duration from the matrices.
        locations=[pyvrp.Location(0, 0) for _ in range(n)],
        clients=[
            pyvrp.Client(location=i, tw_early=int(ints.ready[i]), tw_late=int(ints.due[i]))
            for i in range(1, n)
        ],
        depots=[pyvrp.Depot(location=0, **depot_window)],
        vehicle_types=[pyvrp.VehicleType(num_available=1, **depot_window)],
        distance_matrices=[ints.durations],
        duration_matrices=[ints.durations],
    )


def _improvements(stats: Any, loop_start: float, scale: int) -> list[tuple[float, float]]:
    """(seconds since the call, cost) each time the best feasible cost dropped.

    ``stats.runtimes[k]`` is the duration of iteration k and ``stats.data[k].best_cost`` the
    best cost after it (penalised cost, which equals the plain cost once the best is feasible).
    """
    elapsed = loop_start + np.cumsum(np.asarray(stats.runtimes, dtype=np.float64))
    history: list[tuple[float, float]] = []
    best = np.inf
    for seconds, datum in zip(elapsed.tolist(), stats.data):
        if datum.best_feas and datum.best_cost < best:
            best = datum.best_cost
            history.append((seconds, best / scale))
    return history
