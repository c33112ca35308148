"""OR-Tools routing (guided local search) as a TSPTW peer.

Model: one vehicle; a time dimension whose transit is the matrix (service of the origin
included), whose slack is the waiting time and whose cumul at a node is the service start,
restricted to the node's windows (gaps between several windows are removed from the domain, so
multi-window nodes are modelled exactly). The arc cost is the same matrix.

With every customer mandatory, OR-Tools finds no first solution on tight instances (Dumas
n40w20.001 with any first-solution strategy), so each customer sits in a disjunction with a
penalty larger than any complete tour: a first solution always exists, and a solution that drops
nobody always beats one that drops someone. If the best solution still drops customers, the
returned plan is the visited order followed by the dropped customers (by due time), which
forehand's ``evaluate`` reports as infeasible, with the late nodes.
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from typing import Any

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

SOLVER = "ortools"


def solve_ortools(
    data: ProblemData,
    *,
    time_limit: float = 10.0,
    seed: int = 0,
    initial_tour: Sequence[int] | None = None,
    scale: int | None = None,
) -> Result:
    """Best tour OR-Tools finds in ``time_limit`` seconds, timed exactly by forehand.

    ``initial_tour`` (customers, depot omitted) starts the search when OR-Tools accepts it as a
    feasible assignment; otherwise the search builds its own first solution. ``seed`` is only
    recorded: OR-Tools' routing search is deterministic. ``scale`` as for ``solve_pyvrp``.
    """
    pywrapcp = require("ortools.constraint_solver.pywrapcp", SOLVER)
    enums = require("ortools.constraint_solver.routing_enums_pb2", SOLVER)
    check_time_limit(time_limit)
    started = time.perf_counter()
    if data.num_customers <= 1:
        return trivial_result(data, SOLVER, seed, time.perf_counter() - started)
    warm = check_tour(data, initial_tour)
    ints = to_integers(data, scale)
    manager = pywrapcp.RoutingIndexManager(len(ints.ready), 1, 0)
    routing = pywrapcp.RoutingModel(manager)
    penalty = _build(routing, manager, ints)

    params = pywrapcp.DefaultRoutingSearchParameters()
    params.first_solution_strategy = enums.FirstSolutionStrategy.PATH_CHEAPEST_ARC
    params.local_search_metaheuristic = enums.LocalSearchMetaheuristic.GUIDED_LOCAL_SEARCH
    params.time_limit.FromMilliseconds(max(1, round(time_limit * 1000)))

    history: list[tuple[float, float]] = []

    def on_solution() -> None:
        # Called for every accepted neighbour, not only improvements; a cost below the penalty
        # means nobody was dropped, i.e. a complete tour within all windows.
        cost = routing.CostVar().Value()
        if cost < penalty and (not history or cost / ints.scale < history[-1][1]):
            history.append((time.perf_counter() - started, cost / ints.scale))

    routing.AddAtSolutionCallback(on_solution)
    solution = None
    if warm is not None:
        routing.CloseModelWithParameters(params)
        start = routing.ReadAssignmentFromRoutes([[manager.NodeToIndex(c) for c in warm]], True)
        if start is not None:  # None: the tour violates a window in OR-Tools' integer model
            solution = routing.SolveFromAssignmentWithParameters(start, params)
    if solution is None:
        solution = routing.SolveWithParameters(params)

    visited = _visited(routing, manager, solution) if solution is not None else []
    plan = evaluate(data, complete_tour(data, visited))
    runtime = time.perf_counter() - started
    return Result(plan, runtime, SOLVER, seed, 1, exact_history(history, plan))


def _build(routing: Any, manager: Any, ints: IntegerInstance) -> int:
    """Arc costs, time dimension and disjunctions; returns the drop penalty."""
    n = len(ints.ready)
    transit = routing.RegisterTransitMatrix(ints.durations.tolist())
    routing.SetArcCostEvaluatorOfAllVehicles(transit)
    horizon = int(max(ints.due.max(), ints.ready.max()))
    # Slack up to the horizon: waiting is free and unbounded, as in the TSPTW.
    routing.AddDimension(transit, horizon, horizon, False, "time")
    time_dim = routing.GetDimensionOrDie("time")
    # A complete tour has n arcs, so this exceeds the cost of every complete tour.
    penalty = n * int(ints.durations.max()) + 1
    for node in range(1, n):
        index = manager.NodeToIndex(node)
        _restrict(time_dim.CumulVar(index), ints.windows[node])
        routing.AddDisjunction([index], penalty)
    depot = (int(ints.ready[0]), int(ints.due[0]))
    # A later departure only adds waiting, so leaving anywhere in the depot window is harmless.
    time_dim.CumulVar(routing.Start(0)).SetRange(*depot)
    time_dim.CumulVar(routing.End(0)).SetRange(*depot)
    return penalty


def _restrict(cumul: Any, windows: Sequence[tuple[int, int]]) -> None:
    """Service start inside one of the windows: the envelope minus the gaps between windows."""
    cumul.SetRange(windows[0][0], windows[-1][1])
    for (_, end), (begin, _) in zip(windows, windows[1:]):
        if begin - 1 >= end + 1:  # rounding can close a gap narrower than one unit
            cumul.RemoveInterval(end + 1, begin - 1)


def _visited(routing: Any, manager: Any, solution: Any) -> list[int]:
    tour = []
    index = solution.Value(routing.NextVar(routing.Start(0)))
    while not routing.IsEnd(index):
        tour.append(manager.IndexToNode(index))
        index = solution.Value(routing.NextVar(index))
    return tour
