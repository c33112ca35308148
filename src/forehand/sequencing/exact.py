"""Exact TSPTW by forward dynamic programming over subsets, for small instances.

A label is a partial route from the depot: (visited customers as a bitmask, last node, cost so
far, service start at the last node). Labels are extended one customer at a time, level by
level (subset size 0, 1, ..., n). Two labels with the same (visited set, last node) compete: one
that is no more expensive *and* no later dominates the other, because leaving earlier never
hurts (service start is non-decreasing in the arrival time, also with several windows per node,
and lateness only grows with time) and the cost of the rest of the route does not depend on
time. Only the Pareto front of (cost, time) per (set, last) is kept.

Pruning: a label is dead when some unvisited customer, or the depot for the return, can no
longer be reached by its due time. The lower bound on the travel time to a node ``u`` is the
shortest-path distance ``d[last][u]`` over the whole matrix (Floyd-Warshall closure of the
durations). When the matrix satisfies the triangle inequality ``d`` equals the direct arc, so
this is the classic direct-arc test; when it does not (AFG-like or hand-made matrices) an
indirect path can be faster than the arc, and the closure keeps the test valid where the
direct arc would wrongly discard labels.

With completion-time weights (``ProblemData.weights``, all >= 0) a label's cost also holds the
weighted completion times of its customers, ``w_j (start_j + s_j)``. The dominance rule still
holds: every later customer's start is non-decreasing in the label's time, so a label no more
expensive and no later can complete the rest no later, at no higher weighted cost.

Timing follows :func:`forehand.sequencing.plan.evaluate` operation for operation (same float
sums, same tolerance), so the optimum reported here re-evaluates to exactly the same cost.
"""

from __future__ import annotations

import math
import time

import numpy as np
from numba import types
from numba.typed import Dict

from forehand.jit import njit

from ._timing import start_at
from .plan import evaluate
from .problem import FEASIBILITY_TOLERANCE, ProblemData
from .result import Result

DEFAULT_MAX_CUSTOMERS = 20
# Labels (all levels together) before giving up; each costs about 60 bytes with its hash entry.
DEFAULT_MAX_LABELS = 20_000_000
SOLVER_NAME = "exact"

_INFEASIBLE = -1
_TOO_MANY_LABELS = -2


def solve_exact(
    data: ProblemData,
    *,
    max_customers: int | None = DEFAULT_MAX_CUSTOMERS,
    max_labels: int = DEFAULT_MAX_LABELS,
) -> Result:
    """Optimal tour of ``data`` (travel time plus any weighted completion times), proven by
    exhaustive DP.

    Raises ``ValueError`` if the instance has more than ``max_customers`` customers (pass
    ``None`` to lift the limit; a bitmask caps it at 62 anyway) and ``MemoryError`` if the DP
    needs more than ``max_labels`` labels (wide windows on 20+ customers).

    If no feasible tour exists the result is infeasible (``result.is_feasible()`` is False,
    which is then *proven*) and its plan is the evaluation of the customers in earliest-due-date
    order (ties by ready time, then id), so ``result.plan.late_nodes`` shows some violation.
    """
    n = data.num_customers
    limit = 62 if max_customers is None else min(max_customers, 62)
    if n > limit:
        raise ValueError(
            f"instance {data.name!r} has {n} customers; the exact solver is limited to {limit} "
            f"(raise max_customers, at most 62, for more)"
        )
    began = time.perf_counter()
    tour = _optimal_tour(data, max_labels)
    plan = evaluate(data, tour if tour is not None else _due_date_order(data))
    runtime = time.perf_counter() - began
    history = ((runtime, plan.cost),) if plan.feasible else ()
    return Result(plan=plan, runtime=runtime, solver=SOLVER_NAME, history=history)


def optimal_cost(data: ProblemData, *, max_customers: int | None = DEFAULT_MAX_CUSTOMERS) -> float:
    """Cost of an optimal feasible tour, ``math.inf`` if no feasible tour exists."""
    result = solve_exact(data, max_customers=max_customers)
    return result.cost if result.is_feasible() else math.inf


def _optimal_tour(data: ProblemData, max_labels: int) -> tuple[int, ...] | None:
    """The optimal customer order, or None when the instance is infeasible."""
    if data.num_customers == 0:
        return ()
    durations = np.ascontiguousarray(data.durations, dtype=np.float64)
    due = np.ascontiguousarray(data.due, dtype=np.float64)
    weights, service = data.completion_weights()
    best, last, parent = _label_dp(
        durations,
        _shortest_paths(durations),
        data.tw_start,
        data.tw_end,
        data.tw_ptr,
        due,
        FEASIBILITY_TOLERANCE,
        _prune_slack(due),
        max_labels,
        weights,
        service,
    )
    if best == _TOO_MANY_LABELS:
        raise MemoryError(
            f"instance {data.name!r}: the exact DP needs more than {max_labels} labels"
        )
    if best == _INFEASIBLE:
        return None
    tour = []
    label = best
    while parent[label] >= 0:  # the root label (depot, nothing visited) has parent -1
        tour.append(int(last[label]))
        label = parent[label]
    return tuple(reversed(tour))


