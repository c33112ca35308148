"""What the track forecaster sees of a simulated shift: :class:`ShiftObserver`.

Registered as a shift's observer (:func:`~forehand.hrc.scenario.shift.run_shift`), it feeds an
:class:`~forehand.hrc.tracks.features.ObservationBuilder` from the shift's simulated hand source
(its noise, latency, dropouts and occlusion by the arm) and the robot: the forecaster of the
``proactive:track`` planner asks it for the observation now, and the track forecaster's
recorder (:mod:`forehand.hrc.tracks.record`) takes its snapshots, with the routine model's and
the shipped video forecaster's forecasts beside them for the evaluation's baselines.
"""

from __future__ import annotations

import math

import numpy as np

from forehand.hrc.arm.ur10e import base_transform
from forehand.hrc.planning.tracks import anchor_to_observed, hand_points_m
from forehand.hrc.runtime.specs import VIDEO_FRAME, video_forecaster
from forehand.hrc.scenario.episode_frames import with_image_size
from forehand.hrc.scenario.shift_forecasts import RoutineForecast
from forehand.hrc.scenario.shift_frames import ShiftFrames, video_forecast
from forehand.hrc.sim.worker import sequences
from forehand.hrc.tracks.features import ObservationBuilder, TrackObservation, tool_position
from forehand.hrc.tracks.labels import grid_points
from forehand.hrc.tracks.work_state import WorkState, work_state_from_worker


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
            self._routine = RoutineForecast(workcell, worker, self.warm / worker.fps)
        if self.video:
            self._start_video()
        hands.listeners.append(self._heard)

    def _start_video(self) -> None:
        cell = with_image_size(self.workcell, VIDEO_FRAME)
        camera = cell.make_camera()
        self.arm_path: list[np.ndarray] = []
        frames = ShiftFrames(cell, self.worker, self.arm_path, self.warm)
        forecast = video_forecast(cell, frames, video_forecaster("video"),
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
