"""Workcell families: arcs, lattices and random placements of shared workpieces, and the bins.

:func:`make_layout` draws one workcell of a :class:`LayoutFamily` from a seed: the table (length
and width), the kind (an arc, a lattice or random placements), the number of workpieces and each
inspection's service time (uniform in ``service_seconds``). The camera, the robot, the safety
mode and the person's stance come from the base workcell.

Real cells, not the paper's: the workpieces the person and the robot share lie in the person's
working zone, in front of them within their maximum reach (ISO 14738, ``[person]``, less
``REACH_MARGIN``), off the strip along their edge where the hands rest (``NEAR_STRIP``) and
clear of the parts bins and the tool tray (:func:`bin_positions`, themselves within the
person's normal reach); the robot stands across the table, so they are 0.5-1.1 m from its base
axis (``ROBOT_DISTANCE``). Nearest neighbours are 0.15-0.5 m apart (``min_spacing``,
``MAX_SPACING``). The zone moves with the person's edge, so it is the same on every table; a
longer table only adds room beyond the person's reach. It holds six to eight 0.08 m pieces
0.15 m apart beside the bins and the tray (the paper's family drew up to 16, most of them out of
the person's reach): the family draws 4 to 6.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from forehand.hrc.cell.workcell import Table, Workcell, Workpiece

KINDS = ("row", "grid", "random")
BIN_FROM_EDGE = 0.05  # m from the person's edge of the table to the side bins' centres
BIN_BEYOND_SHOULDER = 0.30  # m: the side bins this far out (x) from each shoulder joint
TRAY_FROM_EDGE = 0.04  # m: the tool tray in front of the person's middle, at the edge
# m between a workpiece's centre and a bin's or the tray's: their footprints (0.08 and 0.12 m)
# do not touch and a palm in a bin is outside the piece's occupancy region (0.09 m about it)
BIN_CLEARANCE = 0.14
NEAR_STRIP = 0.11  # m: workpiece centres this far in from the person's edge (hands rest there)
REACH_MARGIN = 0.01  # m inside the person's maximum reach
ROBOT_DISTANCE = (0.5, 1.1)  # m from the robot's base axis (real cells: across the table)
MAX_SPACING = 0.5  # m: no workpiece farther than this from its nearest neighbour
# m: the spacings a family may ask for: 0.08 m footprints 2 cm apart .. MAX_SPACING (how many
# pieces fit the person's zone at a spacing is another matter: make_layout says where not)
SPACING_RANGE = (0.10, MAX_SPACING)


@dataclass(frozen=True)
class LayoutFamily:
    """Which workcells :func:`make_layout` draws."""

    kinds: tuple[str, ...] = KINDS
    workpieces: tuple[int, int] = (4, 6)  # inclusive range (the person's zone holds 6-8)
    service_seconds: tuple[float, float] = (0.5, 5.0)
    min_spacing: float = 0.15  # m between workpiece centres
    table_length: tuple[float, float] = (1.2, 2.0)  # m, drawn uniformly (real cells' tables)
    table_width: tuple[float, float] = (0.6, 0.9)  # m, drawn uniformly
    # m between neighbouring workpieces in every kind (a sweep's axis): rows this far apart
    # along their arc, centred in front of the person, lattices at this pitch. None: rows
    # spread over their whole arc and lattices ``min_spacing`` apart (the family's own draw).
    spacing: float | None = None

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
        if not self.min_spacing > 0 or not math.isfinite(self.min_spacing):
            raise ValueError(f"min_spacing must be positive, got {self.min_spacing}")
        if self.spacing is not None:
            low, high = SPACING_RANGE
            if not low <= self.spacing <= high:
                raise ValueError(f"spacing must be within {low:g}..{high:g} m (footprints "
                                 f"apart .. MAX_SPACING), got {self.spacing}")  # fmt: skip
            object.__setattr__(self, "spacing", float(self.spacing))
        for name in ("table_length", "table_width"):
            a, b = (float(v) for v in getattr(self, name))
            if not 0 < a <= b or not math.isfinite(b):
                raise ValueError(f"{name} must be a range (low, high) of metres, got {(a, b)}")
            object.__setattr__(self, name, (a, b))


def bin_positions(workcell: Workcell) -> dict[str, np.ndarray]:
    """Table-plane centres (2,) of the left and right parts bins and the tool tray, along the
    person's edge (world -y): the bins beside the person, the tray in front of their middle,
    all within their normal reach."""
    left, right = workcell.shoulders[:, 0]
    edge = -workcell.table.width / 2
    limit = workcell.table.length / 2 - 0.07  # the bin's 0.12 m footprint stays on the table
    return {
        "bin_left": np.array([max(left - BIN_BEYOND_SHOULDER, -limit), edge + BIN_FROM_EDGE]),
        "bin_right": np.array([min(right + BIN_BEYOND_SHOULDER, limit), edge + BIN_FROM_EDGE]),
        "tray": np.array([(left + right) / 2, edge + TRAY_FROM_EDGE]),
    }


class _Zone:
    """The shared workpieces' zone of a workcell: which table-plane points may hold one."""

    def __init__(self, cell: Workcell) -> None:
        self.cell = cell
        self.joints = cell.shoulders[:, :2]
        self.bins = np.array(list(bin_positions(cell).values()))
        self.base = np.asarray(cell.robot.base_position[:2], dtype=float)
        self.edge = -cell.table.width / 2
        self.reach = cell.person.max_reach - REACH_MARGIN

    def allows(self, points: np.ndarray) -> np.ndarray:
        """(k,) for points (k, 2): a workpiece may be centred there."""
        points = np.atleast_2d(points)
        reach = np.linalg.norm(points[:, None] - self.joints, axis=-1).min(axis=1)
        bins = np.linalg.norm(points[:, None] - self.bins, axis=-1).min(axis=1)
        robot = np.linalg.norm(points - self.base, axis=1)
        half = 0.04 + 0.01  # a default footprint's half side and a centimetre
        table = self.cell.table
        return (
            (reach <= self.reach)
            & (points[:, 1] >= self.edge + NEAR_STRIP)
            & (bins >= BIN_CLEARANCE)
            & (robot >= ROBOT_DISTANCE[0])
            & (robot <= ROBOT_DISTANCE[1])
            & (np.abs(points[:, 0]) <= table.length / 2 - half)
            & (np.abs(points[:, 1]) <= table.width / 2 - half)
        )

    def arc(self, radius: float, step: float = 0.002) -> np.ndarray:
        """(k, 2) allowed points, in order from left to right, on the curve ``radius`` from the
        nearer shoulder joint (two arcs around the joints joined by a straight piece)."""
        (lx, y0), (rx, _) = self.joints
        theta = np.arange(math.pi, math.pi / 2, -step / radius)
        left = np.stack([lx + radius * np.cos(theta), y0 + radius * np.sin(theta)], 1)
        middle = np.stack([np.arange(lx, rx, step), np.full(int(np.ceil((rx - lx) / step)),
                           y0 + radius)], 1)[: len(np.arange(lx, rx, step))]  # fmt: skip
        right = np.stack([2 * (lx + rx) / 2 - left[::-1, 0], left[::-1, 1]], 1)
        curve = np.concatenate([left, middle, right])
        return curve[self.allows(curve)]


