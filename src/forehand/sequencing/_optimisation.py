"""Compiled optimisation phase: GVNS with a VND of 1-shift and 2-opt on feasible routes.

Costs of moves are O(1): 1-shift by the three changed arcs, 2-opt by prefix sums of the route's
forward and backward arc costs, which keeps 2-opt exact on asymmetric matrices (AFG; service
times in the matrix). Feasibility is checked only for improving moves, re-timing from the first
changed position and stopping as soon as a node is started no later than in the current
schedule: nothing after it can get later.
"""

from __future__ import annotations

import numpy as np

from forehand.jit import njit

from ._construction import construct, random_shift
from ._timing import (
    EPS,
    TOL,
    apply_shift,
    now,
    positions,
    retime,
    route_cost,
    start_at,
)


@njit(cache=True)
def shift_is_feasible(r, i, j, arr, dep, D, tws, twe, twp, due):  # pragma: no cover - compiled
    """Whether moving the customer at i to position j keeps the route feasible."""
    # A 1-shift is a block move of length 1: forward after position j, backward after j - 1.
    return segment_move_is_feasible(r, i, 1, j if j > i else j - 1, arr, dep, D, tws, twe, twp, due)


@njit(cache=True)
def local_shift(r, pos, arr, dep, D, tws, twe, twp, due, inc, deadline):  # pragma: no cover
    """First-improvement 1-shift over customers in random order; returns the total gain.
    Stops after the pass under way once ``deadline`` has passed.

    The cost of moving u from i to between a and b is its removal's (constant over the scan,
    so read once per customer) plus D[a, u] + D[u, b] - D[a, b]: on 30 wide-window customers
    a shake's descent evaluates about 3 000 of these and checks the time of 50."""
    last = r.shape[0] - 1
    n = last - 1
    gain = 0.0
    improved = True
    while improved:
        if now() > deadline:
            break
        improved = False
        order = np.random.permutation(n) + 1
        for u in order:
            i = pos[u]
            removal = D[r[i - 1], r[i + 1]] - D[r[i - 1], u] - D[u, r[i + 1]]
            moved = False
            for j in range(i - 1, 0, -1):  # u goes between r[j - 1] and r[j]
                b = r[j]
                if inc[u, b]:
                    break
                a = r[j - 1]
                delta = removal + D[a, u] + D[u, b] - D[a, b]
                if delta < -EPS and shift_is_feasible(r, i, j, arr, dep, D, tws, twe, twp, due):
                    apply_shift(r, pos, i, j)
                    retime(r, arr, dep, j, D, tws, twe, twp)
                    gain -= delta
                    moved = True
                    break
            if not moved:
                for j in range(i + 1, last):  # u goes between r[j] and r[j + 1]
                    a = r[j]
                    if inc[a, u]:
                        break
                    b = r[j + 1]
                    delta = removal + D[a, u] + D[u, b] - D[a, b]
                    if delta < -EPS and shift_is_feasible(r, i, j, arr, dep, D, tws, twe, twp, due):
                        apply_shift(r, pos, i, j)
                        retime(r, arr, dep, i, D, tws, twe, twp)
                        gain -= delta
                        moved = True
                        break
            if moved:
                improved = True
    return gain


@njit(cache=True)
def _node_after_segment_move(r, i, length, j, p):  # pragma: no cover - compiled
    """Node at position p once the block r[i:i+length] has moved to just after position j
    (j >= i + length: forward; j < i - 1: backward)."""
    if j >= i:
        if p < i or p > j:
            return r[p]
        if p <= j - length:
            return r[p + length]
        return r[p - (j - length + 1) + i]
    if p <= j or p >= i + length:
        return r[p]
    if p <= j + length:
        return r[i + p - j - 1]
    return r[p - length]


@njit(cache=True)
def segment_move_is_feasible(r, i, length, j, arr, dep, D, tws, twe, twp, due):  # pragma: no cover
    """Re-time from the first changed position; stop with "feasible" once a node past the
    changed block starts no later than now (nothing after it can get later)."""
    lo = i if j >= i else j + 1
    hi = j if j >= i else i + length - 1
    t = dep[lo - 1]
    prev = r[lo - 1]
    for p in range(lo, r.shape[0]):
        v = _node_after_segment_move(r, i, length, j, p)
        a = t + D[prev, v]
        if a > due[v] + TOL:
            return False
        t = start_at(v, a, tws, twe, twp)
        if p > hi and t <= dep[p]:
            return True
        prev = v
    return True


