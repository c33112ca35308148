"""Compiled penalised search: an iterated local search over tours that may be late.

The GVNS only ever walks feasible tours, so on wide windows it stops in deep local optima: on
Gendreau n80w200.001 every swap and every block move of up to 8 customers from its 492-tour
is infeasible or worse, yet the best-known 490 is a few moves away *through* late tours. This
search (the scheme PyVRP 0.14 uses for its tail, written for one route) prices lateness
instead of forbidding it: a tour costs its length plus ``penalty`` times its *time warp* (the
total by which arrivals overshoot their due times, each arrival pulled back to its due time so
lateness does not compound; Vidal et al. 2013). The penalty follows the share of feasible local
optima towards a target, and an iteration is ruin-and-recreate (a random customer and its
nearest neighbours removed and put back where they cost least), a granular local search, and
late-acceptance hill climbing (Burke & Bykov 2017).

Moves are priced in time proportional to the part of the tour they reorder: the route keeps the
schedule of every prefix (start time, time warp, length) and the time-warp segment data of every
suffix, so a move walks its changed block from the prefix and joins the unchanged suffix in
O(1). Only single time windows are handled (every shared benchmark set): a customer with two
windows is served by the GVNS alone.

A route is an int64 array ``r`` with the depot at both ends; ``late`` is the due time plus the
feasibility tolerance, so a tour with zero time warp is feasible under the same rule as
:func:`forehand.sequencing.plan.evaluate`.
"""

from __future__ import annotations

import numpy as np

from forehand.jit import njit

from ._timing import EPS, now

FEASIBLE_WARP = 1e-9  # time warp below this is rounding, not lateness (checked exactly after)
FEASIBLE_SHARE = 0.65  # PyVRP's target share of feasible local optima (+-5 %)
# Per unit of time warp, at the start. The search starts from the GVNS's feasible local optimum:
# a lenient start lets late acceptance drift from it into late tours while the penalty manager
# climbs (from 1.0 the first better tour of da Silva-Urrutia n200w300.001 came after 0.7-0.9 s,
# from 100 after 0.004-0.04 s; tried 1, 10, 30, 100, 300, 1000 on 9-35 shared instances). The
# manager then brings it down to the instance's level (measured 1-3 on Gendreau and Dumas,
# 20-90 on da Silva-Urrutia).
PENALTY_START = 100.0


@njit(cache=True)
def granular_neighbours(D, ready, late, k):  # pragma: no cover - compiled
    """The k customers nearest to each customer by PyVRP's proximity: the arc length plus
    0.2 x the wait it forces plus 1.0 x the time warp it forces, the smaller of both
    directions."""
    n = D.shape[0]
    k = min(k, n - 2)
    neigh = np.zeros((n, max(k, 1)), dtype=np.int64)
    prox = np.empty(n)
    for u in range(1, n):
        for v in range(n):
            if v == u or v == 0:
                prox[v] = np.inf
                continue
            a = (
                D[u, v]
                + 0.2 * max(ready[v] - D[u, v] - late[u], 0.0)
                + max(ready[u] + D[u, v] - late[v], 0.0)
            )
            b = (
                D[v, u]
                + 0.2 * max(ready[u] - D[v, u] - late[v], 0.0)
                + max(ready[v] + D[v, u] - late[u], 0.0)
            )
            prox[v] = min(a, b)
        order = np.argsort(prox)
        neigh[u, :k] = order[:k]
    return neigh


@njit(cache=True)
def _prefix(r, p0, D, ready, late, ft, fw, fd, fb):  # pragma: no cover - compiled
    """Start time, time warp and length of every prefix r[0..p], from p0 on; ``fb`` the
    length of each prefix travelled backwards (what a reversal costs on asymmetric arcs)."""
    if p0 == 0:
        ft[0] = ready[0]
        fw[0] = 0.0
        fd[0] = 0.0
        fb[0] = 0.0
        p0 = 1
    for p in range(p0, r.shape[0]):
        u = r[p - 1]
        v = r[p]
        t = ft[p - 1] + D[u, v]
        w = fw[p - 1]
        if t > late[v]:
            w += t - late[v]
            t = late[v]
        if t < ready[v]:
            t = ready[v]
        ft[p] = t
        fw[p] = w
        fd[p] = fd[p - 1] + D[u, v]
        fb[p] = fb[p - 1] + D[v, u]


