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
    tracker = DwellTracker(workcell, config)
    for report in reports:
        tracker.observe(report)
    return tracker.dwells(final=True)


class DwellTracker:
    """The dwells of both hands as the reports come in, known no earlier than a cell knows them.

    :meth:`dwells` at a time gives the dwells that have ended by then (a report elsewhere, or
    ``max_gap`` s without one inside) and the one under way when it has lasted ``min_seconds``
    (its end the newest report inside): what a live run can know, so that the training data
    made from a recording and the live forecaster's inputs come from the same rule.
    """

    def __init__(self, workcell: Workcell, config: DwellConfig | None = None) -> None:
        self.config = config or DwellConfig()
        self.places = Places(workcell, self.config)
        self._ended: list[Dwell] = []
        self._runs: list[tuple | None] = [None, None]  # per hand: (place, start, last inside)
        self._now = -math.inf

    def observe(self, report: HandReport) -> None:
        t = float(report.time)
        self._now = max(self._now, t)
        for hand in (0, 1):
            self._close_stale(hand, t)
            run = self._runs[hand]
            here = (self.places.where(report.positions_m[hand, :2])
                    if report.visible[hand] else None)  # fmt: skip
            if run is not None and here is not None and here != run[0]:
                self._ended += _dwell(hand, run, self.config)
                run = None
            if here is not None:
                run = (here, t, t) if run is None else (run[0], run[1], t)
            self._runs[hand] = run

    def _close_stale(self, hand: int, t: float) -> None:
        run = self._runs[hand]
        if run is not None and t - run[2] > self.config.max_gap:
            self._ended += _dwell(hand, run, self.config)
            self._runs[hand] = None

    def dwells(self, now: float | None = None, final: bool = False) -> list[Dwell]:
        """The dwells known at ``now`` (default: the newest report's time), sorted by start;
        ``final``: the reports have ended, so every run under way has ended too."""
        now = self._now if now is None else float(now)
        for hand in (0, 1):
            self._close_stale(hand, now)
        known = list(self._ended)
        for hand, run in enumerate(self._runs):
            if run is not None:
                known += _dwell(hand, run, self.config)
        if final:
            self._ended, self._runs = known, [None, None]
        return sorted(known, key=lambda d: (d.start, d.hand))

    def ended(self, now: float | None = None) -> list[Dwell]:
        """The dwells known at ``now`` to be over."""
        now = self._now if now is None else float(now)
        for hand in (0, 1):
            self._close_stale(hand, now)
        return sorted(self._ended, key=lambda d: (d.start, d.hand))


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