@njit(cache=True)
def apply_segment_move(r, pos, i, length, j):  # pragma: no cover - compiled
    lo = i if j >= i else j + 1
    hi = j if j >= i else i + length - 1
    block = np.empty(hi - lo + 1, dtype=np.int64)
    for p in range(lo, hi + 1):
        block[p - lo] = _node_after_segment_move(r, i, length, j, p)
    for p in range(lo, hi + 1):
        r[p] = block[p - lo]
        pos[r[p]] = p
    return lo


@njit(cache=True)
def local_or_opt(r, pos, arr, dep, length, D, tws, twe, twp, due, inc):  # pragma: no cover
    """First-improvement Or-opt: move blocks of ``length`` consecutive customers, order kept."""
    last = r.shape[0] - 1
    gain = 0.0
    i = 1
    while i + length <= last:
        first = r[i]
        tail = r[i + length - 1]
        prev = r[i - 1]
        nxt = r[i + length]
        removal = D[prev, nxt] - D[prev, first] - D[tail, nxt]
        target = -1
        best = 0.0
        for j in range(i - 2, -1, -1):  # insert between r[j] and r[j + 1]
            if inc[tail, r[j + 1]]:
                break
            delta = removal + D[r[j], first] + D[tail, r[j + 1]] - D[r[j], r[j + 1]]
            if delta < -EPS and segment_move_is_feasible(
                r, i, length, j, arr, dep, D, tws, twe, twp, due
            ):
                target, best = j, delta
                break
        if target < 0:
            for j in range(i + length, last):
                if inc[r[j], first]:
                    break
                delta = removal + D[r[j], first] + D[tail, r[j + 1]] - D[r[j], r[j + 1]]
                if delta < -EPS and segment_move_is_feasible(
                    r, i, length, j, arr, dep, D, tws, twe, twp, due
                ):
                    target, best = j, delta
                    break
        if target >= 0:
            lo = apply_segment_move(r, pos, i, length, target)
            retime(r, arr, dep, lo, D, tws, twe, twp)
            gain -= best
        i += 1
    return gain


@njit(cache=True)
def arc_prefix_sums(r, D, fwd, bwd):  # pragma: no cover - compiled
    fwd[0] = 0.0
    bwd[0] = 0.0
    for p in range(r.shape[0] - 1):
        fwd[p + 1] = fwd[p] + D[r[p], r[p + 1]]
        bwd[p + 1] = bwd[p] + D[r[p + 1], r[p]]


@njit(cache=True)
def reversal_check(r, i, j, arr, dep, D, tws, twe, twp, due):  # pragma: no cover - compiled
    """0: feasible; 1: late inside the reversed block; 2: late after it."""
    t = dep[i - 1]
    prev = r[i - 1]
    for k in range(j, i - 1, -1):
        v = r[k]
        a = t + D[prev, v]
        if a > due[v] + TOL:
            return 1
        t = start_at(v, a, tws, twe, twp)
        prev = v
    for p in range(j + 1, r.shape[0]):
        v = r[p]
        a = t + D[prev, v]
        if a > due[v] + TOL:
            return 2
        t = start_at(v, a, tws, twe, twp)
        if t <= dep[p]:
            return 0
        prev = v
    return 0