@njit(cache=True)
def _suffix(r, p1, D, ready, late, sw, sl):  # pragma: no cover - compiled
    """Time warp and latest start of every suffix r[p..end], for p from p1 down to 0 (the
    part of Vidal et al. 2013's segment data that prices a move: the earliest start and the
    duration matter only to a route-duration limit, which the TSPTW has not)."""
    last = r.shape[0] - 1
    if p1 >= last:
        sw[last] = 0.0
        sl[last] = late[r[last]]
        p1 = last - 1
    for p in range(p1, -1, -1):
        v = r[p]
        c = D[v, r[p + 1]]
        # node v (duration 0, warp 0, window [ready, late]) joined to the suffix after it
        warp = max(ready[v] + c - sl[p + 1], 0.0)
        sw[p] = sw[p + 1] + warp
        sl[p] = min(sl[p + 1] - c, late[v]) + warp


@njit(cache=True)
def _walk(t, w, prev, v, D, ready, late):  # pragma: no cover - compiled
    t = t + D[prev, v]
    if t > late[v]:
        w += t - late[v]
        t = late[v]
    if t < ready[v]:
        t = ready[v]
    return t, w


@njit(cache=True)
def _join(t, w, prev, b, r, D, sw, sl):  # pragma: no cover - compiled
    """Total time warp once the suffix from position b follows ``prev`` started at t."""
    a = t + D[prev, r[b]]
    return w + sw[b] + max(a - sl[b], 0.0)


@njit(cache=True)
def _refresh(r, pos, lo, hi, D, ready, late, ft, fw, fd, fb, sw, sl):  # pragma: no cover
    for p in range(lo, hi + 1):
        pos[r[p]] = p
    _prefix(r, lo, D, ready, late, ft, fw, fd, fb)
    _suffix(r, hi, D, ready, late, sw, sl)


@njit(cache=True)
def _block_move_warp(r, i, length, j, bound_w, D, ready, late, ft, fw, sw, sl):  # pragma: no cover
    """Time warp once r[i:i+length] moves to just after position j (outside the block);
    returns early, with a value >= bound_w, once the warp reaches bound_w."""
    if j > i:
        t, w, prev = ft[i - 1], fw[i - 1], r[i - 1]
        for p in range(i + length, j + 1):
            t, w = _walk(t, w, prev, r[p], D, ready, late)
            prev = r[p]
            if w + sw[j + 1] >= bound_w:
                return bound_w
        for p in range(i, i + length):
            t, w = _walk(t, w, prev, r[p], D, ready, late)
            prev = r[p]
        return _join(t, w, prev, j + 1, r, D, sw, sl)
    t, w, prev = ft[j], fw[j], r[j]
    for p in range(i, i + length):
        t, w = _walk(t, w, prev, r[p], D, ready, late)
        prev = r[p]
    for p in range(j + 1, i):
        t, w = _walk(t, w, prev, r[p], D, ready, late)
        prev = r[p]
        if w + sw[i + length] >= bound_w:
            return bound_w
    return _join(t, w, prev, i + length, r, D, sw, sl)


@njit(cache=True)
def _apply_block_move(r, i, length, j):  # pragma: no cover - compiled
    """Move r[i:i+length] to just after position j; returns the changed range (lo, hi)."""
    block = r[i : i + length].copy()
    if j > i:
        for p in range(i + length, j + 1):
            r[p - length] = r[p]
        r[j - length + 1 : j + 1] = block
        return i, j
    for p in range(i - 1, j, -1):
        r[p + length] = r[p]
    r[j + 1 : j + 1 + length] = block
    return j + 1, i + length - 1


@njit(cache=True)
def _swap_warp(r, i, j, bound_w, D, ready, late, ft, fw, sw, sl):  # pragma: no cover - compiled
    """Time warp once the customers at positions i < j trade places."""
    t, w, prev = ft[i - 1], fw[i - 1], r[i - 1]
    t, w = _walk(t, w, prev, r[j], D, ready, late)
    prev = r[j]
    for p in range(i + 1, j):
        t, w = _walk(t, w, prev, r[p], D, ready, late)
        prev = r[p]
        if w + sw[j + 1] >= bound_w:
            return bound_w
    t, w = _walk(t, w, prev, r[i], D, ready, late)
    return _join(t, w, r[i], j + 1, r, D, sw, sl)


