"""Compiled construction phase: a VNS that minimises total lateness (da Silva & Urrutia).

The local search is a first-improvement 1-shift over four customer subsets in this order:
backward moves of late customers, forward moves of on-time customers, backward moves of on-time
customers, forward moves of late customers. The partition is what makes the construction reach
feasibility quickly on tight instances (shared/reference/gvns.md).
"""

from __future__ import annotations

import numpy as np

from forehand.jit import njit

from ._timing import (
    EPS,
    TOL,
    apply_shift,
    cumulative_lateness,
    init_schedule,
    node_after_shift,
    now,
    positions,
    retime,
    start_at,
    timed_route,
)

INIT_RANDOM = 0
INIT_DUE = 1
INIT_READY = 2


@njit(cache=True)
def shifted_lateness(r, i, j, arr, dep, cum, bound, D, tws, twe, twp, due):  # pragma: no cover
    """Total lateness after moving position i to j; stops early once it reaches ``bound``."""
    last = r.shape[0] - 1
    lo = min(i, j)
    hi = max(i, j)
    t = dep[lo - 1]
    prev = r[lo - 1]
    acc = cum[lo - 1]
    for p in range(lo, last + 1):
        v = node_after_shift(r, i, j, p)
        a = t + D[prev, v]
        late = a - due[v]
        if late > TOL:
            acc += late
        if acc >= bound - EPS:
            return acc
        t = start_at(v, a, tws, twe, twp)
        # Past the moved block the route is unchanged: same start time, same future.
        if p > hi and t == dep[p]:
            return acc + cum[last] - cum[p]
        prev = v
    return acc


@njit(cache=True)
def _try_moves(
    r, pos, i, backward, arr, dep, cum, total, D, tws, twe, twp, due, inc
):  # pragma: no cover
    """First improving 1-shift of the customer at i in one direction; returns the new total."""
    last = r.shape[0] - 1
    u = r[i]
    if backward:
        for j in range(i - 1, 0, -1):
            if inc[u, r[j]]:
                break  # u can never precede r[j]: no further position backwards either
            new = shifted_lateness(r, i, j, arr, dep, cum, total, D, tws, twe, twp, due)
            if new < total - EPS:
                apply_shift(r, pos, i, j)
                retime(r, arr, dep, j, D, tws, twe, twp)
                return cumulative_lateness(r, arr, due, cum)
    else:
        for j in range(i + 1, last):
            if inc[r[j], u]:
                break
            new = shifted_lateness(r, i, j, arr, dep, cum, total, D, tws, twe, twp, due)
            if new < total - EPS:
                apply_shift(r, pos, i, j)
                retime(r, arr, dep, i, D, tws, twe, twp)
                return cumulative_lateness(r, arr, due, cum)
    return total


@njit(cache=True)
def local_shift_lateness(
    r, pos, arr, dep, cum, D, tws, twe, twp, due, inc, deadline
):  # pragma: no cover
    """1-shift descent on total lateness over the four subsets; returns the final total.

    Stops early once ``deadline`` has passed (checked every 16 moves: a descent from a new
    path on 200 customers runs for longer than a time limit's allowance)."""
    last = r.shape[0] - 1
    total = cumulative_lateness(r, arr, due, cum)
    improved = True
    moves = 0
    while improved and total > TOL:
        moves += 1
        if moves % 16 == 0 and now() > deadline:
            break
        improved = False
        for subset in range(4):
            want_late = subset == 0 or subset == 3
            backward = subset == 0 or subset == 2
            for i in range(1, last):
                late = arr[i] > due[r[i]] + TOL
                if late != want_late:
                    continue
                new = _try_moves(
                    r, pos, i, backward, arr, dep, cum, total, D, tws, twe, twp, due, inc
                )
                if new < total:
                    total = new
                    improved = True
                    break
            if improved:
                break
    return total


@njit(cache=True)
def random_shift(r, pos):  # pragma: no cover - compiled
    """Move a random customer to a random other position (no feasibility check)."""
    n = r.shape[0] - 2
    if n < 2:
        return
    i = np.random.randint(1, n + 1)
    j = np.random.randint(1, n)
    if j >= i:
        j += 1
    apply_shift(r, pos, i, j)