@njit(cache=True)
def local_two_opt(r, pos, arr, dep, fwd, bwd, D, tws, twe, twp, due, inc):  # pragma: no cover
    """First-improvement 2-opt (reverse r[i..j]); returns the total gain."""
    last = r.shape[0] - 1
    gain = 0.0
    arc_prefix_sums(r, D, fwd, bwd)
    for i in range(1, last - 1):
        for j in range(i + 1, last):
            if inc[r[j], r[i]]:
                break  # r[j] would precede r[i], for every longer block too
            delta = (
                D[r[i - 1], r[j]]
                + (bwd[j] - bwd[i])
                + D[r[i], r[j + 1]]
                - D[r[i - 1], r[i]]
                - (fwd[j] - fwd[i])
                - D[r[j], r[j + 1]]
            )
            if delta >= -EPS:
                continue
            status = reversal_check(r, i, j, arr, dep, D, tws, twe, twp, due)
            if status == 1:
                break
            if status == 0:
                r[i : j + 1] = r[i : j + 1][::-1].copy()
                for p in range(i, j + 1):
                    pos[r[p]] = p
                retime(r, arr, dep, i, D, tws, twe, twp)
                arc_prefix_sums(r, D, fwd, bwd)
                gain -= delta
    return gain


@njit(cache=True)
def vnd(
    r, pos, arr, dep, fwd, bwd, or_opt, D, tws, twe, twp, due, inc, deadline
):  # pragma: no cover - compiled
    """1-shift, then (with ``or_opt``) block moves of 2 and 3, then 2-opt; back to 1-shift
    after any improvement, until none of them improves or ``deadline`` has passed (checked
    once a round: on 200 customers a descent from a fresh route takes longer than a time
    limit's allowance)."""
    while True:
        if now() > deadline:
            return
        local_shift(r, pos, arr, dep, D, tws, twe, twp, due, inc, deadline)
        if or_opt:
            if local_or_opt(r, pos, arr, dep, 2, D, tws, twe, twp, due, inc) > EPS:
                continue
            if local_or_opt(r, pos, arr, dep, 3, D, tws, twe, twp, due, inc) > EPS:
                continue
        if local_two_opt(r, pos, arr, dep, fwd, bwd, D, tws, twe, twp, due, inc) <= EPS:
            return


@njit(cache=True)
def perturb(r, pos, arr, dep, level, D, tws, twe, twp, due):  # pragma: no cover - compiled
    """``2 * level`` attempts at a random 1-shift, each applied only if it stays feasible;
    returns how many were applied."""
    n = r.shape[0] - 2
    applied = 0
    if n < 2:
        return applied
    for _ in range(2 * level):
        i = np.random.randint(1, n + 1)
        j = np.random.randint(1, n)
        if j >= i:
            j += 1
        if shift_is_feasible(r, i, j, arr, dep, D, tws, twe, twp, due):
            apply_shift(r, pos, i, j)
            retime(r, arr, dep, min(i, j), D, tws, twe, twp)
            applied += 1
    return applied


@njit(cache=True)
def gvns(
    r,
    arr,
    dep,
    level_max,
    tries_per_level,
    or_opt,
    deadline,
    target,
    t0,
    hist_t,
    hist_c,
    n_hist,
    best_so_far,
    D,
    tws,
    twe,
    twp,
    due,
    inc,
):  # pragma: no cover
    """Improve the feasible route ``r`` in place; returns (cost, history length).

    Improvements that beat ``best_so_far`` (the multi-start's incumbent) are logged as
    (seconds since t0, cost) in ``hist_t``/``hist_c``.
    """
    last = r.shape[0] - 1
    pos = np.empty(last, dtype=np.int64)
    positions(r, pos)
    fwd = np.empty(last + 1)
    bwd = np.empty(last + 1)
    vnd(r, pos, arr, dep, fwd, bwd, or_opt, D, tws, twe, twp, due, inc, deadline)
    cost = route_cost(r, D)
    if cost < best_so_far - EPS and n_hist < hist_t.shape[0]:
        hist_t[n_hist] = now() - t0
        hist_c[n_hist] = cost
        n_hist += 1
        best_so_far = cost
    x = r.copy()
    x_arr = arr.copy()
    x_dep = dep.copy()
    x_pos = pos.copy()
    level = 1
    fails = 0
    while level <= level_max and cost > target + EPS:
        x[:] = r
        x_arr[:] = arr
        x_dep[:] = dep
        x_pos[:] = pos
        # A shake that applied no move left the local optimum as it was: its descent would
        # find nothing, so it fails without one (on tight windows most random shifts are
        # infeasible: da Silva-Urrutia n200w300 applied none in most shakes).
        if perturb(x, x_pos, x_arr, x_dep, level, D, tws, twe, twp, due) > 0:
            vnd(x, x_pos, x_arr, x_dep, fwd, bwd, or_opt, D, tws, twe, twp, due, inc, deadline)
            new = route_cost(x, D)
        else:
            new = cost
        if new < cost - EPS:
            r[:] = x
            arr[:] = x_arr
            dep[:] = x_dep
            pos[:] = x_pos
            cost = new
            level = 1
            fails = 0
            if cost < best_so_far - EPS and n_hist < hist_t.shape[0]:
                hist_t[n_hist] = now() - t0
                hist_c[n_hist] = cost
                n_hist += 1
                best_so_far = cost
        else:
            fails += 1
            if fails >= tries_per_level:
                level += 1
                fails = 0
        if now() > deadline:
            break
    return cost, n_hist