@njit(cache=True)
def _swap_delta(r, i, j, D):  # pragma: no cover - compiled
    u, v = r[i], r[j]
    a, b = r[i - 1], r[j + 1]
    if j == i + 1:
        return D[a, v] + D[v, u] + D[u, b] - D[a, u] - D[u, v] - D[v, b]
    c, d = r[i + 1], r[j - 1]
    return D[a, v] + D[v, c] + D[d, u] + D[u, b] - D[a, u] - D[u, c] - D[d, v] - D[v, b]


@njit(cache=True)
def _reversal_warp(r, i, j, bound_w, D, ready, late, ft, fw, sw, sl):  # pragma: no cover
    """Time warp once r[i..j] is reversed."""
    t, w, prev = ft[i - 1], fw[i - 1], r[i - 1]
    for p in range(j, i - 1, -1):
        t, w = _walk(t, w, prev, r[p], D, ready, late)
        prev = r[p]
        if w + sw[j + 1] >= bound_w:
            return bound_w
    return _join(t, w, prev, j + 1, r, D, sw, sl)


@njit(cache=True)
def _reversal_delta(r, i, j, D, fd, fb):  # pragma: no cover - compiled
    outer = D[r[i - 1], r[j]] + D[r[i], r[j + 1]] - D[r[i - 1], r[i]] - D[r[j], r[j + 1]]
    return outer + (fb[j] - fb[i]) - (fd[j] - fd[i])


@njit(cache=True)
def _best_insertion(r, m, u, penalty, D, ready, late, ft, fw, fd, sw, sl):  # pragma: no cover
    """Cheapest position (penalised) to insert u after, in the route r[0..m]."""
    best = np.inf
    best_p = 0
    for p in range(m):
        a, b = r[p], r[p + 1]
        t, w = _walk(ft[p], fw[p], a, u, D, ready, late)
        warp = _join(t, w, u, p + 1, r, D, sw, sl)
        cost = D[a, u] + D[u, b] - D[a, b] + penalty * warp
        if cost < best:
            best = cost
            best_p = p
    return best_p


@njit(cache=True)
def ruin_recreate(r, pos, n_remove, neigh, penalty, D, ready, late, ft, fw, fd, fb, sw, sl,
                  active):  # fmt: skip  # pragma: no cover - compiled
    """Remove a random customer and its ``n_remove - 1`` nearest neighbours, then put each
    back, in random order, where it costs least; marks them active."""
    last = r.shape[0] - 1
    n = last - 1
    centre = np.random.randint(1, n + 1)
    removed = np.empty(n_remove, dtype=np.int64)
    removed[0] = centre
    k = 1
    for v in neigh[centre]:
        if k >= n_remove:
            break
        removed[k] = v
        k += 1
    out = np.zeros(last, dtype=np.bool_)
    for q in range(k):
        out[removed[q]] = True
    m = 0
    for p in range(last + 1):
        if not out[r[p]] or p == 0 or p == last:
            r[m] = r[p]
            m += 1
    m -= 1  # r[0..m] is the reduced route, r[m] the closing depot
    np.random.shuffle(removed[:k])
    _prefix(r[: m + 1], 0, D, ready, late, ft, fw, fd, fb)
    _suffix(r[: m + 1], m, D, ready, late, sw, sl)
    for q in range(k):
        u = removed[q]
        p = _best_insertion(r, m, u, penalty, D, ready, late, ft, fw, fd, sw, sl)
        for s in range(m, p, -1):
            r[s + 1] = r[s]
        r[p + 1] = u
        # The suffixes after u are unchanged, one place further along.
        for arr in (sw, sl):
            arr[p + 2 : m + 2] = arr[p + 1 : m + 1].copy()
        m += 1
        _prefix(r[: m + 1], p + 1, D, ready, late, ft, fw, fd, fb)
        _suffix(r[: m + 1], p + 1, D, ready, late, sw, sl)
        active[u] = True
    for p in range(last + 1):
        pos[r[p]] = p


@njit(cache=True)
def local_search(r, pos, neigh, penalty, active, D, ready, late, ft, fw, fd, fb, sw, sl, deadline):
    # pragma: no cover - compiled
    """First-improvement descent on length + penalty x warp over the active customers:
    relocating blocks of 1-3 customers next to a granular neighbour, swapping with one,
    and reversing the path up to one. A customer becomes active again when a move changes one
    of its arcs; the descent stops between passes once ``deadline`` has passed."""
    last = r.shape[0] - 1
    n = last - 1
    improved_any = True
    while improved_any and now() <= deadline:
        improved_any = False
        order = np.random.permutation(n) + 1
        for u in order:
            if not active[u]:
                continue
            active[u] = False
            moved = _improve_customer(r, pos, u, neigh, penalty, D, ready, late, ft, fw, fd, fb,
                                      sw, sl, active)  # fmt: skip
            if moved:
                improved_any = True