def _spread_on(curve: np.ndarray, n: int, spacing: float) -> list[tuple[float, float]] | None:
    """``n`` points evenly by arc length over ``curve`` (gaps along it ignored), or None where
    they would be closer than ``spacing``."""
    if len(curve) < n:
        return None
    length = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(curve, axis=0), axis=1))])
    # Jumps (where the curve leaves the zone, e.g. in front of the tray) do not count as length.
    steps = np.diff(length, prepend=0.0)
    length = np.cumsum(np.where(steps > 0.01, 0.0, steps))
    targets = np.linspace(0.0, length[-1], n) if n > 1 else np.array([length[-1] / 2])
    points = curve[np.searchsorted(length, targets).clip(0, len(curve) - 1)]
    if not _spaced(points, spacing):
        return None
    return [(float(x), float(y)) for x, y in points]


def _spaced(points: np.ndarray, spacing: float) -> bool:
    points = np.asarray(points, dtype=float).reshape(-1, 2)
    if len(points) < 2:
        return True
    gaps = np.linalg.norm(points[:, None] - points[None], axis=-1) + np.eye(len(points)) * 1e9
    nearest = gaps.min(axis=1)
    return bool(nearest.min() >= spacing - 1e-9 and nearest.max() <= MAX_SPACING + 1e-9)


def _pitched_on(curve: np.ndarray, n: int, spacing: float) -> list[tuple[float, float]] | None:
    """``n`` points ``spacing`` apart by arc length (gaps ignored), centred on ``curve``'s
    middle, or None where the curve is too short or they come closer than ``spacing``."""
    if len(curve) < n:
        return None
    steps = np.diff(np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(curve, axis=0),
                                                                    axis=1))]), prepend=0.0)
    length = np.cumsum(np.where(steps > 0.01, 0.0, steps))
    span = spacing * (n - 1)
    if span > length[-1]:
        return None
    targets = length[-1] / 2 + spacing * (np.arange(n) - (n - 1) / 2)
    points = curve[np.searchsorted(length, targets).clip(0, len(curve) - 1)]
    # a chord is shorter than its arc: allow the arc's few millimetres of sag
    if not _spaced(points, spacing - 0.005):
        return None
    return [(float(x), float(y)) for x, y in points]


def _row(zone: _Zone, n: int, spacing: float, rng: np.random.Generator, pitched: bool = False):
    """An arc at a drawn distance from the shoulders, the pieces evenly along it (fixtures set
    out around the person, as in assembly cells); ``pitched``: ``spacing`` apart, centred."""
    place = _pitched_on if pitched else _spread_on
    for radius in rng.permutation(np.linspace(zone.reach - 0.1, zone.reach - 0.02, 5)):
        points = place(zone.arc(float(radius)), n, spacing)
        if points is not None:
            return points
    return None


