"""What the track forecaster sees, as arrays: the hand source's reports over the last N seconds,
the robot's tool, and the work as a cell knows it (:mod:`forehand.hrc.tracks.work_state`).

:class:`ObservationBuilder` is fed every loop step (``observe(report, tool)``: the hand
source's newest report and the tool's position) and keeps a 10 Hz history; ``observation(now,
work)`` returns a :class:`TrackObservation` whose arrays have the sizes of
:class:`~forehand.forecasting.track_model.TrackModelConfig`'s defaults:

- history, per 10 Hz step (18): per hand x, y (the person's frame, below), height (10 cm),
  seen, vx, vy (m/s), seconds since last seen (/3 s); the tool's x, y (person's frame), z and
  speed;
- context (26): handedness, units left, units open, the newest unit's progress, a gate waiting,
  workpieces waiting; per hand its step's place (5 one-hot), time in the step over its median,
  arrived; the bins' and the tray's centres (person's frame);
- per workpiece (13): centre (person's frame), in the newest open unit, in an open unit,
  gated, waiting for inspection, a hand's step there, rank in the person's order after the
  current piece, distance to each hand's anchor, seconds since a hand was near it (/10 s), the
  tool's distance to it and its change over the last 0.5 s.

Positions are in the *person's frame* (feature version :data:`FEATURE_VERSION`): metres from
the midpoint between the person's shoulder joints (``workcell.shoulders``; by default 0.12 m
behind the middle of their table edge), world axes (the person faces +y in every cell), divided
by :data:`FRAME_SCALE` (0.5 m, about the person's reach, so the zone they work in spans about
-1..1). Nothing in the features depends on the table's size: a scene moved with the person (a
wider table moves their edge) gives the same features, so one checkpoint serves every table of
the family and a user's own cell. (Version 1 divided world positions by the table's half sizes;
its checkpoints only fit the table they were made for.) Heights, speeds and distances are
metres as before.

A hand's *anchor* is its last seen position (the forecaster predicts offsets from it); a hand
never seen is anchored at its side of the person's edge (0.25 m either side of the shoulders'
midpoint, 0.1 m in from a default stance's edge). Nothing here is computed from the
future: the history holds what was reported up to now.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass

import numpy as np

from forehand.forecasting.track_train import FEATURE_VERSION
from forehand.hrc.arm.ur10e import forward_kinematics
from forehand.hrc.cell.layouts import bin_positions
from forehand.hrc.cell.person import SHOULDER_BEHIND_EDGE
from forehand.hrc.cell.workcell import Workcell
from forehand.hrc.perception.hands import HandReport
from forehand.hrc.safety.supervisor import TOOL_LENGTH
from forehand.hrc.tracks.work_state import PLACES, WorkState

HISTORY_FEATURES, CONTEXT_FEATURES, WORKPIECE_FEATURES = 18, 26, 13
RATE = 10.0  # Hz
NEAR = 0.15  # m: a hand this close to a workpiece's centre has been "near" it
VELOCITY_WINDOW = 0.3  # s
FRAME_SCALE = 0.5  # m: positions in the person's frame are divided by this (module docstring)
REST = np.array([0.25, SHOULDER_BEHIND_EDGE + 0.1])  # a never-seen hand's anchor, person frame


def person_origin(workcell: Workcell) -> np.ndarray:
    """(2,) the person's frame's origin: the midpoint between their shoulder joints (x, y)."""
    return np.asarray(workcell.shoulders, dtype=np.float64).mean(axis=0)[:2]


def to_person_frame(points: np.ndarray, origin: np.ndarray) -> np.ndarray:
    """World (..., 2) positions as features: metres from ``origin`` over FRAME_SCALE."""
    return (np.asarray(points, dtype=np.float64)[..., :2] - origin) / FRAME_SCALE


@dataclass(frozen=True, eq=False)
class TrackObservation:
    """The forecaster's inputs at ``t0`` (float32 arrays) and each hand's anchor (2, 3) m."""

    t0: float
    history: np.ndarray  # (N, HISTORY_FEATURES)
    context: np.ndarray  # (CONTEXT_FEATURES,)
    workpieces: np.ndarray  # (W, WORKPIECE_FEATURES)
    anchors: np.ndarray  # (2, 3)


class ObservationBuilder:
    """The rolling 10 Hz history of one cell (module docstring)."""

    def __init__(self, workcell: Workcell, history_seconds: float = 4.0) -> None:
        self.workcell = workcell
        self.steps = int(round(history_seconds * RATE))
        self.origin = person_origin(workcell)
        self.centres = np.array([w.position for w in workcell.workpieces], dtype=np.float64)
        bins = bin_positions(workcell)
        self.places = np.concatenate([bins["bin_left"], bins["bin_right"], bins["tray"]])
        rest = self.origin + REST * np.array([[-1.0, 1.0], [1.0, 1.0]])
        self.anchors = np.concatenate([rest, np.full((2, 1), 0.03)], axis=1)
        self.last_seen = np.full(2, -math.inf)
        self.rows: deque = deque(maxlen=self.steps)
        self.tool_track: deque = deque(maxlen=int(RATE) + 1)
        self.seen_positions: list[deque] = [deque(maxlen=8), deque(maxlen=8)]
        self.last_near = np.full(len(self.centres), -math.inf)
        self.next_sample = -math.inf

    def observe(self, report: HandReport, tool: np.ndarray) -> None:
        """Take the newest report and the tool's position (3,); keeps a row every 0.1 s."""
        t = float(report.time)
        for h in range(2):
            if report.visible[h]:
                p = np.asarray(report.positions_m[h], dtype=np.float64)
                if not self.seen_positions[h] or self.seen_positions[h][-1][0] < t:
                    self.seen_positions[h].append((t, p))
                self.anchors[h] = p
                self.last_seen[h] = t
                d = np.linalg.norm(self.centres - p[:2], axis=1)
                self.last_near[d <= NEAR] = t
        if t + 1e-9 < self.next_sample:
            return
        self.next_sample = (math.floor(t * RATE + 1e-6) + 1) / RATE
        tool = np.asarray(tool, dtype=np.float64)
        speed = 0.0
        if self.tool_track:
            t_prev, p_prev = self.tool_track[-1]
            speed = float(np.linalg.norm(tool - p_prev) / max(t - t_prev, 1e-3))
        self.tool_track.append((t, tool))
        row = np.zeros(HISTORY_FEATURES, dtype=np.float32)
        for h in range(2):
            base = 7 * h
            age = t - self.last_seen[h]
            p = self.anchors[h]
            row[base : base + 2] = to_person_frame(p, self.origin)
            row[base + 2] = (p[2] - 0.03) / 0.1
            row[base + 3] = float(report.visible[h])
            row[base + 4 : base + 6] = self._velocity(h, t) if report.visible[h] else 0.0
            row[base + 6] = min(age, 3.0) / 3.0 if math.isfinite(age) else 1.0
        row[14:16] = to_person_frame(tool, self.origin)
        row[16] = tool[2]
        row[17] = speed
        self.rows.append(row)

    def _velocity(self, h: int, t: float) -> np.ndarray:
        seen = [(s, p) for s, p in self.seen_positions[h] if t - s <= VELOCITY_WINDOW + 1e-9]
        if len(seen) < 2:
            return np.zeros(2)
        (s0, p0), (s1, p1) = seen[0], seen[-1]
        return (p1[:2] - p0[:2]) / max(s1 - s0, 1e-3)

    def observation(self, now: float, work: WorkState) -> TrackObservation:
        history = np.zeros((self.steps, HISTORY_FEATURES), dtype=np.float32)
        rows = list(self.rows)
        if rows:
            history[self.steps - len(rows) :] = np.stack(rows)
            history[: self.steps - len(rows), [6, 13]] = 1.0  # before the start: never seen
        else:
            history[:, [6, 13]] = 1.0
        return TrackObservation(
            float(now), history, self._context(work), self._workpieces(now, work),
            self.anchors.copy(),
        )  # fmt: skip

    def _context(self, work: WorkState) -> np.ndarray:
        c = np.zeros(CONTEXT_FEATURES, dtype=np.float32)
        n = max(len(self.centres), 1)
        c[0] = float(work.right_handed)
        c[1] = (work.units_total - work.units_done) / max(work.units_total, 1)
        c[2] = len(work.open_units) / 2
        if work.open_units:
            newest = work.open_units[-1]
            c[3] = newest.steps_done / max(newest.steps_total, 1)
        c[4] = float(any(u.gated for u in work.open_units))
        c[5] = len(work.pending) / n
        for h, step in enumerate(work.hands):
            base = 6 + 7 * h
            c[base + PLACES.index(step.place)] = 1.0
            c[base + 5] = min(step.elapsed / step.median, 3.0) / 3.0 if step.place != "none" else 0
            c[base + 6] = float(step.arrived)
        c[20:26] = to_person_frame(self.places.reshape(3, 2), self.origin).reshape(6)
        return c

    def _workpieces(self, now: float, work: WorkState) -> np.ndarray:
        n = len(self.centres)
        f = np.zeros((n, WORKPIECE_FEATURES), dtype=np.float32)
        if n == 0:
            return f
        f[:, 0:2] = to_person_frame(self.centres, self.origin)
        open_pieces = [u.workpiece for u in work.open_units]
        for u in work.open_units:
            f[u.workpiece, 3] = 1.0
            f[u.workpiece, 4] = max(f[u.workpiece, 4], float(u.gated))
        if open_pieces:
            f[open_pieces[-1], 2] = 1.0
        for w in work.pending:
            f[w, 5] = 1.0
        for step in work.hands:
            if step.workpiece >= 0:
                f[step.workpiece, 6] = 1.0
        if work.order:
            current = open_pieces[-1] if open_pieces else None
            start = work.order.index(current) if current in work.order else -1
            for k in range(len(work.order)):
                w = work.order[(start + 1 + k) % len(work.order)]
                f[w, 7] = k / n
        f[:, 8] = np.linalg.norm(self.centres - self.anchors[0, :2], axis=1)
        f[:, 9] = np.linalg.norm(self.centres - self.anchors[1, :2], axis=1)
        since = now - self.last_near
        f[:, 10] = np.where(np.isfinite(since), np.minimum(since, 10.0), 10.0) / 10.0
        if self.tool_track:
            tool = self.tool_track[-1][1][:2]
            d = np.linalg.norm(self.centres - tool, axis=1)
            f[:, 11] = d
            old = [p for s, p in self.tool_track if self.tool_track[-1][0] - s >= 0.5 - 1e-6]
            if old:
                f[:, 12] = d - np.linalg.norm(self.centres - old[-1][:2], axis=1)
        return f


def tool_position(q: np.ndarray, base: np.ndarray) -> np.ndarray:
    """(3,) world position of the inspection tool's tip at joints ``q``."""
    flange = forward_kinematics(np.asarray(q, dtype=np.float64), base)
    return flange[:3, 3] + TOOL_LENGTH * flange[:3, 2]
