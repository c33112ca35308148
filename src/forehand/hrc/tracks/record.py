"""Training and test data for the track forecaster, recorded from simulated shifts, no rendering.

:func:`record_shift` runs one shift (:func:`~forehand.hrc.loop.shift.run_shift`) and, every
``every`` s of loop time, snapshots what the forecaster would see then
(:class:`~forehand.hrc.tracks.features.ObservationBuilder` fed by the shift's simulated hand
source: its noise, latency, dropouts and occlusion by the arm) and, after the shift, labels the
snapshot with what happened: both hands at the forecast grid times, whether each was in view,
the next contact (a hand arriving at a place after the pre-contact key frame) and, per
workpiece and 0.25 s bin, whether it was occupied (a hand where the supervisor would stop the
arm serving it, :class:`~forehand.hrc.safety.clearance.ArmClearance`, with the occupancy's
clearance margin).

:func:`record_dataset` records many shifts into a folder, one ``shift_SEED.npz`` each, written
atomically; a killed run resumes where it stopped (finished shifts are kept, never re-made).
"""

from __future__ import annotations

import math
import os
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from forehand.atomic import atomic_path
from forehand.forecasting.track_model import GRID, MAX_CONTACT, OCCUPANCY_BIN, OCCUPANCY_BINS
from forehand.hrc.arm.ur10e import base_transform, forward_kinematics
from forehand.hrc.cell.layouts import LayoutFamily, make_layout
from forehand.hrc.planning.occupancy_config import OccupancyConfig
from forehand.hrc.safety.clearance import ArmClearance
from forehand.hrc.safety.supervisor import TOOL_LENGTH
from forehand.hrc.sim.worker import sequences
from forehand.hrc.tracks.features import ObservationBuilder, TrackObservation
from forehand.hrc.tracks.work_state import WorkState, work_state_from_worker

PRE_CONTACT_FRAMES = 46  # the FHP pre-contact key frame p, 46 frames after the observation
RECORDING_PLANNERS = ("reactive", "static", "proactive:knowable")  # who the robot is, per seed


def tool_position(q: np.ndarray, base: np.ndarray) -> np.ndarray:
    """(3,) world position of the inspection tool's tip at joints ``q``."""
    flange = forward_kinematics(np.asarray(q, dtype=np.float64), base)
    return flange[:3, 3] + TOOL_LENGTH * flange[:3, 2]


class ShiftObserver:
    """Feeds an :class:`ObservationBuilder` from a shift's hand source and robot; ``snapshots``
    every ``every`` s from ``start`` s of loop time (for a recorder), and ``observation(now)``
    on demand (for the forecaster the planner asks)."""

    def __init__(self, history_seconds: float = 4.0, every: float | None = None,
                 start: float = 1.0, routine: bool = False, video: bool = False) -> None:  # fmt: skip
        self.history_seconds, self.every, self.start = history_seconds, every, start
        self.routine = routine  # also snapshot the routine model's forecast (a baseline)
        self.video = video  # and the shipped video forecaster's, on the shift's frames
        # (observation, routine grid points or None, video key points or None, shift frame)
        self.snapshots: list[
            tuple[TrackObservation, np.ndarray | None, np.ndarray | None, int]
        ] = []
        self._next = start

    def __call__(self, workcell, worker, board, hands, robot) -> None:
        self.workcell, self.worker, self.robot = workcell, worker, robot
        self.builder = ObservationBuilder(workcell, self.history_seconds)
        self.base = base_transform(workcell.robot)
        self.orders = sequences(workcell)
        self.warm = len(worker.history)  # loop time 0 is this shift frame
        if self.routine:
            from forehand.hrc.loop.shift_forecasts import RoutineForecast

            self._routine = RoutineForecast(workcell, worker, self.warm / worker.fps)
        if self.video:
            self._start_video()
        hands.listeners.append(self._heard)

    def _start_video(self) -> None:
        from forehand.hrc.loop.shift import VIDEO_FRAME, _video_forecaster
        from forehand.hrc.loop.shift_frames import ShiftFrames, video_forecast
        from forehand.hrc.loop.suite import with_image_size
        from forehand.hrc.planning.tracks import anchor_to_observed, hand_points_m

        cell = with_image_size(self.workcell, VIDEO_FRAME)
        camera = cell.make_camera()
        self.arm_path: list[np.ndarray] = []
        frames = ShiftFrames(cell, self.worker, self.arm_path, self.warm)
        forecast = video_forecast(cell, frames, _video_forecaster("video"),
                                  self.warm / self.worker.fps)  # fmt: skip

        def key_points(now: float, hands_now: np.ndarray) -> np.ndarray:
            made = forecast(now)
            if made is None:
                return np.full((2, 5, 2), np.nan)
            # as the loop uses it: each hand's forecast moved onto the hand seen now
            return hand_points_m(anchor_to_observed(made, hands_now, camera), camera)

        self._video_keys = key_points

    def work(self) -> WorkState:
        return work_state_from_worker(self.workcell, self.worker, self.orders)

    def observation(self, now: float) -> TrackObservation:
        return self.builder.observation(now, self.work())

    def _heard(self, now: float, report) -> None:
        self.builder.observe(report, tool_position(self.robot.q, self.base))
        if self.video:
            self.arm_path.append(self.robot.q.copy())
        if self.every is not None and now + 1e-9 >= self._next:
            self._next += self.every
            frame = self.warm + int(math.floor(now * self.worker.fps + 1e-9))
            routine = grid_points(*self._routine(now), now) if self.routine else None
            video = self._video_keys(now, report.positions_m) if self.video else None
            self.snapshots.append((self.observation(now), routine, video, frame))