def _lattice(zone: _Zone, spacing: float, offset: np.ndarray) -> np.ndarray:
    """(k, 2) allowed sites of a hexagonal lattice ``spacing`` apart, shifted by ``offset``."""
    (lx, y0), (rx, _) = zone.joints
    pitch = spacing * math.sqrt(3) / 2  # between the lattice's rows
    rows = np.arange(zone.edge + NEAR_STRIP + offset[1], y0 + zone.reach, pitch)
    sites = []
    for k, y in enumerate(rows):
        shift = offset[0] + (spacing / 2 if k % 2 else 0.0)
        xs = np.arange(-1.0, 1.0, spacing) + shift
        sites += [(x, y) for x in xs]
    sites = np.array(sites).reshape(-1, 2)
    return sites[zone.allows(sites)] if len(sites) else sites


def _grid(zone: _Zone, n: int, spacing: float, rng: np.random.Generator):
    """The n sites of a hexagonal lattice nearest the person's middle (a packed set of
    fixtures in front of them)."""
    for _ in range(50):
        sites = _lattice(zone, spacing + 0.01, rng.uniform(0.0, spacing, 2))
        if len(sites) < n:
            continue
        centre = zone.joints.mean(axis=0)
        order = np.argsort(np.linalg.norm(sites - centre, axis=1), kind="stable")
        points = sites[order[:n]]
        if _spaced(points, spacing):
            return [(float(x), float(y)) for x, y in points]
    return None


def _random(zone: _Zone, n: int, spacing: float, rng: np.random.Generator):
    """Random sites of a randomly shifted lattice, each jittered a little: placements with no
    pattern that still keep ``spacing`` (dart throwing packs the zone too loosely)."""
    jitter = 0.005
    for _ in range(200):
        sites = _lattice(zone, spacing + 2 * jitter, rng.uniform(0.0, spacing, 2))
        if len(sites) < n:
            continue
        points = sites[rng.choice(len(sites), n, replace=False)]
        points = points + rng.uniform(-jitter, jitter, points.shape)
        if zone.allows(points).all() and _spaced(points, spacing):
            return [(float(x), float(y)) for x, y in points]
    return None


_PLACE = {"row": _row, "grid": _grid, "random": _random}


def make_layout(
    seed: int, family: LayoutFamily | None = None, base: Workcell | None = None
) -> Workcell:
    """The workcell of ``family`` drawn from ``seed`` (camera, robot, safety mode and person
    from ``base``). A kind that cannot place the drawn number of pieces falls back to the
    packed lattice (``grid``); ValueError if that cannot either."""
    family = family or LayoutFamily()
    base = base or Workcell()
    rng, kind, n = _draw(seed, family)
    table = Table(
        length=round(float(rng.uniform(*family.table_length)), 3),
        width=round(float(rng.uniform(*family.table_width)), 3),
        height=base.table.height,
    )
    # A workcell on the drawn table with the base's one workpiece nearest the person's middle
    # carries the settings; the zone is computed on it (the zone does not depend on pieces).
    probe = replace(base, table=table, workpieces=(Workpiece("probe", _probe_point(table, base)),))
    zone = _Zone(probe)
    spacing = family.min_spacing if family.spacing is None else family.spacing
    if kind == "row":
        points = _row(zone, n, spacing, rng, pitched=family.spacing is not None)
    else:
        points = _PLACE[kind](zone, n, spacing, rng)
    if points is None:  # the lattice packs the zone tightest
        points = _grid(zone, n, spacing, rng)
    if points is None:
        raise ValueError(
            f"cannot place {n} workpieces {spacing:g} m apart within the person's reach"
        )
    services = rng.uniform(*family.service_seconds, size=n)
    ordered = sorted(points, key=lambda p: (-round(p[1], 2), p[0]))  # far row first, left to right
    pieces = tuple(
        Workpiece(f"wp{i}", point, service_time=round(float(services[i]), 2))
        for i, point in enumerate(ordered)
    )
    return replace(base, table=table, workpieces=pieces)


def _probe_point(table: Table, base: Workcell) -> tuple[float, float]:
    """A point straight in front of the person, well inside any reach (for the probe cell)."""
    centre = base.person.centre(table.width)
    return float(centre[0]), float(max(centre[1] + 0.2, -table.width / 2 + 0.05))


def _draw(seed: int, family: LayoutFamily) -> tuple[np.random.Generator, str, int]:
    rng = np.random.default_rng([seed, 0x1A70])
    kind = family.kinds[int(rng.integers(len(family.kinds)))]
    n = int(rng.integers(family.workpieces[0], family.workpieces[1] + 1))
    return rng, kind, n


def describe_layout(seed: int, family: LayoutFamily | None = None) -> str:
    """``"grid of 9"``: the kind and size :func:`make_layout` draws for ``seed``."""
    _, kind, n = _draw(seed, family or LayoutFamily())
    return f"{kind} of {n}"
