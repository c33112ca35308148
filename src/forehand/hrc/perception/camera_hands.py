"""Hands from camera frames: a :class:`HandSource` over any hand detector, with identity kept.

The runtime's capture thread calls :meth:`CameraHandSource.process` with each frame and its
capture time; the loop calls :meth:`CameraHandSource.read` whenever it plans. Both are thread
safe, and ``read`` never waits for a frame being processed: it returns the newest finished
report captured at or before ``now``.

Per frame, a detector (:class:`HandDetector`: MediaPipe's two stages, or a stub in tests) gives
:class:`HandDetection`s: 21 landmarks in pixels, MediaPipe's handedness label and a presence
score. Each detection at or above ``min_confidence`` becomes a palm centre (the mean of the
wrist and the four finger MCPs, landmarks 0, 5, 9, 13, 17) on the plane ``palm_height`` above
the table, through the workcell's camera (intrinsics and distortion included), and is then
given to the person's left (row 0) or right (row 1) hand by the cheaper of the (at most two)
assignments under a cost of three parts:

* the label: MediaPipe's handedness assumes a mirrored (selfie) image, and mirroring turns a
  left hand into a right one whatever the viewpoint. This cell's overhead camera is an ordinary
  camera (its image is a true projection, as :class:`~forehand.hrc.cell.camera.Camera` models
  it), so a hand MediaPipe calls "Left" is the person's right hand: ``image_mirrored = False``
  (the default) swaps the labels; set it only for a camera whose driver flips the image. (On a
  render of the simulated cell, palms down seen from above, MediaPipe calls the person's left
  hand "Right" with a score of 0.99.)
* continuity: the distance to the path from where each hand was last seen to where its last
  velocity takes it (for at most ``predict_horizon`` seconds); a hand unseen for up to
  ``memory`` seconds keeps that anchor, so it keeps its identity when it reappears near where
  it left.
* the side of the body: the person stands at -y facing +y, so their left hand is at -x, left of
  ``body_x`` (the person's centre line, world x).
"""

from __future__ import annotations

import math
import threading
from collections import deque
from dataclasses import dataclass, fields
from typing import TYPE_CHECKING, Protocol

import numpy as np

from forehand.hrc.perception.hands import NUM_HANDS, HandReport

if TYPE_CHECKING:
    from forehand.hrc.cell.camera import Camera
    from forehand.hrc.cell.workcell import Workcell

PALM_LANDMARKS = (0, 5, 9, 13, 17)  # wrist, index, middle, ring and pinky MCP
LEFT, RIGHT = 0, 1


@dataclass(frozen=True)
class HandDetection:
    """One hand in one frame, as a detector sees it.

    ``landmarks`` (21, 2) pixels (MediaPipe's hand topology); ``handedness`` "Left" or "Right"
    as MediaPipe labels it, i.e. for a mirrored image, with ``handedness_score`` in [0.5, 1];
    ``presence`` in [0, 1]: the detector's confidence that this is a hand.
    """

    landmarks: np.ndarray
    handedness: str
    handedness_score: float
    presence: float

    def __post_init__(self) -> None:
        landmarks = np.asarray(self.landmarks, dtype=np.float64)
        if landmarks.shape != (21, 2):
            raise ValueError(f"HandDetection.landmarks must be (21, 2), got {landmarks.shape}")
        if self.handedness not in ("Left", "Right"):
            raise ValueError(
                f"HandDetection.handedness must be 'Left' or 'Right', got {self.handedness!r}"
            )
        for name in ("handedness_score", "presence"):
            value = float(getattr(self, name))
            if not 0.0 <= value <= 1.0:
                raise ValueError(f"HandDetection.{name} must be in [0, 1], got {value}")
            object.__setattr__(self, name, value)
        object.__setattr__(self, "landmarks", landmarks)

    @property
    def palm_centre(self) -> np.ndarray:
        """(2,) pixels: the mean of the wrist and the four finger MCPs."""
        return self.landmarks[list(PALM_LANDMARKS)].mean(axis=0)


class HandDetector(Protocol):
    """Finds hands in an (H, W, 3) uint8 RGB frame."""

    def detect(self, frame: np.ndarray) -> list[HandDetection]: ...


