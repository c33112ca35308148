"""What both peer adapters share: lazy imports, integer scaling, tour repair and history."""

from __future__ import annotations

import importlib
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from types import ModuleType

import numpy as np

from ..plan import Plan, evaluate
from ..problem import ProblemData
from ..result import Result

INSTALL_HINT = "pip install 'forehand[peers]'"

# Real-valued sets (Solomon-Potvin-Bengio, ...) carry at most 4-5 decimals; x 10000 keeps them
# exact up to the odd 5th decimal while staying far from int64 overflow.
REAL_SCALE = 10_000
_INT_LIMIT = 2**62  # headroom below int64 for sums of arcs and penalties


def require(module: str, solver: str) -> ModuleType:
    """Import ``module`` or raise an ImportError that says how to install the peers."""
    try:
        return importlib.import_module(module)
    except ImportError as error:
        raise ImportError(
            f"the {solver} peer adapter needs the optional dependency {module.split('.')[0]!r}; "
            f"install it with: {INSTALL_HINT}"
        ) from error


@dataclass(frozen=True)
class IntegerInstance:
    """The instance in the integer units the peers need: ``value * scale``, rounded."""

    scale: int
    durations: np.ndarray  # int64, diagonal zeroed (service times never appear on the diagonal)
    ready: np.ndarray  # int64, start of each node's first window
    due: np.ndarray  # int64, end of each node's last window (infinite -> finite horizon)
    windows: tuple[tuple[tuple[int, int], ...], ...]  # every window, scaled


def choose_scale(data: ProblemData, scale: int | None) -> int:
    """1 when every number is already an integer, else ``REAL_SCALE``; ``scale`` overrides."""
    if scale is not None:
        if int(scale) != scale or scale < 1:
            raise ValueError(f"scale must be a positive integer, got {scale}")
        return int(scale)
    finite = np.concatenate([data.durations.ravel(), data.tw_start, data.tw_end])
    finite = finite[np.isfinite(finite)]
    return 1 if np.array_equal(finite, np.round(finite)) else REAL_SCALE


def to_integers(data: ProblemData, scale: int | None) -> IntegerInstance:
    """Scale and round the matrix and windows (rounding may shift a tight window by 1 unit)."""
    factor = choose_scale(data, scale)
    durations = data.durations.copy()
    np.fill_diagonal(durations, 0.0)
    # No tour can end later than the latest ready time plus the longest arc out of every node,
    # so that is a safe stand-in for an unbounded due time.
    finite_ends = data.tw_end[np.isfinite(data.tw_end)]
    horizon = max(float(data.tw_start.max()), float(finite_ends.max(initial=0.0)))
    horizon += float(durations.max(axis=1).sum())
    if horizon * factor >= _INT_LIMIT:
        raise ValueError(f"scale {factor} overflows int64 on instance {data.name!r}")

    def scaled(values: np.ndarray) -> np.ndarray:
        return np.rint(np.minimum(values, horizon) * factor).astype(np.int64)

    windows = tuple(
        tuple((int(a), int(b)) for a, b in scaled(np.array(ws, dtype=np.float64)))
        for ws in data.windows
    )
    return IntegerInstance(factor, scaled(durations), scaled(data.ready), scaled(data.due), windows)


def check_tour(data: ProblemData, tour: Sequence[int] | None) -> tuple[int, ...] | None:
    """Validate a warm-start tour (a permutation of the customers) as ``solve`` does."""
    if tour is None:
        return None
    return evaluate(data, tour).tour


def complete_tour(data: ProblemData, visited: Iterable[int]) -> tuple[int, ...]:
    """``visited`` followed by every customer it misses, by due time.

    A peer that gave up on some customers still yields a full tour this way; forehand's
    ``evaluate`` then reports the appended customers (or what follows them) as late.
    """
    visited = tuple(int(c) for c in visited)
    seen = set(visited)
    missing = sorted(
        (c for c in range(1, data.num_nodes) if c not in seen), key=lambda c: (data.due[c], c)
    )
    return visited + tuple(missing)


def exact_history(
    history: Sequence[tuple[float, float]], plan: Plan
) -> tuple[tuple[float, float], ...]:
    """The peer's improvement log, trusted only as far as forehand's exact evaluation allows.

    Intermediate costs are the peer's integers divided by the scale; the last entry is the
    final tour, so it gets the exact cost. A final plan that is infeasible in the original units
    (possible after rounding) voids the log, since ``Result.history`` lists feasible costs only.
    """
    if not plan.feasible or not history:
        return ()
    *earlier, (seconds, _) = history
    return (*earlier, (seconds, plan.cost))


def trivial_result(data: ProblemData, solver: str, seed: int, runtime: float) -> Result:
    """Zero or one customer: there is nothing to order, so no peer is needed."""
    plan = evaluate(data, tuple(range(1, data.num_nodes)))
    history = ((0.0, plan.cost),) if plan.feasible else ()
    return Result(plan, runtime, solver, seed, 1, history)


def check_time_limit(time_limit: float) -> None:
    if not time_limit > 0:
        raise ValueError(f"time_limit must be positive, got {time_limit}")
