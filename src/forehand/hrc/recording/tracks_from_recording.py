"""A session recording as the track forecaster's data: one ``shift_SEED.npz`` as
:mod:`forehand.hrc.tracks.record` writes for a simulated shift, read by
:func:`forehand.forecasting.track_data.load_records` and ``forehand tracks train``.

The forecaster's inputs are made as in the loop: an
:class:`~forehand.hrc.tracks.features.ObservationBuilder` fed every recorded hand report (in
time order) with the tool's position then (from the newest ``/robot/state`` joints, as the live
loop computes it; the home pose when the recording has no robot), a snapshot every
``every`` s from 1 s after the first report. Labels come from the same session after the fact
(:func:`~forehand.hrc.tracks.labels.label_snapshots`): the *truth* is the tracked palms on a
30 fps grid (the newest report at most 0.1 s old; a real session has nothing better), arrivals
are the starts of the hands' dwells at workpieces, bins and the tray
(:mod:`~forehand.hrc.recording.dwell`), occupancy follows from the truth as in simulation.

The work state. A simulated shift reads it off the simulated person; a real cell would know it
from its work instructions and events (the MES), which a recording does not hold. It is
estimated at each snapshot from the recording up to then only, by the same
:class:`~forehand.hrc.tracks.estimated_work.WorkEstimator` a live run feeds its forecaster with
(so the data a cell is fine-tuned on and what its forecaster sees live come from one rule;
its docstring lists what is estimated and how).
"""

from __future__ import annotations

import bisect
import math
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from forehand.atomic import atomic_path, file_exists_error
from forehand.forecasting.fhp_format import FPS
from forehand.hrc.perception.hands import HandReport
from forehand.hrc.tracks.estimated_work import WorkEstimator

from . import channels as ch
from .dwell import DwellConfig, find_dwells
from .reader import SessionReader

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
    from forehand.hrc.arm.ur10e import base_transform
    from forehand.hrc.tracks.features import ObservationBuilder, tool_position
    from forehand.hrc.tracks.labels import label_snapshots, shift_arrays

    workcell = reader.workcell
    reports = reader.hands()
    if not reports:
        raise ValueError(f"{reader.path}: the recording has no hand reports")
    origin = reports[0].time
    frames = int(math.floor((reports[-1].time - origin) * FPS + 1e-6)) + 1
    truth = grid_truth(reports, origin, frames)
    dwells = find_dwells(reports, workcell, dwell)
    arrivals = np.array(sorted({int(round((d.start - origin) * FPS)) for d in dwells}), dtype=int)
    work = WorkEstimator(workcell, reader.metadata, dwell)
    robot = reader.robot_states()
    robot_times = [o.time for o in robot]
    plans = reader.plans()
    fed_plans = fed_robot = 0
    base = base_transform(workcell.robot)
    home = np.asarray(workcell.robot.home_joints, dtype=np.float64)
    builder = ObservationBuilder(workcell, history_seconds)
    snapshots, snapshot_frames = [], []
    next_snapshot = origin + 1.0
    for report in reports:
        # what the cell knew at this report: the plans and robot states up to it, in time order
        while fed_plans < len(plans) and plans[fed_plans][0] <= report.time + 1e-9:
            work.observe_plan(plans[fed_plans][1])
            fed_plans += 1
        while fed_robot < len(robot) and robot_times[fed_robot] <= report.time + 1e-9:
            work.observe_robot(robot[fed_robot])
            fed_robot += 1
        work.observe_report(report)
        # the tool from the newest joints, as the live loop computes it (tool_position)
        q = robot[fed_robot - 1].q if fed_robot else home
        builder.observe(report, tool_position(q, base))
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
    return shift_arrays(seed, PLANNER, snapshots, labels, truth, arrivals, snapshot_frames)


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