@njit(cache=True)
def multistart(
    D,
    tws,
    twe,
    twp,
    ready,
    due,
    inc,
    warm_route,
    init_kind,
    n_starts,
    level_max,
    tries_per_level,
    tries_growth,
    max_tries,
    warm_tries,
    warm_kick,
    or_opt,
    construction_level_max,
    construction_restarts,
    deadline,
    target,
    seed,
    hist_t,
    hist_c,
):  # pragma: no cover
    """Multi-start GVNS: construction then GVNS, ``n_starts`` times or until deadline/target.

    Start s raises the level after ``min(tries_per_level * tries_growth**s, max_tries)``
    failures, so early starts are short and later ones search deeper. ``warm_route`` (empty
    for none) replaces the first start's initial path; that start shakes ``warm_tries``
    times per level and the new paths after it keep the schedule of a cold run (their s
    counts from 0). With a warm route and ``warm_kick`` > 0, every second later start begins
    from the incumbent moved by 1..warm_kick random shifts: on Dumas n100 with due-time
    paths (all cold starts then begin from one path) the reference cost of a shifted cycle
    took 500-1000 starts or was never reached in 5 s; alternating with new paths keeps what
    those are good for (ready-time paths on n100 were 4.5x faster than kicks alone).
    Returns the best feasible route (or the least-late route when none was found), its cost,
    its total lateness, the number of history entries and the number of starts completed.
    """
    np.random.seed(seed)
    t0 = now()
    last = D.shape[0]
    r = np.empty(last + 1, dtype=np.int64)
    arr = np.empty(last + 1)
    dep = np.empty(last + 1)
    best = np.empty(last + 1, dtype=np.int64)
    best_cost = np.inf
    least_late = np.inf
    n_hist = 0
    starts = 0
    has_warm = warm_route.shape[0] == last + 1
    pos = np.empty(last, dtype=np.int64)
    for s in range(n_starts):
        warm = s == 0 and has_warm
        kicked = s % 2 == 0 and s > 0 and has_warm and warm_kick > 0 and best_cost < np.inf
        if warm:
            r[:] = warm_route
        elif kicked:
            r[:] = best
            positions(r, pos)
            for _ in range(np.random.randint(1, warm_kick + 1)):
                random_shift(r, pos)
        late = construct(
            r,
            arr,
            dep,
            init_kind,
            warm or kicked,
            construction_level_max,
            construction_restarts,
            deadline,
            D,
            tws,
            twe,
            twp,
            ready,
            due,
            inc,
        )
        starts += 1
        if late > 0.0:
            if best_cost == np.inf and late < least_late:
                least_late = late
                best[:] = r
        else:
            least_late = 0.0
            if warm:
                tries = warm_tries
            else:
                cold = s - 1 if has_warm else s
                tries = min(tries_per_level * tries_growth**cold, max_tries)
            cost, n_hist = gvns(
                r,
                arr,
                dep,
                level_max,
                int(tries),
                or_opt,
                deadline,
                target,
                t0,
                hist_t,
                hist_c,
                n_hist,
                best_cost,
                D,
                tws,
                twe,
                twp,
                due,
                inc,
            )
            if cost < best_cost:
                best_cost = cost
                best[:] = r
        if best_cost <= target + EPS or now() > deadline:
            break
    return best, best_cost, least_late, n_hist, starts