@njit(cache=True)
def _activate(active, a, b, c, d, e, f):  # pragma: no cover - compiled
    """Mark the customers at the ends of the arcs a move changed (the depot is never one)."""
    active[a] = True
    active[b] = True
    active[c] = True
    active[d] = True
    active[e] = True
    active[f] = True
    active[0] = False


@njit(cache=True)
def _improve_customer(r, pos, u, neigh, penalty, D, ready, late, ft, fw, fd, fb, sw, sl,
                      active):  # fmt: skip  # pragma: no cover - compiled
    last = r.shape[0] - 1
    warp_now = fw[last]
    for v in neigh[u]:
        i = pos[u]
        jv = pos[v]
        # Relocate blocks starting at u, of 1..3 customers, after v or before v.
        for length in range(1, 4):
            if i + length > last:
                break
            first, tail = r[i], r[i + length - 1]
            removal = D[r[i - 1], r[i + length]] - D[r[i - 1], first] - D[tail, r[i + length]]
            for side in range(2):
                j = jv if side == 0 else jv - 1
                if i - 1 <= j <= i + length - 1:
                    continue
                delta = removal + D[r[j], first] + D[tail, r[j + 1]] - D[r[j], r[j + 1]]
                if delta - penalty * warp_now >= -EPS:
                    continue
                bound_w = warp_now - delta / penalty
                w = _block_move_warp(r, i, length, j, bound_w, D, ready, late, ft, fw, sw, sl)
                if delta + penalty * (w - warp_now) < -EPS:
                    _activate(active, r[i - 1], first, tail, r[i + length], r[j], r[j + 1])
                    lo, hi = _apply_block_move(r, i, length, j)
                    _refresh(r, pos, lo, hi, D, ready, late, ft, fw, fd, fb, sw, sl)
                    return True
        # Swap u and v.
        a, b = (i, jv) if i < jv else (jv, i)
        delta = _swap_delta(r, a, b, D)
        if delta - penalty * warp_now < -EPS:
            bound_w = warp_now - delta / penalty
            w = _swap_warp(r, a, b, bound_w, D, ready, late, ft, fw, sw, sl)
            if delta + penalty * (w - warp_now) < -EPS:
                _activate(active, r[a - 1], r[a], r[a + 1], r[b - 1], r[b], r[b + 1])
                x = r[a]
                r[a] = r[b]
                r[b] = x
                _refresh(r, pos, a, b, D, ready, late, ft, fw, fd, fb, sw, sl)
                return True
        # 2-opt making u -> v an arc (v after u) or v -> u (v before u).
        if jv > i + 1:
            a, b = i + 1, jv
        elif jv < i - 1:
            a, b = jv, i - 1
        else:
            continue
        delta = _reversal_delta(r, a, b, D, fd, fb)
        if delta - penalty * warp_now < -EPS:
            bound_w = warp_now - delta / penalty
            w = _reversal_warp(r, a, b, bound_w, D, ready, late, ft, fw, sw, sl)
            if delta + penalty * (w - warp_now) < -EPS:
                _activate(active, r[a - 1], r[a], r[a], r[b], r[b], r[b + 1])
                r[a : b + 1] = r[a : b + 1][::-1].copy()
                _refresh(r, pos, a, b, D, ready, late, ft, fw, fd, fb, sw, sl)
                return True
    return False


