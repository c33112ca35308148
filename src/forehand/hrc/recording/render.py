"""Render a session recording as a video: what the camera saw and what the loop made of it.

Each recorded camera frame, in order, with drawn on it (OpenCV, through the workcell's camera
at the frame's size):

- the workpieces' footprints, each labelled with its rank in the newest plan's order; the
  robot's current target (the workpiece it is moving to, else the plan's first) in yellow;
- the tracked palms (the newest hand report at or before the frame, if under
  ``RenderConfig.hands_max_age`` old): cyan left, magenta right;
- the newest forecast's key points p3 .. c per hand as a path on the table (projected through
  the camera), its dots as bright as the hand's existence probability;
- a text line with the session time, what the robot is doing, its target and the planned order;
- while the robot is held (paused or stopping), a red band with the newest supervisor event.

Only the camera and the hand reports are needed; forecasts, plans, robot states and events are
drawn when the recording has them. The video plays at the recording's frame rate (the median
frame interval).
"""

from __future__ import annotations

import bisect
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from forehand.hrc.cell.camera import Camera
from forehand.hrc.cell.workcell import Workcell

from . import channels as ch
from .images import camera_for_size
from .reader import SessionReader
from .writer import forecast_points_m

HAND_RGB = ((0, 230, 230), (230, 0, 230))
TARGET_RGB, PIECE_RGB, HOLD_RGB = (255, 220, 0), (200, 200, 200), (220, 30, 30)


@dataclass(frozen=True)
class RenderConfig:
    """How old (s) a hand report or a forecast may be and still be drawn; how long (s) a
    supervisor event's text stays up."""

    hands_max_age: float = 0.5
    forecast_max_age: float = 1.0
    event_seconds: float = 3.0

    def __post_init__(self) -> None:
        for name in ("hands_max_age", "forecast_max_age", "event_seconds"):
            if not getattr(self, name) > 0:
                raise ValueError(f"RenderConfig.{name} must be positive, got {getattr(self, name)}")


class _Latest:
    """The newest of a time-sorted list at or before a time (times asked in any order)."""

    def __init__(self, items: list, time_of) -> None:
        self.items, self.times = items, [float(time_of(x)) for x in items]

    def at(self, t: float, max_age: float | None = None):
        k = bisect.bisect_right(self.times, t + 1e-9) - 1
        if k < 0 or (max_age is not None and t - self.times[k] > max_age):
            return None
        return self.items[k]


def render_session(
    recording: str | Path,
    out: str | Path,
    *,
    workcell: Workcell | None = None,
    size: tuple[int, int] | None = None,
    overwrite: bool = False,
    config: RenderConfig | None = None,
) -> Path:
    """Render ``recording`` (a session .mcap) into the mp4 ``out`` (module docstring).

    ``workcell``: instead of the recording's own (e.g. a later calibration); ``size``: (width,
    height) of the video (default: the frames'). Refuses an existing ``out`` unless
    ``overwrite``; ValueError naming the file when the recording lacks a needed channel.
    """
    from forehand.forecasting.video import write_clip

    out = Path(out)
    if out.exists() and not overwrite:
        raise FileExistsError(f"{out} already exists; pass overwrite=True to replace it")
    reader = SessionReader(recording)
    reader.require(ch.CAMERA_IMAGE, ch.HAND_REPORT, *(() if workcell else (ch.WORKCELL,)))
    workcell = workcell or reader.workcell
    overlay = _Overlay(reader, workcell, config or RenderConfig())
    frames = (overlay.draw(t, image, size) for t, image in reader.frames())
    return write_clip(out, frames, fps=recording_fps(reader.frame_times()))


def recording_fps(times: list[float]) -> float:
    """Frames per second of a recording: one over its median frame interval (30 without two
    distinct frame times)."""
    steps = np.diff(np.asarray(times, dtype=np.float64))
    steps = steps[steps > 0]
    return float(1.0 / np.median(steps)) if len(steps) else 30.0


