"""The weighted completion-time objective's search: travel + sum_i w_i C_i, compiled.

The GVNS kernels (``_optimisation``) evaluate moves by travel-time deltas, which is exact for
the plain objective because waiting is free there. With completion-time weights a move's gain
depends on every later start time, so no O(1) delta exists; here every move is timed in full
(O(n) a move). That is cheap where the weights matter: a cell's planner orders at most a few
dozen workpieces (n <= 16: some 250 shift moves of 16 stops a pass, microseconds).

:func:`weighted_search` is a variable neighbourhood descent (shift a customer, swap two) with
iterated random kicks from the incumbent, started from the GVNS's best tour (feasibility
first, as everywhere: a feasible tour beats an infeasible one, then the lower objective).
"""

from __future__ import annotations

import numpy as np

from forehand.jit import njit

from ._timing import EPS, TOL, start_at


@njit(cache=True)
def weighted_cost(r, D, tws, twe, twp, due, w, service):  # pragma: no cover - compiled
    """(total lateness, objective) of route ``r``: travel plus ``w[v] * (start_v + service[v])``
    over the customers, timed as :func:`forehand.sequencing.plan.evaluate` times a tour."""
    t = tws[twp[0]]
    cost = 0.0
    late = 0.0
    last = r.shape[0] - 1
    for p in range(1, last + 1):
        step = D[r[p - 1], r[p]]
        cost += step
        arrival = t + step
        over = arrival - due[r[p]]
        if over > TOL:
            late += over
        t = start_at(r[p], arrival, tws, twe, twp)
        if p < last and w[r[p]] != 0.0:
            cost += w[r[p]] * (t + service[r[p]])
    return late, cost


@njit(cache=True)
def _better(late, cost, best_late, best_cost):  # pragma: no cover - compiled
    if late < best_late - TOL:
        return True
    return late <= best_late + TOL and cost < best_cost - EPS


@njit(cache=True)
def _descend(r, trial, D, tws, twe, twp, due, w, service):  # pragma: no cover - compiled
    """First-improvement descent over shifts and swaps; ``r`` is improved in place."""
    n = r.shape[0] - 2
    late, cost = weighted_cost(r, D, tws, twe, twp, due, w, service)
    improved = True
    while improved:
        improved = False
        for i in range(1, n + 1):  # shift the customer at i to j
            for j in range(1, n + 1):
                if i == j:
                    continue
                u = r[i]
                k = 0
                for p in range(n + 2):  # the route with r[i] moved to position j
                    if p == i:
                        continue
                    if k == j:
                        trial[k] = u
                        k += 1
                    trial[k] = r[p]
                    k += 1
                if k == j:
                    trial[k] = u
                tl, tc = weighted_cost(trial, D, tws, twe, twp, due, w, service)
                if _better(tl, tc, late, cost):
                    r[:] = trial
                    late, cost = tl, tc
                    improved = True
        for i in range(1, n):  # swap the customers at i and j
            for j in range(i + 1, n + 1):
                r[i], r[j] = r[j], r[i]
                tl, tc = weighted_cost(r, D, tws, twe, twp, due, w, service)
                if _better(tl, tc, late, cost):
                    late, cost = tl, tc
                    improved = True
                else:
                    r[i], r[j] = r[j], r[i]
    return late, cost


@njit(cache=True)
def weighted_search(route, D, tws, twe, twp, due, w, service, kicks, seed):  # pragma: no cover
    """The best route found from ``route`` (depot at both ends) for the weighted objective:
    a descent, then ``kicks`` times a descent from the incumbent with 2 random shifts.
    Returns (route, total lateness, objective)."""
    np.random.seed(seed)
    n = route.shape[0] - 2
    best = route.copy()
    trial = np.empty_like(route)
    best_late, best_cost = _descend(best, trial, D, tws, twe, twp, due, w, service)
    if n < 3:
        return best, best_late, best_cost
    r = np.empty_like(route)
    for _ in range(kicks):
        r[:] = best
        for _kick in range(2):
            i = np.random.randint(1, n + 1)
            j = np.random.randint(1, n + 1)
            u = r[i]
            if i < j:
                for p in range(i, j):
                    r[p] = r[p + 1]
            else:
                for p in range(i, j, -1):
                    r[p] = r[p - 1]
            r[j] = u
        late, cost = _descend(r, trial, D, tws, twe, twp, due, w, service)
        if _better(late, cost, best_late, best_cost):
            best[:] = r
            best_late, best_cost = late, cost
    return best, best_late, best_cost