@njit(cache=True)
def new_solution(r, kind, ready, due):  # pragma: no cover - compiled
    """Initial path: random (identity with n/2 random swaps), by due time, or by ready time."""
    n = r.shape[0] - 2
    customers = np.arange(1, n + 1)
    if kind == INIT_DUE:
        customers = customers[np.argsort(due[1:], kind="mergesort")]
    elif kind == INIT_READY:
        customers = customers[np.argsort(ready[1:], kind="mergesort")]
    else:
        for _ in range(n // 2 + 1):
            a = np.random.randint(0, n)
            b = np.random.randint(0, n)
            customers[a], customers[b] = customers[b], customers[a]
    r[0] = 0
    r[n + 1] = 0
    r[1 : n + 1] = customers


@njit(cache=True)
def construct(
    r, arr, dep, kind, warm, level_max, max_restarts, deadline, D, tws, twe, twp, ready, due, inc
):  # pragma: no cover
    """VNS construction from ``r`` (``warm``) or a new path of ``kind``.

    Returns the least total lateness found; 0 means ``r`` is feasible. Gives up after
    ``max_restarts`` restarts or at ``deadline`` and leaves the least-late route found in ``r``.
    """
    last = r.shape[0] - 1
    pos = np.empty(last, dtype=np.int64)
    cum = np.empty(last + 1)
    best_r = r.copy()
    best_total = np.inf
    x = r.copy()
    x_arr = np.empty(last + 1)
    x_dep = np.empty(last + 1)
    for restart in range(max_restarts):
        if restart > 0 or not warm:
            new_solution(r, kind, ready, due)
        init_schedule(r, arr, dep, D, tws, twe, twp)
        positions(r, pos)
        total = local_shift_lateness(r, pos, arr, dep, cum, D, tws, twe, twp, due, inc, deadline)
        level = 1
        while total > TOL and level < level_max:
            x[:] = r
            positions(x, pos)
            for _ in range(level):
                random_shift(x, pos)
            init_schedule(x, x_arr, x_dep, D, tws, twe, twp)
            new = local_shift_lateness(
                x, pos, x_arr, x_dep, cum, D, tws, twe, twp, due, inc, deadline
            )
            if new < total - EPS:
                r[:] = x
                arr[:] = x_arr
                dep[:] = x_dep
                total = new
                level = 1
            else:
                level += 1
            if now() > deadline:
                break
        if total < best_total:
            best_total = total
            best_r[:] = r
        if best_total <= TOL or now() > deadline:
            break
    r[:] = best_r
    init_schedule(r, arr, dep, D, tws, twe, twp)
    return best_total if best_total > TOL else 0.0


@njit(cache=True)
def cheapest_insertion(r, u, D, tws, twe, twp, due):  # pragma: no cover - compiled
    """Insert u into the route r (depot at both ends) where it adds the least lateness, ties
    broken by the least added cost. Returns the new route."""
    last = r.shape[0] - 1
    arr = np.empty(last + 1)
    dep = np.empty(last + 1)
    init_schedule(r, arr, dep, D, tws, twe, twp)
    best_p = 1
    best_late = np.inf
    best_cost = np.inf
    for p in range(1, last + 1):  # u goes just before position p
        added = D[r[p - 1], u] + D[u, r[p]] - D[r[p - 1], r[p]]
        t = dep[p - 1]
        prev = r[p - 1]
        late = 0.0
        for k in range(1, p):
            over = arr[k] - due[r[k]]
            if over > TOL:
                late += over
        v = u
        q = p
        while True:
            a = t + D[prev, v]
            over = a - due[v]
            if over > TOL:
                late += over
            t = start_at(v, a, tws, twe, twp)
            if q > last:
                break
            if v != u and t == dep[q - 1]:
                for k in range(q, last + 1):  # unchanged from here on
                    over = arr[k] - due[r[k]]
                    if over > TOL:
                        late += over
                break
            prev = v
            v = r[q]
            q += 1
        if late < best_late - EPS or (late < best_late + EPS and added < best_cost - EPS):
            best_p = p
            best_late = late
            best_cost = added
    out = np.empty(last + 2, dtype=np.int64)
    out[:best_p] = r[:best_p]
    out[best_p] = u
    out[best_p + 1 :] = r[best_p:]
    return out


@njit(cache=True)
def repair_route(previous, nodes, D, tws, twe, twp, due):  # pragma: no cover - compiled
    """The previous tour (node ids of the dynamic instance, depot omitted) as a route of the
    cycle whose node ``k`` is ``nodes[k]``: absent nodes are dropped, the cycle's other
    customers inserted one by one by :func:`cheapest_insertion`, earliest due time first
    (ties by id)."""
    n_nodes = D.shape[0]
    size = 1
    for v in nodes:
        size = max(size, v + 1)
    local = np.full(size, -1, dtype=np.int64)  # the dynamic instance's id -> the cycle's
    for k in range(nodes.shape[0]):
        local[nodes[k]] = k
    present = np.zeros(n_nodes, dtype=np.bool_)
    kept = np.empty(previous.shape[0], dtype=np.int64)
    k = 0
    for v in previous:
        c = local[v] if 0 <= v < local.shape[0] else -1
        if c > 0 and not present[c]:  # (local[0] = 0: the depot is never a stop)
            present[c] = True
            kept[k] = c
            k += 1
    route = np.zeros(k + 2, dtype=np.int64)
    route[1 : k + 1] = kept[:k]
    new = np.empty(n_nodes - 1 - k, dtype=np.int64)
    m = 0
    for c in range(1, n_nodes):
        if not present[c]:
            new[m] = c
            m += 1
    for c in new[np.argsort(due[new], kind="mergesort")]:
        route = cheapest_insertion(route, c, D, tws, twe, twp, due)
    return route


@njit(cache=True)
def repaired_and_timed(previous, nodes, D, tws, twe, twp, due):  # pragma: no cover - compiled
    """:func:`repair_route` and its :func:`timed_route` in one call: a DynamicVNS cycle whose
    repaired plan is already at the target ends with it (on 20 customers, seven in ten
    cycles; in separate calls with numpy between them this was 35 us of Python against 6 us
    of work)."""
    route = repair_route(previous, nodes, D, tws, twe, twp, due)
    return (route,) + timed_route(route, D, tws, twe, twp, due)