class _Overlay:
    def __init__(self, reader: SessionReader, workcell: Workcell, config: RenderConfig) -> None:
        self.workcell, self.config = workcell, config
        self.hands = _Latest(reader.hands(), lambda r: r.time)
        self.forecasts = _Latest(reader.forecasts(), lambda x: x[0])
        self.plans = _Latest(reader.plans(), lambda x: x[0])
        self.robot = _Latest(reader.robot_states(), lambda o: o.time)
        self.events = _Latest(reader.events(), lambda e: e.time)
        self.names = [w.name for w in workcell.workpieces]
        self._cameras: dict[tuple[int, int], Camera] = {}

    def camera(self, size: tuple[int, int]) -> Camera:
        if size not in self._cameras:
            self._cameras[size] = camera_for_size(self.workcell.camera, size)
        return self._cameras[size]

    def draw(self, t: float, image: np.ndarray, size: tuple[int, int] | None) -> np.ndarray:
        import cv2

        if size is not None and (image.shape[1], image.shape[0]) != tuple(size):
            image = cv2.resize(image, tuple(size), interpolation=cv2.INTER_AREA)
        image = np.ascontiguousarray(image)
        camera = self.camera(image.shape[:2])
        scale = max(image.shape[0] / 480.0, 0.25)
        plan = self.plans.at(t)
        robot = self.robot.at(t)
        target = _target(plan)
        self._pieces(image, camera, plan, target, scale)
        self._forecast(image, camera, t, scale)
        self._palms(image, camera, t, scale)
        self._text(image, t, robot, plan, target, scale)
        return image

    def _pieces(self, image, camera, plan, target, scale) -> None:
        import cv2

        order = plan[2].order if plan is not None else ()
        for w, piece in enumerate(self.workcell.workpieces):
            x0, y0, x1, y1 = piece.footprint()
            corners = np.array([[x0, y0], [x1, y0], [x1, y1], [x0, y1]])
            uv = camera.project(np.column_stack([corners, np.full(4, piece.height)]))
            if not np.isfinite(uv).all():
                continue
            colour = TARGET_RGB if w == target else PIECE_RGB
            thick = max(1, int(round(2 * scale))) * (2 if w == target else 1)
            cv2.polylines(image, [np.round(uv).astype(np.int32)], True, colour, thick)
            if w in order:
                corner = tuple(int(v) for v in np.round(uv.min(axis=0)))
                _put(image, str(order.index(w) + 1), corner, colour, scale)

    def _palms(self, image, camera, t, scale) -> None:
        import cv2

        report = self.hands.at(t, self.config.hands_max_age)
        if report is None:
            return
        uv = camera.project(report.positions_m)
        for h in range(2):
            if report.visible[h] and np.isfinite(uv[h]).all():
                centre = tuple(int(v) for v in np.round(uv[h]))
                cv2.circle(image, centre, max(3, int(8 * scale)), HAND_RGB[h], -1)

    def _forecast(self, image, camera, t, scale) -> None:
        import cv2

        made = self.forecasts.at(t, self.config.forecast_max_age)
        if made is None:
            return
        forecast = made[1]
        points = forecast_points_m(forecast, self.workcell)  # (2, 5, 2)
        uv = camera.project(np.concatenate([points, np.zeros((2, 5, 1))], axis=-1))
        for h in range(2):
            keep = np.isfinite(uv[h]).all(axis=1)
            path = np.round(uv[h][keep]).astype(np.int32)
            if len(path) >= 2:
                cv2.polylines(image, [path], False, HAND_RGB[h], max(1, int(2 * scale)))
            for p, e in zip(path, forecast.existence[h][keep]):
                shade = tuple(int(c * (0.3 + 0.7 * float(np.clip(e, 0, 1)))) for c in HAND_RGB[h])
                cv2.circle(image, (int(p[0]), int(p[1])), max(2, int(4 * scale)), shade, -1)

    def _text(self, image, t, robot, plan, target, scale) -> None:
        import cv2

        doing = robot.current if robot is not None else "?"
        goal = f" -> {self.names[target]}" if target is not None else ""
        order = " ".join(self.names[w] for w in plan[2].order) if plan is not None else "-"
        step = int(14 * max(scale, 0.6))
        _put(image, f"{t:.2f} s  robot {doing}{goal}", (4, step), (255, 255, 255), scale)
        _put(image, f"order {order}", (4, 2 * step), (255, 255, 255), scale)
        held = robot is not None and (robot.paused or robot.stopping)
        if held:
            height = image.shape[0]
            band = int(22 * max(scale, 0.6))
            cv2.rectangle(image, (0, height - band), (image.shape[1], height), HOLD_RGB, -1)
            event = self.events.at(t, self.config.event_seconds)
            text = "HOLD" + (f": {event.kind} {event.text}" if event is not None else "")
            _put(image, text, (4, height - band // 3), (255, 255, 255), scale)


def _target(plan) -> int | None:
    if plan is None:
        return None
    _, state, decision = plan
    if state.moving_to is not None:
        return int(state.moving_to)
    return int(decision.order[0]) if decision.order else None


def _put(image: np.ndarray, text: str, origin: tuple[int, int], colour, scale: float) -> None:
    import cv2

    font_scale = max(0.3, 0.5 * scale)
    cv2.putText(image, text, origin, cv2.FONT_HERSHEY_SIMPLEX, font_scale, (0, 0, 0), 2,
                cv2.LINE_AA)  # fmt: skip
    cv2.putText(image, text, origin, cv2.FONT_HERSHEY_SIMPLEX, font_scale, colour, 1, cv2.LINE_AA)
