"""Workcell families: rows, grids and random placements of 4 to 16 workpieces, and the bins.

:func:`make_layout` draws one workcell of a :class:`LayoutFamily` from a seed: the kind (a row,
two rows, a grid or random placements), the number of workpieces and each inspection's service
time (uniform in ``service_seconds``). Workpieces stay in the part of the table the UR10e
reaches and off the strip along the person's edge, where the parts bins and the tool tray are
(:func:`bin_positions`) and the hands rest.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from forehand.hrc.cell.workcell import Workcell, Workpiece

KINDS = ("row", "grid", "random")
BIN_INSET = 0.1  # m from the table's side edges to the side bins' centres
BIN_FROM_EDGE = 0.1  # m from the person's edge of the table to the bins' centres
Y_RANGE = (0.08, 0.32)  # where workpieces go (m): clear of the bins and the resting hands
HALF_SPAN = 0.5  # m: workpieces within |x| <= this (joint-space sweeps between pieces
# farther apart swing the wrist out over the person's side of the table)


@dataclass(frozen=True)
class LayoutFamily:
    """Which workcells :func:`make_layout` draws."""

    kinds: tuple[str, ...] = KINDS
    workpieces: tuple[int, int] = (4, 16)  # inclusive range
    service_seconds: tuple[float, float] = (0.5, 5.0)
    min_spacing: float = 0.15  # m between workpiece centres in random placements

    def __post_init__(self) -> None:
        object.__setattr__(self, "kinds", tuple(self.kinds))
        if not self.kinds or any(k not in KINDS for k in self.kinds):
            raise ValueError(f"kinds must be a non-empty subset of {KINDS}, got {self.kinds}")
        low, high = (int(v) for v in self.workpieces)
        if not 1 <= low <= high <= 16:
            raise ValueError(f"workpieces must be a range within 1..16, got {self.workpieces}")
        object.__setattr__(self, "workpieces", (low, high))
        a, b = (float(v) for v in self.service_seconds)
        if not 0 <= a <= b or not math.isfinite(b):
            raise ValueError(
                f"service_seconds must be a range (low, high), got {self.service_seconds}"
            )
        object.__setattr__(self, "service_seconds", (a, b))
        if not self.min_spacing > 0:
            raise ValueError(f"min_spacing must be positive, got {self.min_spacing}")


def bin_positions(workcell: Workcell) -> dict[str, np.ndarray]:
    """Table-plane centres (2,) of the left and right parts bins and the tool tray, along the
    person's edge (world -y)."""
    half = workcell.table.length / 2
    y = -workcell.table.width / 2 + BIN_FROM_EDGE
    return {
        "bin_left": np.array([-half + BIN_INSET, y]),
        "bin_right": np.array([half - BIN_INSET, y]),
        "tray": np.array([0.0, y]),
    }


def _row(n: int, half: float) -> list[tuple[float, float]]:
    rows = [0.16] if n <= 8 else [0.28, 0.1]
    per = [n // len(rows) + (i < n % len(rows)) for i in range(len(rows))]
    points = []
    for y, count in zip(rows, per):
        xs = np.linspace(-half, half, count) if count > 1 else np.array([0.0])
        points += [(float(x), y) for x in xs]
    return points


def _grid(n: int, half: float) -> list[tuple[float, float]]:
    rows = 2 if n <= 8 else 3
    cols = math.ceil(n / rows)
    ys = np.linspace(Y_RANGE[1] - 0.02, Y_RANGE[0], rows)
    xs = np.linspace(-half, half, cols)
    points = [(float(x), float(y)) for y in ys for x in xs]
    return points[:n]


def _random(
    n: int, half: float, spacing: float, rng: np.random.Generator
) -> list[tuple[float, float]]:
    # Many pieces do not fit ``spacing`` apart: pack them as tight as the area allows, but never
    # so tight that two 8 cm footprints could overlap (0.115 m > 0.08 sqrt 2).
    area = 2 * half * (Y_RANGE[1] - Y_RANGE[0])
    spacing = max(0.115, min(spacing, 0.85 * math.sqrt(area / n)))
    for _ in range(200):
        points: list[tuple[float, float]] = []
        for _ in range(2000):
            if len(points) == n:
                break
            p = (float(rng.uniform(-half, half)), float(rng.uniform(*Y_RANGE)))
            if all(math.dist(p, q) >= spacing for q in points):
                points.append(p)
        if len(points) == n:
            return points
    raise ValueError(f"cannot place {n} workpieces {spacing} m apart on the table")


def make_layout(
    seed: int, family: LayoutFamily | None = None, base: Workcell | None = None
) -> Workcell:
    """The workcell of ``family`` drawn from ``seed`` (table, robot and camera from ``base``)."""
    family = family or LayoutFamily()
    base = base or Workcell()
    rng, kind, n = _draw(seed, family)
    half = min(HALF_SPAN, base.table.length / 2 - 0.1)
    if kind == "row":
        points = _row(n, half)
    elif kind == "grid":
        points = _grid(n, half)
    else:
        points = _random(n, half, family.min_spacing, rng)
    services = rng.uniform(*family.service_seconds, size=n)
    ordered = sorted(points, key=lambda p: (-p[1], p[0]))  # far row first, left to right
    pieces = tuple(
        Workpiece(f"wp{i}", point, service_time=round(float(services[i]), 2))
        for i, point in enumerate(ordered)
    )
    return Workcell(table=base.table, workpieces=pieces, robot=base.robot, camera=base.camera)


def _draw(seed: int, family: LayoutFamily) -> tuple[np.random.Generator, str, int]:
    rng = np.random.default_rng([seed, 0x1A70])
    kind = family.kinds[int(rng.integers(len(family.kinds)))]
    n = int(rng.integers(family.workpieces[0], family.workpieces[1] + 1))
    return rng, kind, n


def describe_layout(seed: int, family: LayoutFamily | None = None) -> str:
    """``"grid of 9"``: the kind and size :func:`make_layout` draws for ``seed``."""
    _, kind, n = _draw(seed, family or LayoutFamily())
    return f"{kind} of {n}"