@dataclass(frozen=True)
class CameraHandsConfig:
    """How detections become reports (distances in metres, times in seconds)."""

    palm_height: float = 0.03  # the palm centre's height above the table top
    min_confidence: float = 0.5  # presence from which a hand is reported as seen
    image_mirrored: bool = False  # the frames are mirrored (selfie-style); see the docstring
    label_weight: float = 1.0  # cost of a certain label against the assignment
    motion_weight: float = 1.0  # cost per motion_scale away from a hand's predicted position
    motion_scale: float = 0.1
    motion_cap: float = 4.0  # a far jump costs at most this many motion_weights
    side_weight: float = 0.5  # cost of a hand well on the other side of the body
    side_scale: float = 0.15  # distance from body_x at which the side cost is full
    body_x: float = 0.0  # the person's centre line (world x)
    memory: float = 1.5  # how long a lost hand's last position anchors its identity
    predict_horizon: float = 0.1  # longest extrapolation along a hand's velocity
    history: int = 32  # finished reports kept for read(now)

    def __post_init__(self) -> None:
        for f in fields(self):
            value = getattr(self, f.name)
            if f.name == "image_mirrored":
                if not isinstance(value, bool):
                    raise ValueError(f"camera_hands.image_mirrored must be true or false, got "
                                     f"{value!r}")  # fmt: skip
                continue
            if isinstance(value, bool) or not isinstance(value, int | float):
                raise ValueError(f"camera_hands.{f.name} must be a number, got {value!r}")
            if not math.isfinite(value):
                raise ValueError(f"camera_hands.{f.name} must be finite, got {value}")
            if f.name not in ("body_x", "palm_height") and value < 0:
                raise ValueError(f"camera_hands.{f.name} must be >= 0, got {value}")
        if not 0.0 <= self.min_confidence <= 1.0:
            raise ValueError(
                f"camera_hands.min_confidence must be in [0, 1], got {self.min_confidence}"
            )
        for name in ("motion_scale", "side_scale"):
            if not getattr(self, name) > 0:
                raise ValueError(f"camera_hands.{name} must be positive, got {getattr(self, name)}")
        if not isinstance(self.history, int) or self.history < 1:
            raise ValueError(
                f"camera_hands.history must be a positive integer, got {self.history!r}"
            )


@dataclass
class _Track:
    """Where one of the person's hands was last seen."""

    position: np.ndarray  # (3,) world metres
    time: float
    velocity: np.ndarray  # (3,) m/s, zero until seen in two frames close together

    def gap(self, point: np.ndarray, time: float, horizon: float) -> float:
        """Table-plane distance from ``point`` to the path from the last position to where the
        last velocity leads by ``time`` (at most ``horizon`` on): a hand that moved on and one
        that stopped while unseen are both near it."""
        start = self.position[:2]
        step = self.velocity[:2] * min(max(time - self.time, 0.0), horizon)
        length2 = float(step @ step)
        along = 0.0 if length2 == 0 else float(np.clip((point[:2] - start) @ step / length2, 0, 1))
        return float(np.linalg.norm(point[:2] - start - along * step))


class CameraHandSource:
    """A :class:`~forehand.hrc.perception.hands.HandSource` fed with frames by a capture thread."""

    def __init__(
        self,
        detector: HandDetector,
        camera: Camera,
        config: CameraHandsConfig | None = None,
    ) -> None:
        self.detector, self.camera = detector, camera
        self.config = config or CameraHandsConfig()
        self._tracks: list[_Track | None] = [None] * NUM_HANDS
        self._reports: deque[HandReport] = deque(maxlen=self.config.history)
        self._processing = threading.Lock()  # one frame at a time through detector and tracks
        self._publishing = threading.Lock()  # short: appending / reading finished reports

    def process(self, frame: np.ndarray, capture_time: float) -> HandReport:
        """Detect hands in ``frame`` (captured at ``capture_time``), publish and return the report."""
        capture_time = float(capture_time)
        if not math.isfinite(capture_time):
            raise ValueError(f"capture_time must be finite, got {capture_time}")
        height, width = self.camera.size
        if np.shape(frame)[:2] != (height, width):
            raise ValueError(
                f"frame is {np.shape(frame)[1::-1]} (width, height) but the workcell's camera "
                f"is {width}x{height}: calibrate at this resolution or capture at that one"
            )
        with self._processing:
            newest = self._newest()
            if newest is not None and capture_time <= newest.time:
                raise ValueError(
                    f"capture_time {capture_time} is not after the last frame's {newest.time}"
                )
            detections = self.detector.detect(frame)
            report = self._report(detections, capture_time)
            with self._publishing:
                self._reports.append(report)
        return report

    def read(self, now: float) -> HandReport:
        """The newest report captured at or before ``now`` (unseen hands before any frame)."""
        with self._publishing:
            for report in reversed(self._reports):
                if report.time <= now:
                    return report
        return HandReport.unseen(now)

    def _newest(self) -> HandReport | None:
        with self._publishing:
            return self._reports[-1] if self._reports else None

    def _report(self, detections: list[HandDetection], time: float) -> HandReport:
        c = self.config
        for hand, track in enumerate(self._tracks):  # forget hands lost for too long
            if track is not None and time - track.time > c.memory:
                self._tracks[hand] = None
        seen = [d for d in detections if d.presence >= c.min_confidence]
        seen = sorted(seen, key=lambda d: -d.presence)[:NUM_HANDS]
        positions = [self._on_table(d) for d in seen]
        kept = [(d, p) for d, p in zip(seen, positions) if np.isfinite(p).all()]
        out_positions = np.full((NUM_HANDS, 3), np.nan)
        visible = np.zeros(NUM_HANDS, dtype=bool)
        confidence = np.zeros(NUM_HANDS)
        for (detection, position), hand in zip(kept, self._assign(kept, time)):
            out_positions[hand], visible[hand] = position, True
            confidence[hand] = detection.presence
            self._update(hand, position, time)
        return HandReport(time, out_positions, visible, confidence)

    def _on_table(self, detection: HandDetection) -> np.ndarray:
        return self.camera.pixel_to_plane(detection.palm_centre, self.config.palm_height)

    def _assign(self, kept: list[tuple[HandDetection, np.ndarray]], time: float) -> tuple:
        """The hands (0 left, 1 right) of the kept detections, in order: the cheapest choice."""
        if not kept:
            return ()
        cost = np.array([[self._cost(d, p, hand, time) for hand in (LEFT, RIGHT)] for d, p in kept])
        if len(kept) == 1:
            return (int(np.argmin(cost[0])),)
        straight = cost[0, LEFT] + cost[1, RIGHT]
        crossed = cost[0, RIGHT] + cost[1, LEFT]
        return (LEFT, RIGHT) if straight <= crossed else (RIGHT, LEFT)

    def _cost(
        self, detection: HandDetection, position: np.ndarray, hand: int, time: float
    ) -> float:
        c = self.config
        left = detection.handedness_score if detection.handedness == "Left" else (
            1.0 - detection.handedness_score
        )  # fmt: skip
        person_left = left if c.image_mirrored else 1.0 - left  # unmirrored: labels swap
        label = 1.0 - (person_left if hand == LEFT else 1.0 - person_left)
        track = self._tracks[hand]
        if track is None:
            motion = 1.0  # neutral: as if a motion_scale away
        else:
            gap = track.gap(position, time, c.predict_horizon)
            motion = min(gap / c.motion_scale, c.motion_cap)
        side = float(np.clip((position[0] - c.body_x) / c.side_scale, -1.0, 1.0))
        wrong_side = (1.0 + side) / 2 if hand == LEFT else (1.0 - side) / 2
        return c.label_weight * label + c.motion_weight * motion + c.side_weight * wrong_side

    def _update(self, hand: int, position: np.ndarray, time: float) -> None:
        track = self._tracks[hand]
        velocity = np.zeros(3)
        if track is not None and 0.0 < time - track.time <= self.config.predict_horizon * 2:
            velocity = (position - track.position) / (time - track.time)
        self._tracks[hand] = _Track(position.copy(), time, velocity)


