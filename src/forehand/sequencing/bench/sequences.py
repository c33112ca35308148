"""Reproducible 5-cycle D-TSPTW sequences made from static benchmark instances.

Each sequence mimics a workcell: some customers are present from the start, others appear
later; customers leave once the robot has visited them; and some windows shift between cycles
(a hand arriving earlier or later than forecast). Every cycle is built around a known feasible
tour (a reference tour restricted to the present nodes), so every cycle has a feasible tour and
an upper bound on its cost.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from ..dynamic import Cycle, DynamicInstance
from ..plan import evaluate
from ..problem import ProblemData


@dataclass(frozen=True)
class SequenceSettings:
    """``late_fraction`` of the customers appear only in a later cycle; each cycle the first
    ``visited_per_cycle`` customers of the plan leave; ``shift_fraction`` of the present
    customers get their window shifted (within what keeps the reference tour feasible)."""

    num_cycles: int = 5
    late_fraction: float = 0.15
    visited_per_cycle: int = 1
    shift_fraction: float = 0.3

    def __post_init__(self) -> None:
        if self.num_cycles < 1:
            raise ValueError("num_cycles must be positive")
        if not 0 <= self.late_fraction < 1 or not 0 <= self.shift_fraction <= 1:
            raise ValueError("late_fraction must be in [0, 1) and shift_fraction in [0, 1]")
        if self.visited_per_cycle < 0:
            raise ValueError("visited_per_cycle must be >= 0")


def make_sequence(
    data: ProblemData,
    reference_tour: Sequence[int],
    seed: int,
    settings: SequenceSettings | None = None,
) -> DynamicInstance:
    """A D-TSPTW over ``data``'s nodes built around the feasible ``reference_tour``."""
    settings = settings or SequenceSettings()
    rng = np.random.default_rng(seed)
    reference = [int(c) for c in reference_tour]
    if not evaluate(data, reference).feasible:
        raise ValueError(f"{data.name}: the reference tour is not feasible")
    n = len(reference)
    num_late = int(round(settings.late_fraction * n))
    late = set(rng.choice(reference, size=num_late, replace=False).tolist()) if num_late else set()
    appear = {c: int(rng.integers(1, settings.num_cycles)) for c in late}
    windows = {c: data.windows[c] for c in range(data.num_nodes)}
    visited: set[int] = set()
    cycles = []
    for k in range(settings.num_cycles):
        present = [c for c in reference if c not in visited and appear.get(c, 0) <= k]
        sub = _feasible_restriction(data, present, windows)
        if k > 0:
            windows = _shift_windows(data, sub, windows, settings.shift_fraction, rng)
        nodes = (0, *sub)
        cycles.append(Cycle(nodes, tuple(windows[v] for v in nodes)))
        visited.update(sub[: settings.visited_per_cycle])
    return DynamicInstance(data.durations, tuple(cycles), f"{data.name}/seq{seed}")


def _schedule(data: ProblemData, tour: list[int], windows: dict) -> tuple[np.ndarray, np.ndarray]:
    """Arrival and start times of ``tour`` (global ids) under ``windows``."""
    from ..plan import service_start

    arrival = np.zeros(len(tour))
    start = np.zeros(len(tour))
    t, prev = windows[0][0][0], 0
    for k, v in enumerate(tour):
        arrival[k] = t + data.durations[prev, v]
        start[k] = t = service_start(windows[v], arrival[k])
        prev = v
    return arrival, start


def _feasible_restriction(data: ProblemData, present: list[int], windows: dict) -> list[int]:
    """Drop customers until the reference order over ``present`` is feasible (dropping can
    make later nodes later where the matrix breaks the triangle inequality)."""
    tour = list(present)
    while True:
        arrival, _ = _schedule(data, tour + [0], windows)
        due = np.array([windows[v][-1][1] for v in tour + [0]])
        late = np.flatnonzero(arrival > due + 1e-7)
        if late.size == 0:
            return tour
        tour.pop(max(0, min(late[0], len(tour)) - 1))


def _shift_windows(
    data: ProblemData, tour: list[int], windows: dict, fraction: float, rng: np.random.Generator
) -> dict:
    """Shift some single windows by up to half their width, keeping the tour's own timing:
    the new due time stays >= its arrival, the new ready time <= its start."""
    arrival, start = _schedule(data, tour, windows)
    windows = dict(windows)
    for k, v in enumerate(tour):
        if len(windows[v]) != 1 or rng.random() >= fraction:
            continue
        a, b = windows[v][0]
        half = (b - a) / 2
        low = max(-half, arrival[k] - b, -a)
        high = min(half, start[k] - a)
        if low >= high:
            continue
        s = float(np.floor(rng.uniform(low, high)))  # integers stay integers
        s = max(s, low) if s < low else s
        if a + s < 0 or b + s < arrival[k] or a + s > start[k]:
            continue
        windows[v] = ((a + s, b + s),)
    return windows