def grid_points(points: np.ndarray, times: np.ndarray, t0: float) -> np.ndarray:
    """(2, G, 3) a dense forecast (points (K, 2, 3) at times (K,)) at the grid times after
    ``t0`` (linear; held before the first and after the last sample; NaN where a hand is not
    expected)."""
    at = t0 + np.asarray(GRID)
    out = np.empty((2, len(at), 3))
    for h in range(2):
        for k in range(3):
            out[h, :, k] = np.interp(at, times, points[:, h, k])
    return out


def occupied_frames(workcell, positions: np.ndarray, margin: float | None = None) -> np.ndarray:
    """(W, T) bool: at frame t some hand (positions (T, 2, 3), NaN = not there) is where the
    supervisor would stop the arm serving workpiece w (margin below ``margin``, by default the
    occupancy's clearance margin)."""
    margin = OccupancyConfig().clearance_margin if margin is None else margin
    clearance = ArmClearance(workcell)
    t = len(positions)
    points = positions[..., :2].reshape(-1, 2)
    finite = np.isfinite(points).all(axis=1)
    near = np.zeros((len(workcell.workpieces), len(points)), dtype=bool)
    if finite.any():
        near[:, finite] = clearance.serving_all(points[finite]) <= margin
    return near.reshape(len(workcell.workpieces), t, 2).any(axis=-1)


@dataclass
class Labels:
    """What happened after each snapshot (arrays stacked over snapshots)."""

    truth: np.ndarray  # (S, 2, G, 3) m, NaN = not in view
    contact: np.ndarray  # (S,) s
    contact_truth: np.ndarray  # (S, 2, 3)
    occupied: np.ndarray  # (S, W, BINS) bool


def label_snapshots(workcell, history: np.ndarray, frames: Sequence[int], arrivals: np.ndarray,
                    fps: float = 30.0) -> Labels:  # fmt: skip
    """Labels of snapshots taken at shift ``frames`` from the shift's truth ``history`` (T, 2,
    3) and the frames hands arrived at places (``arrivals``, sorted)."""
    T = len(history)
    offsets = np.round(np.asarray(GRID) * fps).astype(int)
    near = occupied_frames(workcell, history)
    # frame f + j (j = 1, 2, ...) lies j / fps s after the snapshot: in bin floor(j / 7.5)
    ahead_frames = np.arange(1, int(round(OCCUPANCY_BIN * OCCUPANCY_BINS * fps)) + 1)
    bins = np.minimum((ahead_frames / (OCCUPANCY_BIN * fps) + 1e-9).astype(int),
                      OCCUPANCY_BINS - 1)  # fmt: skip
    truth, contact, contact_truth, occupied = [], [], [], []
    nan = np.full((2, 3), np.nan)
    for f in frames:
        at = f + offsets
        truth.append(np.stack([history[a] if a < T else nan for a in at], axis=1))
        k = np.searchsorted(arrivals, f + PRE_CONTACT_FRAMES)
        if k < len(arrivals) and (arrivals[k] - f) / fps <= MAX_CONTACT:
            contact.append((arrivals[k] - f) / fps)
            contact_truth.append(history[min(arrivals[k], T - 1)])
        else:
            contact.append(MAX_CONTACT)
            contact_truth.append(history[min(f + int(MAX_CONTACT * fps), T - 1)])
        ahead = near[:, f + 1 : f + 1 + len(bins)]
        occ = np.zeros((near.shape[0], OCCUPANCY_BINS), dtype=bool)
        if ahead.shape[1]:
            np.logical_or.at(occ, (slice(None), bins[: ahead.shape[1]]), ahead)
        occupied.append(occ)
    return Labels(np.array(truth), np.array(contact), np.array(contact_truth), np.array(occupied))


def record_shift(workcell, seed: int, planner: str, shift=None, history_seconds: float = 4.0,
                 every: float = 0.5, routines=None, routine: bool = False,
                 video: bool = False) -> dict[str, np.ndarray]:  # fmt: skip
    """One shift's snapshots and labels as arrays (module docstring); ``routine``: also the
    routine model's forecast at every snapshot (the evaluation's baseline); ``video``: also the
    shipped video forecaster's key points on the shift's rendered frames (slow: rendering)."""
    from forehand.hrc.loop.shift import run_shift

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


def shift_arrays(seed: int, planner: str, observations: Sequence[TrackObservation],
                 labels: Labels, shift_truth: np.ndarray, arrivals: np.ndarray,
                 frames: Sequence[int]) -> dict[str, np.ndarray]:  # fmt: skip
    """The arrays of one shift file (what ``load_records`` reads): the snapshots' inputs, their
    labels, and the shift's truth and arrivals, so labels can be made again by another rule."""
    return {
        "seed": np.array(seed), "planner": np.array(planner),
        "t0": np.array([o.t0 for o in observations]),
        "history": np.stack([o.history for o in observations]).astype(np.float32),
        "context": np.stack([o.context for o in observations]).astype(np.float32),
        "workpieces": np.stack([o.workpieces for o in observations]).astype(np.float32),
        "anchors": np.stack([o.anchors for o in observations]),
        "truth": labels.truth, "contact": labels.contact, "contact_truth": labels.contact_truth,
        "occupied": labels.occupied,
        "shift_truth": shift_truth.astype(np.float32), "arrivals": arrivals,
        "snapshot_frames": np.array(frames, dtype=int),
    }  # fmt: skip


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
