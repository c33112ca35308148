"""A session recording as the track forecaster's data: one ``shift_SEED.npz`` as
:mod:`forehand.hrc.tracks.record` writes for a simulated shift, read by
:func:`forehand.forecasting.track_data.load_records` and ``forehand tracks train``.

The forecaster's inputs are made as in the loop: an
:class:`~forehand.hrc.tracks.features.ObservationBuilder` fed every recorded hand report (in
time order) with the tool's position then (the newest ``/robot/state`` flange pose plus the
inspection tool's length; the home pose when the recording has no robot), a snapshot every
``every`` s from 1 s after the first report. Labels come from the same session after the fact
(:func:`~forehand.hrc.tracks.record.label_snapshots`): the *truth* is the tracked palms on a
30 fps grid (the newest report at most 0.1 s old; a real session has nothing better), arrivals
are the starts of the hands' dwells at workpieces, bins and the tray
(:mod:`~forehand.hrc.recording.dwell`), occupancy follows from the truth as in simulation.

The work state. A simulated shift reads it off the simulated person; a real cell would know it
from its work instructions and events (the MES), which a recording does not hold. What is
estimated here, at each snapshot from the recording up to then only (:func:`work_state_at`):

- ``right_handed``: the session's ``right_handed`` metadata ("true" / "false") when the runtime
  wrote it, else whether the right hand has spent at least as long at workpieces so far;
- ``units_total``: the ``units_total`` metadata, else the number of workpieces; ``units_done``:
  the robot's inspections finished so far (``Dwell`` finish events in ``/robot/state``);
- ``pending``: the robot's remaining inspections in the newest ``/plan`` (none before one);
- ``open_units``: the workpieces of each hand's newest workpiece dwell in the last
  ``OPEN_SECONDS`` s, its dwells there as the steps done, one more step to go, never gated;
- per hand its step: the place its palm is in now (a workpiece, the bin on the dominant or the
  support side, the tray; arrived), else ``none``; elapsed since it left its previous place;
  the median of its earlier steps at that kind of place (1 s before there is one);
- ``order``: the routine order (``forehand.hrc.sim.worker.sequences``) that best explains the
  order of the workpieces dwelt at so far (:func:`~forehand.hrc.tracks.work_state.estimated_order`).
"""

from __future__ import annotations

import bisect
import math
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from forehand.atomic import atomic_path, file_exists_error
from forehand.forecasting.fhp_format import FPS
from forehand.hrc.arm.robot import Dwell as DwellCommand
from forehand.hrc.arm.robot import RobotObservation
from forehand.hrc.cell.workcell import Workcell
from forehand.hrc.perception.hands import HandReport
from forehand.hrc.planning.contract import PlanDecision, PlanningState
from forehand.hrc.tracks.work_state import HandStep, OpenUnit, WorkState, estimated_order

from . import channels as ch
from .dwell import Dwell, DwellConfig, Places, find_dwells
from .reader import SessionReader

OPEN_SECONDS = 10.0
TRUTH_MAX_AGE = 0.1  # s: an older report at a grid frame leaves the hand unknown there
PLANNER = "recorded"


def tracks_from_recording(
    recording: str | Path | SessionReader,
    out: str | Path,
    *,
    dwell: DwellConfig | None = None,
    every: float = 0.5,
    history_seconds: float = 4.0,
    seed: int = 0,
    overwrite: bool = False,
) -> Path:
    """Write the session's track samples to ``out`` (a ``shift_SEED.npz``; ``seed`` is its
    id); refuses an existing file unless ``overwrite``."""
    reader = recording if isinstance(recording, SessionReader) else SessionReader(recording)
    reader.require(ch.HAND_REPORT, ch.WORKCELL)
    out = Path(out)
    if out.exists() and not overwrite:
        raise file_exists_error(out)
    arrays = track_arrays(reader, dwell or DwellConfig(), every, history_seconds, seed)
    out.parent.mkdir(parents=True, exist_ok=True)
    with atomic_path(out) as temporary:
        np.savez_compressed(temporary, **arrays)
    return out


