"""Compiled route timing shared by every search operator.

A route is an int64 array ``r`` of N + 1 positions: ``r[0] = r[N] = 0`` (depot) and the
customers in between. ``arr[p]`` is the arrival at position p and ``dep[p]`` the service start
(equal to the departure time, because service times live in the matrix). Windows are packed as
in :class:`ProblemData`: node v owns ``tws[twp[v]:twp[v + 1]]`` / ``twe[...]``.
"""

from __future__ import annotations

import sys
import time

import numba
import numpy as np
from llvmlite import ir
from numba.core import cgutils, types
from numba.extending import intrinsic

from forehand.jit import njit

TOL = 1e-7  # same as problem.FEASIBILITY_TOLERANCE
EPS = 1e-9  # a move must gain more than this to count as an improvement

_CLOCK_MONOTONIC = 1  # Linux's id; time.perf_counter reads the same clock there


@intrinsic
def _clock_monotonic(typingctx):  # pragma: no cover - compiled
    """clock_gettime(CLOCK_MONOTONIC) called from compiled code, in seconds.

    The symbol is linked by name, so the kernels stay cacheable (a ctypes pointer would not)."""

    def codegen(context, builder, signature, args):
        i32, i64, f64 = ir.IntType(32), ir.IntType(64), ir.DoubleType()
        timespec = ir.ArrayType(i64, 2)  # {tv_sec, tv_nsec} on 64-bit Linux
        fnty = ir.FunctionType(i32, [i32, timespec.as_pointer()])
        clock_gettime = cgutils.get_or_insert_function(builder.module, fnty, "clock_gettime")
        ts = cgutils.alloca_once(builder, timespec)
        builder.call(clock_gettime, [ir.Constant(i32, _CLOCK_MONOTONIC), ts])
        zero = ir.Constant(i32, 0)
        sec = builder.sitofp(builder.load(builder.gep(ts, [zero, zero])), f64)
        nsec = builder.sitofp(builder.load(builder.gep(ts, [zero, ir.Constant(i32, 1)])), f64)
        return builder.fadd(sec, builder.fmul(nsec, ir.Constant(f64, 1e-9)))

    return types.float64(), codegen


# (Under NUMBA_DISABLE_JIT the kernels run as Python, where an intrinsic cannot.)
if sys.platform.startswith("linux") and sys.maxsize > 2**32 and not numba.config.DISABLE_JIT:

    @njit(cache=True)
    def now() -> float:  # pragma: no cover - compiled
        """Seconds on time.perf_counter's clock, read without leaving compiled code: 37 ns
        here against 0.83 us through objmode, which was a fifth of a 25 us shake-and-descend
        on 30 customers (the searches read the clock every pass)."""
        return _clock_monotonic()

else:  # elsewhere perf_counter's clock differs from CLOCK_MONOTONIC (macOS) or has no such call

    @njit(cache=True)
    def now() -> float:  # pragma: no cover - compiled
        with numba.objmode(t="float64"):
            t = time.perf_counter()
        return t


@njit(cache=True)
def start_at(v, t, tws, twe, twp):  # pragma: no cover - compiled
    """Service start at node v reached at time t: wait for the next window still open."""
    for w in range(twp[v], twp[v + 1]):
        if t <= twe[w]:
            return t if t > tws[w] else tws[w]
    return t


@njit(cache=True)
def retime(r, arr, dep, lo, D, tws, twe, twp):  # pragma: no cover - compiled
    """Recompute arrival and start times from position ``lo`` (>= 1) to the end."""
    for p in range(lo, r.shape[0]):
        arr[p] = dep[p - 1] + D[r[p - 1], r[p]]
        dep[p] = start_at(r[p], arr[p], tws, twe, twp)


@njit(cache=True)
def init_schedule(r, arr, dep, D, tws, twe, twp):  # pragma: no cover - compiled
    arr[0] = tws[twp[0]]
    dep[0] = arr[0]
    retime(r, arr, dep, 1, D, tws, twe, twp)


@njit(cache=True)
def route_cost(r, D):  # pragma: no cover - compiled
    total = 0.0
    for p in range(r.shape[0] - 1):
        total += D[r[p], r[p + 1]]
    return total


@njit(cache=True)
def is_tour(r):  # pragma: no cover - compiled
    """Whether the route visits each customer 1..len(r) - 2 exactly once between depots."""
    n = r.shape[0] - 2
    if n < 0 or r[0] != 0 or r[n + 1] != 0:
        return False
    seen = np.zeros(n + 1, dtype=np.bool_)
    for p in range(1, n + 1):
        c = r[p]
        if c < 1 or c > n or seen[c]:
            return False
        seen[c] = True
    return True


@njit(cache=True)
def timed_route(r, D, tws, twe, twp, due):  # pragma: no cover - compiled
    """The route's (arrival, start, lateness, cost, largest lateness) in one call: a
    warm-started replan of 20 customers spent 6.5 us timing its start through four calls and
    numpy's indexing, and numpy's max over 20 latenesses cost another 2-6 us."""
    arr = np.empty(r.shape[0])
    dep = np.empty(r.shape[0])
    init_schedule(r, arr, dep, D, tws, twe, twp)
    late = np.empty(r.shape[0])
    most = 0.0
    for p in range(r.shape[0]):
        over = arr[p] - due[r[p]]
        late[p] = over if over > 0.0 else 0.0
        most = max(most, late[p])
    return arr, dep, late, route_cost(r, D), most


@njit(cache=True)
def cumulative_lateness(r, arr, due, cum):  # pragma: no cover - compiled
    """cum[p] = total lateness of positions 1..p; returns the route's total."""
    cum[0] = 0.0
    for p in range(1, r.shape[0]):
        late = arr[p] - due[r[p]]
        cum[p] = cum[p - 1] + (late if late > TOL else 0.0)
    return cum[r.shape[0] - 1]


@njit(cache=True)
def incompatible_arcs(D, ready, due):  # pragma: no cover - compiled
    """inc[i, j]: j can never follow i (directly or not), since a_i + c_ij > b_j."""
    n = D.shape[0]
    inc = np.zeros((n, n), dtype=np.bool_)
    for i in range(n):
        for j in range(n):
            if i != j and ready[i] + D[i, j] > due[j] + TOL:
                inc[i, j] = True
    return inc


@njit(cache=True)
def node_after_shift(r, i, j, p):  # pragma: no cover - compiled
    """Node at position p once the customer at position i has moved to position j."""
    if i < j:
        if p < i or p > j:
            return r[p]
        if p == j:
            return r[i]
        return r[p + 1]
    if p < j or p > i:
        return r[p]
    if p == j:
        return r[i]
    return r[p - 1]


@njit(cache=True)
def apply_shift(r, pos, i, j):  # pragma: no cover - compiled
    """Move the customer at position i to position j, keeping ``pos`` (node -> position)."""
    u = r[i]
    if i < j:
        for p in range(i, j):
            r[p] = r[p + 1]
            pos[r[p]] = p
    else:
        for p in range(i, j, -1):
            r[p] = r[p - 1]
            pos[r[p]] = p
    r[j] = u
    pos[u] = j


@njit(cache=True)
def positions(r, pos):  # pragma: no cover - compiled
    for p in range(1, r.shape[0] - 1):
        pos[r[p]] = p