def table_region(workcell: Workcell, margin: float = 0.15) -> tuple[int, int, int, int]:
    """Pixels (x0, y0, x1, y1) of the table top grown by ``margin`` metres on each side, clipped
    to the image: the part of the frame worth giving to the palm detector."""
    camera = workcell.make_camera()
    half_x, half_y = workcell.table.length / 2 + margin, workcell.table.width / 2 + margin
    xs, ys = np.linspace(-half_x, half_x, 9), np.linspace(-half_y, half_y, 9)
    grid = np.stack(np.meshgrid(xs, ys, [0.0]), axis=-1).reshape(-1, 3)
    uv = camera.project(grid)
    uv = uv[np.isfinite(uv).all(axis=1)]
    height, width = camera.size
    if uv.size == 0:
        return 0, 0, width, height
    x0, y0 = np.clip(np.floor(uv.min(axis=0)), 0, [width - 1, height - 1]).astype(int)
    x1, y1 = np.clip(np.ceil(uv.max(axis=0)), [x0 + 1, y0 + 1], [width, height]).astype(int)
    return int(x0), int(y0), int(x1), int(y1)


def mediapipe_hand_source(
    workcell: Workcell,
    config: CameraHandsConfig | None = None,
    hands: object | None = None,
) -> CameraHandSource:
    """A source over MediaPipe's models for the workcell's camera, the palm detector given the
    table region unless ``hands`` (a ``MediaPipeHandsConfig``) says otherwise."""
    from forehand.hrc.perception.mediapipe_hands import MediaPipeHands, MediaPipeHandsConfig

    if hands is None:
        region = table_region(workcell)
        hands = MediaPipeHandsConfig(
            palm_region=region, palm_tiles=tiles_for(workcell, region), tiles_per_frame=2
        )
    return CameraHandSource(MediaPipeHands(hands), workcell.make_camera(), config)


HAND_LENGTH = 0.2  # m, wrist to fingertips of an adult hand (for sizing the palm tiles)
TILE_HANDS = 4.0  # a palm tile about this many hand lengths on a side (the detector's sweet spot)


def tiles_for(
    workcell: Workcell, region: tuple[int, int, int, int], overlap: float = 0.25
) -> tuple[int, int]:
    """(columns, rows) of palm tiles over ``region`` so that each tile is at most about
    ``TILE_HANDS`` hand lengths (in pixels at the table's centre) on a side."""
    camera = workcell.make_camera()
    ends = camera.project(np.array([[0.0, 0.0, 0.03], [HAND_LENGTH, 0.0, 0.03]]))
    hand_pixels = float(np.linalg.norm(ends[1] - ends[0]))
    if not math.isfinite(hand_pixels) or hand_pixels <= 0:
        return 1, 1
    side = TILE_HANDS * hand_pixels

    def count(span: int) -> int:  # tiles of side <= `side` covering span with this overlap
        return max(1, math.ceil((span / side - 1) / (1 - overlap) + 1 - 1e-9))

    return count(region[2] - region[0]), count(region[3] - region[1])