def track_arrays(reader: SessionReader, dwell: DwellConfig, every: float,
                 history_seconds: float, seed: int) -> dict[str, np.ndarray]:  # fmt: skip
    """The shift file's arrays (the keys :func:`~forehand.hrc.tracks.record.record_shift`
    writes)."""
    from forehand.hrc.arm.ur10e import base_transform, forward_kinematics
    from forehand.hrc.safety.supervisor import TOOL_LENGTH
    from forehand.hrc.tracks.features import ObservationBuilder
    from forehand.hrc.tracks.record import label_snapshots

    workcell = reader.workcell
    reports = reader.hands()
    if not reports:
        raise ValueError(f"{reader.path}: the recording has no hand reports")
    origin = reports[0].time
    frames = int(math.floor((reports[-1].time - origin) * FPS + 1e-6)) + 1
    truth = grid_truth(reports, origin, frames)
    dwells = find_dwells(reports, workcell, dwell)
    arrivals = np.array(sorted({int(round((d.start - origin) * FPS)) for d in dwells}), dtype=int)
    work = WorkEstimator(workcell, dwells, reader.plans(), reader.robot_states(),
                         reader.metadata, dwell)  # fmt: skip
    robot = reader.robot_states()
    robot_times = [o.time for o in robot]
    home = forward_kinematics(np.asarray(workcell.robot.home_joints, dtype=np.float64),
                              base_transform(workcell.robot))  # fmt: skip
    builder = ObservationBuilder(workcell, history_seconds)
    snapshots, snapshot_frames = [], []
    next_snapshot = origin + 1.0
    for report in reports:
        k = bisect.bisect_right(robot_times, report.time + 1e-9) - 1
        pose = robot[k].tcp_pose if k >= 0 else home
        builder.observe(report, pose[:3, 3] + TOOL_LENGTH * pose[:3, 2])
        if report.time + 1e-9 >= next_snapshot:
            next_snapshot += every * max(1, math.floor((report.time - next_snapshot) / every + 1))
            frame = int(round((report.time - origin) * FPS))
            if frame < frames:
                snapshots.append(builder.observation(report.time, work.at(report, report.time)))
                snapshot_frames.append(frame)
    if not snapshots:
        raise ValueError(
            f"{reader.path}: hand reports span {(frames - 1) / FPS:.2f} s, too short for a "
            "track snapshot (the first is 1 s after the first report)"
        )
    labels = label_snapshots(workcell, truth, snapshot_frames, arrivals, FPS)
    return {
        "seed": np.array(seed), "planner": np.array(PLANNER),
        "t0": np.array([o.t0 for o in snapshots]),
        "history": np.stack([o.history for o in snapshots]).astype(np.float32),
        "context": np.stack([o.context for o in snapshots]).astype(np.float32),
        "workpieces": np.stack([o.workpieces for o in snapshots]).astype(np.float32),
        "anchors": np.stack([o.anchors for o in snapshots]),
        "truth": labels.truth, "contact": labels.contact, "contact_truth": labels.contact_truth,
        "occupied": labels.occupied,
        "shift_truth": truth.astype(np.float32), "arrivals": arrivals,
        "snapshot_frames": np.array(snapshot_frames, dtype=int),
    }  # fmt: skip


def grid_truth(reports: Sequence[HandReport], origin: float, frames: int) -> np.ndarray:
    """(T, 2, 3) the palms seen at each 30 fps frame from ``origin`` (NaN: unknown there)."""
    times = [r.time for r in reports]
    truth = np.full((frames, 2, 3), np.nan)
    for k in range(frames):
        t = origin + k / FPS
        i = bisect.bisect_right(times, t + 1e-9) - 1
        if i >= 0 and t - times[i] <= TRUTH_MAX_AGE + 1e-9:
            truth[k] = reports[i].positions_m  # NaN rows where not visible
    return truth


