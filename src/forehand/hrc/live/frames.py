"""Where camera frames come from: a camera, a stream, a video file or a recorded session.

:func:`open_frames` turns what a user types after ``--camera`` into a :class:`FrameSource`:

* ``0``, ``/dev/video2``, ``rtsp://...``, ``http://...``: a live camera through OpenCV's
  ``VideoCapture`` (its frames stamped when they are read);
* ``file.mp4`` (any container PyAV reads): a video file, decoded with PyAV;
* ``session.mcap``: the camera channel of a session ``forehand run --record`` wrote.

A file or recording can play in real time (its frames released at their own times on the
wall clock, as a camera delivers them) or as fast as it decodes (``realtime=False``, for
replays and tests; the loop then runs on the frames' own times). Every frame carries its index
and its time in seconds from the first frame (media time); the capture stamps it on the
session's clock (:mod:`forehand.hrc.live.capture`).
"""

from __future__ import annotations

import math
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Protocol

import numpy as np

__all__ = ["Frame", "FrameSource", "open_frames", "CameraOpenError"]


class CameraOpenError(ValueError):
    """A camera, stream, file or recording that cannot be opened or read."""


@dataclass(frozen=True, eq=False)
class Frame:
    """One image: ``index`` from 0, ``time`` s (media time of a file; the capture stamp, on the
    session clock, once captured), ``image`` (H, W, 3) uint8 RGB."""

    index: int
    time: float
    image: np.ndarray


class FrameSource(Protocol):
    """A stream of frames. ``fps``: nominal rate; ``live``: a camera (no media time of its
    own); ``read()``: the next frame, None at the end of a file."""

    name: str
    fps: float
    live: bool

    def read(self) -> Frame | None: ...

    def close(self) -> None: ...


def open_frames(spec: str, fps: float | None = None) -> FrameSource:
    """The :class:`FrameSource` of ``spec`` (module docstring); ``fps`` overrides a camera's
    nominal rate. Raises :class:`CameraOpenError` naming ``spec`` and why."""
    spec = str(spec).strip()
    if not spec:
        raise CameraOpenError("--camera is empty: give 0, /dev/videoN, rtsp://..., file.mp4 or "
                              "session.mcap")  # fmt: skip
    if spec.isdigit() or spec.startswith("/dev/video") or "://" in spec:
        return OpenCVCamera(spec, fps)
    path = Path(spec)
    if not path.exists():
        raise CameraOpenError(f"{spec}: no such file (and not a camera index, /dev/videoN or URL)")
    if path.suffix.lower() == ".mcap":
        return RecordedFrames(path)
    return VideoFile(path)


class OpenCVCamera:
    """A live camera or network stream through ``cv2.VideoCapture``."""

    live = True

    def __init__(self, spec: str, fps: float | None = None) -> None:
        try:
            import cv2
        except ImportError as error:
            raise ImportError("a live camera needs OpenCV: pip install -e '.[cell]'") from error
        self.name = spec
        self._cv2 = cv2
        self._capture = cv2.VideoCapture(int(spec) if spec.isdigit() else spec)
        if not self._capture.isOpened():
            raise CameraOpenError(f"camera {spec!r} cannot be opened (is it connected, is the "
                                  "index or URL right, is it used by another program?)")  # fmt: skip
        reported = float(self._capture.get(cv2.CAP_PROP_FPS) or 0.0)
        self.fps = float(fps) if fps else (reported if 1.0 <= reported <= 240.0 else 30.0)
        self._index = 0
        first = self.read()
        if first is None:
            self.close()
            raise CameraOpenError(f"camera {spec!r} opened but delivers no frames")
        self._first: Frame | None = first

    def read(self) -> Frame | None:
        if getattr(self, "_first", None) is not None:
            frame, self._first = self._first, None
            return frame
        ok, bgr = self._capture.read()
        if not ok or bgr is None:
            return None
        frame = Frame(self._index, self._index / self.fps, bgr[..., ::-1].copy())
        self._index += 1
        return frame

    def close(self) -> None:
        self._capture.release()


class VideoFile:
    """A video file decoded with PyAV, frame by frame."""

    live = False

    def __init__(self, path: str | Path) -> None:
        import av

        self.name = str(path)
        try:
            self._container = av.open(str(path))
            stream = self._container.streams.video[0]
        except (av.error.FFmpegError, IndexError, OSError) as error:
            raise CameraOpenError(f"{path}: not a readable video ({error})") from None
        rate = stream.average_rate or stream.guessed_rate
        self.fps = float(rate) if rate else 30.0
        if not math.isfinite(self.fps) or self.fps <= 0:
            self.fps = 30.0
        self._frames: Iterator = self._container.decode(stream)
        self._index = 0

    def read(self) -> Frame | None:
        import av

        try:
            decoded = next(self._frames)
        except StopIteration:
            return None
        except av.error.FFmpegError as error:
            raise CameraOpenError(f"{self.name}: frame {self._index} cannot be decoded "
                                  f"({error})") from None  # fmt: skip
        frame = Frame(self._index, self._index / self.fps, decoded.to_ndarray(format="rgb24"))
        self._index += 1
        return frame

    def close(self) -> None:
        self._container.close()


class RecordedFrames:
    """The camera channel of a recorded session, at the times it was recorded."""

    live = False

    def __init__(self, path: str | Path) -> None:
        from forehand.hrc.recording.reader import SessionReader

        self.name = str(path)
        self.reader = SessionReader(path)
        self.reader.require("/camera/image")
        self._frames = iter(self.reader.frames())
        # the rate the session ran at (its loop period, exactly), else the frames' median rate
        nominal = self.reader.metadata.get("fps", "")
        try:
            self.fps = float(nominal)
        except ValueError:
            from forehand.hrc.recording.render import recording_fps

            self.fps = recording_fps(self.reader.frame_times())
        if not (math.isfinite(self.fps) and self.fps > 0):
            raise CameraOpenError(f"{path}: recorded fps {nominal!r} is not a positive number")
        self._index = 0
        self._t0: float | None = None

    def read(self) -> Frame | None:
        try:
            t, image = next(self._frames)
        except StopIteration:
            return None
        if self._t0 is None:
            self._t0 = t
        frame = Frame(self._index, t - self._t0, image)
        self._index += 1
        return frame

    def close(self) -> None:
        self.reader.close()