@njit(cache=True)
def penalised_ils(
    route,
    D,
    ready,
    late,
    neigh,
    deadline,
    target,
    max_remove,
    history_length,
    restart_after,
    feasible_share,
    penalty_start,
    t0,
    hist_t,
    hist_c,
    n_hist,
    best_so_far,
):
    # fmt: skip  # pragma: no cover - compiled
    """Iterated local search from the feasible ``route`` (improved in place to the best
    feasible tour found) until ``deadline`` or ``target``; returns (cost, history length,
    iterations). New bests below ``best_so_far`` are logged as in the GVNS."""
    last = route.shape[0] - 1
    n = last - 1
    size = last + 1
    ft, fw, fd, fb = np.empty(size), np.empty(size), np.empty(size), np.empty(size)
    sw, sl = np.empty(size), np.empty(size)
    pos = np.empty(last, dtype=np.int64)
    active = np.zeros(last, dtype=np.bool_)
    cur = route.copy()
    cand = route.copy()
    _refresh(cur, pos, 0, last, D, ready, late, ft, fw, fd, fb, sw, sl)
    cur_d, cur_w = fd[last], fw[last]
    best_d = cur_d if cur_w <= FEASIBLE_WARP else np.inf
    penalty = penalty_start
    hist_d = np.empty(history_length)
    hist_w = np.empty(history_length)
    hist_ok = np.zeros(history_length, dtype=np.bool_)
    init_d = cur_d + penalty * cur_w  # what an empty history slot accepts against
    run_best = best_d  # best feasible length since the last restart
    hist_at = 0
    feas_count = 0
    registered = 0
    since_improvement = 0
    patience = restart_after
    iters = 0
    max_remove = max(1, min(max_remove, n - 1))
    while best_d > target + EPS:
        if now() > deadline:
            break
        iters += 1
        if since_improvement >= patience:
            # Stuck in one basin (on Gendreau n80w200.001 half the seeds reach 490 in 0.1 s,
            # the others stay at 491-492 for 100 000 iterations): start over from a random
            # tour, each time more patient.
            cur[1:last] = np.random.permutation(n) + 1
            _refresh(cur, pos, 0, last, D, ready, late, ft, fw, fd, fb, sw, sl)
            cur_d, cur_w = fd[last], fw[last]
            init_d = cur_d + penalty * cur_w
            patience = int(patience * 1.5)
            run_best = np.inf
            hist_ok[:] = False
            hist_at = 0
            since_improvement = 0
        cand[:] = cur
        ruin_recreate(cand, pos, np.random.randint(1, max_remove + 1), neigh, penalty, D, ready,
                      late, ft, fw, fd, fb, sw, sl, active)  # fmt: skip
        local_search(cand, pos, neigh, penalty, active, D, ready, late, ft, fw, fd, fb, sw, sl,
                     deadline)  # fmt: skip
        cand_d, cand_w = fd[last], fw[last]
        feasible = cand_w <= FEASIBLE_WARP
        feas_count += feasible
        registered += 1
        if registered == 500:  # PyVRP's penalty manager: 65 % feasible, +-5 %
            share = feas_count / registered
            if share < feasible_share - 0.05:
                penalty = min(penalty * 1.5, 1e5)
            elif share > feasible_share + 0.05:
                penalty = max(penalty * 0.9, 0.1)
            feas_count = 0
            registered = 0
        since_improvement += 1
        if feasible and cand_d < run_best - EPS:
            run_best = cand_d
            since_improvement = 0
        if feasible and cand_d < best_d - EPS:
            route[:] = cand
            best_d = cand_d
            since_improvement = 0
            # A new best: a full descent from it may improve it further, or trade length for
            # lateness (then the candidate goes on, infeasible, as in PyVRP).
            active[:] = True
            local_search(cand, pos, neigh, penalty, active, D, ready, late, ft, fw, fd, fb,
                         sw, sl, deadline)  # fmt: skip
            cand_d, cand_w = fd[last], fw[last]
            if cand_w <= FEASIBLE_WARP and cand_d < best_d - EPS:
                route[:] = cand
                best_d = cand_d
            if best_d < best_so_far - EPS and n_hist < hist_t.shape[0]:
                hist_t[n_hist] = now() - t0
                hist_c[n_hist] = best_d
                n_hist += 1
                best_so_far = best_d
        # Late-acceptance hill climbing with both of Burke & Bykov's refinements (accept an
        # improvement on the current tour too; write the history only when it improves).
        cand_cost = cand_d + penalty * cand_w
        cur_cost = cur_d + penalty * cur_w
        if hist_ok[hist_at]:
            late_cost = hist_d[hist_at] + penalty * hist_w[hist_at]
        else:
            late_cost = init_d
        if cand_cost < late_cost or cand_cost < cur_cost:
            cur[:] = cand
            cur_d, cur_w = cand_d, cand_w
            cur_cost = cand_cost
        if cur_cost < late_cost or not hist_ok[hist_at]:
            hist_d[hist_at] = cur_d
            hist_w[hist_at] = cur_w
            hist_ok[hist_at] = True
        hist_at = (hist_at + 1) % history_length
    return best_d, n_hist, iters


@njit(cache=True)
def seed(value):  # pragma: no cover - compiled
    """Seed numba's generator (separate from NumPy's) for a reproducible search."""
    np.random.seed(value)