def _shortest_paths(durations: np.ndarray) -> np.ndarray:
    """Floyd-Warshall closure: a lower bound on the travel time between any two nodes."""
    d = durations.copy()
    for k in range(d.shape[0]):
        np.minimum(d, d[:, k : k + 1] + d[k : k + 1, :], out=d)
    return d


def _prune_slack(due: np.ndarray) -> float:
    # The reachability bound adds path lengths in another order than a route does; a margin far
    # above float rounding (yet far below any data resolution) keeps the prune conservative.
    finite = due[np.isfinite(due)]
    scale = float(np.abs(finite).max()) if finite.size else 0.0
    return FEASIBILITY_TOLERANCE + 1e-9 * (1.0 + scale)


def _due_date_order(data: ProblemData) -> tuple[int, ...]:
    customers = range(1, data.num_nodes)
    return tuple(sorted(customers, key=lambda j: (data.due[j], data.ready[j], j)))


@njit(cache=True)
def _grow(array, size):  # pragma: no cover - compiled
    bigger = np.empty(size, dtype=array.dtype)
    bigger[: array.shape[0]] = array
    return bigger


@njit(cache=True)
def _label_dp(
    c, d, tw_start, tw_end, tw_ptr, due, tol, slack, max_labels, weights, service
):  # pragma: no cover - compiled
    """Returns (index of the best complete label or an error code, last-node array, parents)."""
    n = c.shape[0] - 1
    capacity = 1024
    mask = np.empty(capacity, dtype=np.int64)
    last = np.empty(capacity, dtype=np.int64)
    cost = np.empty(capacity, dtype=np.float64)
    when = np.empty(capacity, dtype=np.float64)
    parent = np.empty(capacity, dtype=np.int64)
    alive = np.empty(capacity, dtype=np.bool_)
    chain = np.empty(capacity, dtype=np.int64)  # next label with the same (set, last)
    mask[0] = 0
    last[0] = 0
    cost[0] = 0.0
    when[0] = tw_start[tw_ptr[0]]  # leave the depot when its first window opens
    parent[0] = -1
    alive[0] = True
    count = 1
    lo, hi = 0, 1
    for _level in range(n):
        heads = Dict.empty(key_type=types.int64, value_type=types.int64)
        for idx in range(lo, hi):
            m, i, t, so_far = mask[idx], last[idx], when[idx], cost[idx]
            for j in range(1, n + 1):
                bit = np.int64(1) << (j - 1)
                if m & bit:
                    continue
                arrival = t + c[i, j]
                if arrival - due[j] > tol:
                    continue
                start = start_at(j, arrival, tw_start, tw_end, tw_ptr)
                visited = m | bit
                if start + d[j, 0] - due[0] > slack:
                    continue  # cannot get home in time whatever comes next
                dead = False
                for u in range(1, n + 1):
                    if not visited & (np.int64(1) << (u - 1)) and start + d[j, u] - due[u] > slack:
                        dead = True
                        break
                if dead:
                    continue
                new_cost = so_far + c[i, j]
                if weights[j] != 0.0:  # (skipped when zero: the plain objective's sums exactly)
                    new_cost += weights[j] * (start + service[j])
                key = visited * (n + 1) + j
                head = heads[key] if key in heads else np.int64(-1)
                # Dominated by a label already kept?  Drop the newcomer.
                dominated = False
                k = head
                while k != -1:
                    if alive[k] and cost[k] <= new_cost and when[k] <= start:
                        dominated = True
                        break
                    k = chain[k]
                if dominated:
                    continue
                # Otherwise it may dominate some of them.
                k = head
                while k != -1:
                    if alive[k] and new_cost <= cost[k] and start <= when[k]:
                        alive[k] = False
                    k = chain[k]
                if count == capacity:
                    if capacity >= max_labels:
                        return _TOO_MANY_LABELS, last, parent
                    capacity = min(2 * capacity, max_labels)
                    mask = _grow(mask, capacity)
                    last = _grow(last, capacity)
                    cost = _grow(cost, capacity)
                    when = _grow(when, capacity)
                    parent = _grow(parent, capacity)
                    alive = _grow(alive, capacity)
                    chain = _grow(chain, capacity)
                mask[count] = visited
                last[count] = j
                cost[count] = new_cost
                when[count] = start
                parent[count] = idx
                alive[count] = True
                chain[count] = head
                heads[key] = count
                count += 1
        # Compact the new level: dead labels are referenced by nobody yet.
        write = hi
        for k in range(hi, count):
            if alive[k]:
                mask[write] = mask[k]
                last[write] = last[k]
                cost[write] = cost[k]
                when[write] = when[k]
                parent[write] = parent[k]
                alive[write] = True
                write += 1
        lo, hi, count = hi, write, write
        if lo == hi:
            return _INFEASIBLE, last, parent
    best = _INFEASIBLE
    best_cost = np.inf
    for idx in range(lo, hi):
        back = when[idx] + c[last[idx], 0]
        total = cost[idx] + c[last[idx], 0]
        if back - due[0] <= tol and total < best_cost:
            best, best_cost = idx, total
    return best, last, parent
