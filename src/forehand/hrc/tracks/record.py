"""Training and test data for the track forecaster, recorded from simulated shifts, no rendering.

:func:`record_shift` runs one shift (:func:`~forehand.hrc.scenario.shift.run_shift`) and, every
``every`` s of loop time, snapshots what the forecaster would see then
(:class:`~forehand.hrc.scenario.track_observer.ShiftObserver`: an
:class:`~forehand.hrc.tracks.features.ObservationBuilder` fed by the shift's simulated hand
source, its noise, latency, dropouts and occlusion by the arm) and, after the shift, labels the
snapshot with what happened: both hands at the forecast grid times, whether each was in view,
the next contact (a hand arriving at a place after the pre-contact key frame) and, per
workpiece and 0.25 s bin, whether it was occupied (a hand where the supervisor would stop the
arm serving it, :class:`~forehand.hrc.safety.clearance.ArmClearance`, with the occupancy's
clearance margin; :mod:`forehand.hrc.tracks.labels`).

:func:`record_dataset` records many shifts into a folder, one ``shift_SEED.npz`` each, written
atomically; a killed run resumes where it stopped (finished shifts are kept, never re-made).
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from forehand.atomic import atomic_path
from forehand.hrc.cell.layouts import LayoutFamily, make_layout
from forehand.hrc.scenario.shift import run_shift
from forehand.hrc.scenario.track_observer import ShiftObserver
from forehand.hrc.tracks.labels import label_snapshots, shift_arrays

RECORDING_PLANNERS = ("reactive", "static", "proactive:knowable")  # who the robot is, per seed


def record_shift(workcell, seed: int, planner: str, shift=None, history_seconds: float = 4.0,
                 every: float = 0.5, routines=None, routine: bool = False,
                 video: bool = False) -> dict[str, np.ndarray]:  # fmt: skip
    """One shift's snapshots and labels as arrays (module docstring); ``routine``: also the
    routine model's forecast at every snapshot (the evaluation's baseline); ``video``: also the
    shipped video forecaster's key points on the shift's rendered frames (slow: rendering)."""
    observer = ShiftObserver(history_seconds, every, routine=routine, video=video)
    run = run_shift(workcell, seed, planner, shift, routines=routines, observer=observer)
    worker = run.worker
    history = np.array(worker.history).reshape(-1, 2, 3)
    arrivals = np.array(sorted(r.arrive for r in worker.steps if r.arrive >= 0), dtype=int)
    snaps = [s for s in observer.snapshots if s[-1] < len(history)]
    frames = [f for *_, f in snaps]
    labels = label_snapshots(workcell, history, frames, arrivals, worker.fps)
    obs = [o for o, *_ in snaps]
    extra = {"routine": np.stack([s[1] for s in snaps])} if routine else {}
    if video:
        extra["video"] = np.stack([s[2] for s in snaps])
    return extra | shift_arrays(seed, planner, obs, labels, history, arrivals, frames)


def _record_job(job) -> str:
    out, seed, planner, shift, history_seconds, family, routine, video, every = job
    path = Path(out) / f"shift_{seed}.npz"
    if path.exists():
        return str(path)
    workcell = make_layout(seed, family)
    arrays = record_shift(workcell, seed, planner, shift, history_seconds, every,
                          routine=routine, video=video)  # fmt: skip
    with atomic_path(path) as tmp:
        np.savez_compressed(tmp, **arrays)
    return str(path)


def record_dataset(out: str | os.PathLike, seeds: Sequence[int], shift=None,
                   history_seconds: float = 4.0, family: LayoutFamily | None = None,
                   planners: Sequence[str] = RECORDING_PLANNERS, workers: int = 1,
                   progress: bool = True, routine: bool = False,
                   video: bool = False, every: float = 0.5) -> list[Path]:  # fmt: skip
    """Record ``seeds`` into ``out`` (module docstring); the robot of seed s is
    ``planners[s % len(planners)]``; ``routine``: with the routine model's forecasts (for
    evaluation). Returns the shift files."""
    from tqdm import tqdm

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    family = family or LayoutFamily()
    jobs = [(str(out), int(s), planners[int(s) % len(planners)], shift, history_seconds, family,
             routine, video, every) for s in seeds]  # fmt: skip
    bar = tqdm(total=len(jobs), desc="recording shifts", unit="shift", disable=not progress)
    paths = []
    if workers <= 1:
        for job in jobs:
            paths.append(_record_job(job))
            bar.update()
    else:
        import multiprocessing as mp

        with mp.get_context("spawn").Pool(workers) as pool:
            for path in pool.imap(_record_job, jobs):
                paths.append(path)
                bar.update()
    bar.close()
    return [Path(p) for p in paths]
