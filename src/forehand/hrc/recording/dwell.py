"""Contacts in a recording: a tracked palm that stays in a workpiece's footprint.

A real session has no contact annotations, only the tracker's palms. A hand *dwells* at a
workpiece while its palm (seen, on the table plane) lies within the workpiece's square footprint
grown by ``margin`` on every side; a dwell of at least ``min_seconds`` is a contact, and the
contact's time is the dwell's start (the first report inside), as the FHP format puts
``contact_frame`` at the first frame of the hand's contact. Gaps of up to ``max_gap`` s (the
tracker missing the hand, or the palm's noise leaving the footprint for a moment) do not end a
dwell. The same rule finds dwells at the parts bins and the tool tray (within ``place_radius``
of their centres), which the track forecaster counts as arrivals at places.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from forehand.hrc.cell.layouts import bin_positions
from forehand.hrc.cell.workcell import Workcell
from forehand.hrc.perception.hands import HandReport

BIN_PLACES = ("bin_left", "bin_right", "tray")


@dataclass(frozen=True)
class DwellConfig:
    """The contact rule (module docstring): metres and seconds."""

    margin: float = 0.02
    min_seconds: float = 0.3
    max_gap: float = 0.2
    place_radius: float = 0.08

    def __post_init__(self) -> None:
        for name in ("margin", "min_seconds", "max_gap", "place_radius"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int | float):
                raise ValueError(f"DwellConfig.{name} must be a number, got {value!r}")
            if not (math.isfinite(value) and value >= 0):
                raise ValueError(f"DwellConfig.{name} must be finite and >= 0, got {value}")


@dataclass(frozen=True)
class Dwell:
    """A hand's stay at a place from ``start`` to ``end`` (s, report times)."""

    hand: int  # 0 left, 1 right
    place: str  # "workpiece" or one of BIN_PLACES
    workpiece: int  # index, -1 at a bin or the tray
    start: float
    end: float

    @property
    def seconds(self) -> float:
        return self.end - self.start


class Places:
    def __init__(self, workcell: Workcell, config: DwellConfig) -> None:
        boxes = np.array([w.footprint() for w in workcell.workpieces], dtype=np.float64)
        self.boxes = boxes + np.array([-1, -1, 1, 1]) * config.margin
        bins = bin_positions(workcell)
        self.bins = np.stack([bins[name] for name in BIN_PLACES])
        self.radius = config.place_radius

    def where(self, xy: np.ndarray) -> tuple[str, int] | None:
        x, y = xy
        inside = (self.boxes[:, 0] <= x) & (x <= self.boxes[:, 2])
        inside &= (self.boxes[:, 1] <= y) & (y <= self.boxes[:, 3])
        if inside.any():
            return "workpiece", int(np.argmax(inside))
        near = np.linalg.norm(self.bins - xy, axis=1) <= self.radius
        if near.any():
            return BIN_PLACES[int(np.argmax(near))], -1
        return None


def find_dwells(
    reports: Sequence[HandReport], workcell: Workcell, config: DwellConfig | None = None
) -> list[Dwell]:
    """Every dwell of either hand in ``reports`` (time-sorted), sorted by start."""
    config = config or DwellConfig()
    places = Places(workcell, config)
    dwells = [d for hand in (0, 1) for d in _hand_dwells(reports, hand, places, config)]
    return sorted(dwells, key=lambda d: (d.start, d.hand))


def _hand_dwells(reports: Sequence[HandReport], hand: int, places: Places,
                 config: DwellConfig) -> list[Dwell]:  # fmt: skip
    dwells: list[Dwell] = []
    run = None  # (place, start, last time inside)
    for report in reports:
        t = float(report.time)
        here = places.where(report.positions_m[hand, :2]) if report.visible[hand] else None
        if run is not None and (here is not None and here != run[0] or t - run[2] > config.max_gap):
            dwells += _dwell(hand, run, config)
            run = None
        if here is not None:
            run = (here, t, t) if run is None else (run[0], run[1], t)
    return dwells + (_dwell(hand, run, config) if run is not None else [])


def _dwell(hand: int, run: tuple, config: DwellConfig) -> list[Dwell]:
    (place, workpiece), start, end = run
    return (
        [Dwell(hand, place, workpiece, start, end)]
        if end - start >= config.min_seconds - 1e-9
        else []
    )


def contacts(dwells: Sequence[Dwell]) -> list[Dwell]:
    """The dwells at workpieces: the contacts."""
    return [d for d in dwells if d.place == "workpiece"]