class WorkEstimator:
    """The work state a cell can tell from its recording up to a time (module docstring)."""

    def __init__(self, workcell: Workcell, dwells: Sequence[Dwell],
                 plans: Sequence[tuple[float, PlanningState, PlanDecision]],
                 robot: Sequence[RobotObservation], metadata: dict[str, str],
                 dwell: DwellConfig) -> None:  # fmt: skip
        from forehand.hrc.sim.worker import sequences

        self.workcell, self.dwells = workcell, list(dwells)
        self.places = Places(workcell, dwell)
        self.orders = sequences(workcell)
        self.plan_times = [p[0] for p in plans]
        self.remaining = [tuple(p[1].remaining) for p in plans]
        self.inspections = sorted(e.time for o in robot for e in o.events
                                  if e.kind == "finish" and isinstance(e.command, DwellCommand))  # fmt: skip
        handed = metadata.get("right_handed", "").strip().lower()
        self.right_handed = {"true": True, "false": False}.get(handed)
        units = metadata.get("units_total", "")
        self.units_total = int(units) if units.isdigit() else len(workcell.workpieces)

    def at(self, report: HandReport, t: float) -> WorkState:
        done = [d for d in self.dwells if d.end <= t]
        started = [d for d in self.dwells if d.start <= t]
        right = self._right_handed(done)
        k = bisect.bisect_right(self.plan_times, t + 1e-9) - 1
        pending = self.remaining[k] if k >= 0 else ()
        units_done = min(bisect.bisect_right(self.inspections, t + 1e-9), self.units_total)
        hands = tuple(self._step(report, h, t, done, right) for h in (0, 1))
        pieces = [d.workpiece for d in started if d.place == "workpiece"]
        pieces = [w for i, w in enumerate(pieces) if i == 0 or pieces[i - 1] != w]
        order = estimated_order(self.orders, pieces)
        return WorkState(right, self.units_total, units_done, self._open(started, t),
                         tuple(int(w) for w in pending), hands, order)  # fmt: skip

    def _right_handed(self, done: Sequence[Dwell]) -> bool:
        if self.right_handed is not None:
            return self.right_handed
        seconds = [sum(d.seconds for d in done if d.hand == h and d.place == "workpiece")
                   for h in (0, 1)]  # fmt: skip
        return seconds[1] >= seconds[0]

    def _open(self, started: Sequence[Dwell], t: float) -> tuple[OpenUnit, ...]:
        units: list[OpenUnit] = []
        for h in (0, 1):
            mine = [d for d in started if d.hand == h and d.place == "workpiece"]
            if not mine or t - min(mine[-1].end, t) > OPEN_SECONDS:
                continue
            w = mine[-1].workpiece
            if any(u.workpiece == w for u in units):
                continue
            steps = sum(1 for d in started if d.place == "workpiece" and d.workpiece == w
                        and t - d.start <= OPEN_SECONDS * 3)  # fmt: skip
            units.append(OpenUnit(w, steps, steps + 1, False))
        return tuple(units)

    def _step(self, report: HandReport, h: int, t: float, done: Sequence[Dwell],
              right: bool) -> HandStep:  # fmt: skip
        mine = [d for d in done if d.hand == h]
        left_at = mine[-1].end if mine else -math.inf
        elapsed = t - left_at if math.isfinite(left_at) else 0.0
        here = self.places.where(report.positions_m[h, :2]) if report.visible[h] else None
        if here is None:
            return HandStep("none", -1, max(elapsed, 0.0), 1.0, False)
        place, workpiece = here
        place = _routine_place(place, right)
        steps = [b.end - a.end for a, b in zip(mine, mine[1:])
                 if _routine_place(b.place, right) == place]  # fmt: skip
        median = float(np.median(steps)) if steps else 1.0
        return HandStep(place, workpiece, max(elapsed, 0.0), max(median, 0.1), True)


def _routine_place(place: str, right_handed: bool) -> str:
    """A dwell's place in the routine's words: the bin on the dominant hand's side is
    ``bin_dominant`` (whichever hand reaches into it)."""
    if place in ("workpiece", "tray"):
        return place
    dominant_bin = "bin_right" if right_handed else "bin_left"
    return "bin_dominant" if place == dominant_bin else "bin_support"
