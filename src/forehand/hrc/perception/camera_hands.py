"""Hands from camera frames: a :class:`HandSource` over any hand detector, with identity kept.

The runtime's capture thread calls :meth:`CameraHandSource.process` with each frame and its
capture time; the loop calls :meth:`CameraHandSource.read` whenever it plans. Both are thread
safe, and ``read`` never waits for a frame being processed: it returns the newest finished
report captured at or before ``now``.

Per frame, a detector (:class:`HandDetector`: MediaPipe's two stages, or a stub in tests) gives
:class:`HandDetection`s: 21 landmarks in pixels, MediaPipe's handedness label and a presence
score. Each detection at or above ``min_confidence`` becomes a palm centre (midway between the
wrist, landmark 0, and the mean of the four finger knuckles, 5, 9, 13, 17) put at its height
by :func:`locate_hand` (:mod:`~forehand.hrc.perception.hand_height`: the knuckle span in the
image against the person's own, learned over the session; never below ``palm_height``, a
resting palm's centre), through the workcell's camera (intrinsics and distortion included),
with a bound on its error that the report carries to the safety supervisor. With
``estimate_height = false`` every palm is on the plane ``palm_height`` above the table, as
before (a hand lifted 15 cm then lands 4-8 cm off on the table).

Which of the person's hands a palm is (row 0 their left, row 1 their right) is decided from
evidence gathered over time, not from one frame, in two separate steps:

* association, by continuity alone: of two palms nearer than ``min_hand_separation`` only the
  more confident is kept (the detector found one hand twice); each palm goes to the track (at
  most two) whose predicted path (where it was last seen, on along its last velocity for at
  most ``predict_horizon`` seconds) it is nearest, within ``gate`` metres; a palm beyond the
  gate of every track starts a new one, replacing the track that has been lost longest if two
  are kept already. A track unseen for more than ``memory`` seconds is dropped; until then it is
  remembered where it was lost, so a hand reappearing near there is the same track.
* identity, from evidence: every track keeps an exponentially smoothed score (time constant
  ``evidence_time``) of being the person's left hand, fed each frame it is seen with

  - the label: MediaPipe's handedness assumes a mirrored (selfie) image, and mirroring turns a
    left hand into a right one whatever the viewpoint. This cell's overhead camera is an
    ordinary camera (its image is a true projection, as
    :class:`~forehand.hrc.cell.camera.Camera` models it), so a hand MediaPipe calls "Left" is
    the person's right hand: ``image_mirrored = False`` (the default) swaps the labels; set it
    only for a camera whose driver flips the image. (On a render of the simulated cell, palms
    down seen from above, MediaPipe calls the person's left hand "Right" with a score of 0.99;
    at 320x240 the labels are noisy, both hands often "Right" at 0.6 to 0.9.) A certain label
    counts ``label_weight``, an even one nothing;
  - the side of the body: the person stands at -y facing +y, so their left hand is at -x, left
    of ``body_x`` (their centre line, world x); a hand ``side_scale`` or more to one side
    counts ``side_weight``.

  The rows follow the evidence with hysteresis. A new track beside a kept one takes the other
  row; a lone new one the side its first evidence says. Two tracks seen together swap rows
  only when the one in the right-hand row has more than ``switch_margin`` more left-evidence
  than the other. A track seen alone changes row only when its evidence is beyond half that
  margin (as if compared with its mirror image); a remembered lost track keeps its row, unless
  the hand in view so clearly has that identity: then the lost track was this hand, seen
  again beyond its gate, and is dropped. With ``switch_margin`` above twice ``side_weight``
  the side of the body alone never changes an identity once given (a hand reaching across the
  centre line stays itself), while labels that agree for a fraction of a second undo a wrong
  assignment: one frame's label can never lock an identity in. That holds whatever the time
  between frames: a frame counts ``1 - exp(-interval / evidence_time)`` of the smoothed
  evidence, but never more than ``frame_weight`` (default 0.2: at 30 fps a frame counts 0.125,
  from 20 fps down and after a stall 0.2), which keeps one frame's evidence (at most
  ``label_weight + side_weight``) from taking a lone track that agrees with its row past half
  the margin, or a pair past the margin (:class:`CameraHandsConfig` refuses settings where it
  could). Before, frame intervals were capped at 0.2 s instead, so the first frame after a
  stall counted 0.55: one certain wrong label took a lone hand's evidence from +0.42 to -0.34,
  flipped it and deleted the other hand's remembered track.

On renders of the simulated cell (``benchmarks/live.py``, 3 episodes of 20 s) this gives 1.0 %
of the reports to the wrong hand at 320x240 and 0.3 % at 640x480, where a per-frame cheapest
assignment (label + motion + side) gave 49.5 % and 11.5 %: at 320x240 MediaPipe's labels are
too noisy to trust in any one frame, and a wrong early choice stayed locked in by continuity.
(On three other episodes, seeds 3 to 5: 2.5 % and 0.8 %, against 3.0 % and 24.2 %; what is
left is mostly a hand MediaPipe labels wrongly for seconds on end near the centre line.)
"""

from __future__ import annotations

import itertools
import math
import threading
from collections import deque
from dataclasses import dataclass, fields
from typing import TYPE_CHECKING, Protocol

import numpy as np

from forehand.hrc.perception.hand_height import (
    HandLocation,
    SpanLearner,
    locate,
    measured_span,
    resting_span,
)
from forehand.hrc.perception.hands import NUM_HANDS, HandReport

if TYPE_CHECKING:
    from forehand.hrc.cell.camera import Camera
    from forehand.hrc.cell.workcell import Workcell

WRIST = 0
KNUCKLES = (5, 9, 13, 17)  # index, middle, ring and pinky MCP
LEFT, RIGHT = 0, 1


@dataclass(frozen=True)
class HandDetection:
    """One hand in one frame, as a detector sees it.

    ``landmarks`` (21, 2) pixels (MediaPipe's hand topology); ``handedness`` "Left" or "Right"
    as MediaPipe labels it, i.e. for a mirrored image, with ``handedness_score`` in [0.5, 1];
    ``presence`` in [0, 1]: the detector's confidence that this is a hand.
    ``crop_landmarks`` (K, 21, 2) pixels, or None: where the detector looked at the hand in K
    crops (``MediaPipeHandsConfig.landmark_crops``), each crop's landmarks (``landmarks`` is
    then their median): the hand's size is measured in each, and their spread says how well.
    """

    landmarks: np.ndarray
    handedness: str
    handedness_score: float
    presence: float
    crop_landmarks: np.ndarray | None = None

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
        if self.crop_landmarks is not None:
            crops = np.asarray(self.crop_landmarks, dtype=np.float64)
            if crops.ndim != 3 or crops.shape[1:] != (21, 2) or len(crops) < 1:
                raise ValueError(
                    f"HandDetection.crop_landmarks must be (K, 21, 2), got {crops.shape}"
                )
            object.__setattr__(self, "crop_landmarks", crops)

    @property
    def palm_centre(self) -> np.ndarray:
        """(2,) pixels: midway between the wrist and the mean of the four finger knuckles (the
        palm's middle; the mean of all five, used before, lies 2.6 cm towards the fingers on
        the simulated hand)."""
        return (self.landmarks[WRIST] + self.landmarks[list(KNUCKLES)].mean(axis=0)) / 2


class HandDetector(Protocol):
    """Finds hands in an (H, W, 3) uint8 RGB frame."""

    def detect(self, frame: np.ndarray) -> list[HandDetection]: ...


@dataclass(frozen=True)
class CameraHandsConfig:
    """How detections become reports (distances in metres, times in seconds)."""

    palm_height: float = 0.03  # a resting palm centre's height above the table: the floor
    estimate_height: bool = True  # palms at their height (hand_height); false: all on the floor
    knuckle_span: float = 0.06  # index to pinky knuckle (m): the prior for a person's hand
    prior_span_error: float = 0.12  # its relative error (1 sigma) until the span is learned
    learned_span_error: float = 0.02  # ... once learned over the session
    span_noise: float = 0.045  # one crop's relative error of the span (renders: the bound covers)
    crops_span_noise: float = 0.025  # ... the median over several crops (plus their spread)
    lateral_uncertainty: float = 0.03  # bound on the palm's error across its ray (m)
    max_height: float = 0.6  # highest a palm is put above the table (m)
    span_samples: int = 60  # resting spans seen before the learned span replaces the prior
    min_confidence: float = 0.5  # presence from which a hand is reported as seen
    image_mirrored: bool = False  # the frames are mirrored (selfie-style); see the docstring
    label_weight: float = 1.0  # evidence of a certain label (an even one: none)
    side_weight: float = 0.2  # evidence of a hand well on one side of the body
    side_scale: float = 0.15  # distance from body_x at which the side evidence is full
    body_x: float = 0.0  # the person's centre line (world x)
    evidence_time: float = 0.25  # time constant of a track's smoothed left-hand evidence
    frame_weight: float = 0.2  # the most one frame counts in it, whatever the interval
    switch_margin: float = 0.5  # more left-evidence the right-hand row needs to take the left
    min_hand_separation: float = 0.06  # palms nearer than this are one hand found twice
    gate: float = 0.25  # farthest a palm may be from a track's predicted path to continue it
    memory: float = 1.5  # how long a lost hand's track is kept (and keeps its row)
    predict_horizon: float = 0.1  # longest extrapolation along a hand's velocity
    history: int = 32  # finished reports kept for read(now)

    def __post_init__(self) -> None:
        for f in fields(self):
            value = getattr(self, f.name)
            if f.name in ("image_mirrored", "estimate_height"):
                if not isinstance(value, bool):
                    raise ValueError(f"camera_hands.{f.name} must be true or false, got "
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
        for name in ("side_scale", "evidence_time", "gate", "knuckle_span", "frame_weight"):
            if not getattr(self, name) > 0:
                raise ValueError(f"camera_hands.{name} must be positive, got {getattr(self, name)}")
        for name in ("history", "span_samples"):
            value = getattr(self, name)
            if not isinstance(value, int) or value < 1:
                raise ValueError(f"camera_hands.{name} must be a positive integer, got {value!r}")
        if not self.max_height > self.palm_height:
            raise ValueError(
                f"camera_hands.max_height ({self.max_height}) must be above palm_height "
                f"({self.palm_height})"
            )
        # One frame moves a track's evidence by at most frame_weight * (label + side weight):
        # at most half the switch margin, it cannot flip a lone track its evidence agreed with,
        # nor swap a pair (module docstring).
        strongest = self.frame_weight * (self.label_weight + self.side_weight)
        if self.frame_weight > 1 or strongest > self.switch_margin / 2 + 1e-12:
            raise ValueError(
                f"camera_hands.frame_weight ({self.frame_weight}) times label_weight + "
                f"side_weight ({self.label_weight + self.side_weight}) must be at most half "
                f"switch_margin ({self.switch_margin}), and frame_weight at most 1: one frame's "
                f"label could flip an identity"
            )


@dataclass(eq=False)  # tracks are compared by identity
class _Track:
    """One hand followed by continuity: where it was last seen, and which hand it seems to be."""

    position: np.ndarray  # (3,) world metres
    time: float
    velocity: np.ndarray  # (3,) m/s, zero until seen in two frames close together
    evidence: float = 0.0  # smoothed evidence of being the person's left hand (< 0: right)
    row: int | None = None  # LEFT or RIGHT once given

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
        self._tracks: list[_Track] = []  # at most NUM_HANDS
        self._last_frame: float | None = None  # capture time of the last frame processed
        self._reports: deque[HandReport] = deque(maxlen=self.config.history)
        self.span = span_learner(self.config)  # the person's knuckle span, learned as we go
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
        self._tracks = [t for t in self._tracks if time - t.time <= c.memory]  # lost too long
        seen = [d for d in detections if d.presence >= c.min_confidence]
        if c.estimate_height:  # learn from every hand seen, then put each at its height
            for detection in seen:
                table_span, _ = measured_span(detection.landmarks, self.camera,
                                              detection.crop_landmarks)  # fmt: skip
                self.span.add(resting_span(table_span, self.camera, c.palm_height))
        kept: list[tuple[HandDetection, np.ndarray]] = []
        bounds: list[tuple[float, float]] = []
        for detection in sorted(seen, key=lambda d: -d.presence):  # most confident first
            where = locate_hand(detection, self.camera, c, self.span.span, self.span.error)
            position = where.position_m
            near = [np.linalg.norm(position[:2] - p[:2]) for _, p in kept]
            # a palm nearer than min_hand_separation to a kept one is that hand found twice
            if len(kept) < NUM_HANDS and np.isfinite(position).all():
                if all(distance >= c.min_hand_separation for distance in near):
                    kept.append((detection, position))
                    bounds.append((where.uncertainty_m, where.height_uncertainty_m))
        # A gap in the stream (or the first frame, which has no interval) is no more evidence
        # than one frame: the weight is bounded (module docstring).
        interval = math.inf if self._last_frame is None else time - self._last_frame
        self._last_frame = time
        weight = min(1.0 - math.exp(-interval / c.evidence_time), c.frame_weight)
        tracks = self._associate([p for _, p in kept], time)
        for (detection, position), track in zip(kept, tracks):
            track.evidence += weight * (self._left_evidence(detection, position) - track.evidence)
        self._give_rows(tracks)
        out_positions = np.full((NUM_HANDS, 3), np.nan)
        visible = np.zeros(NUM_HANDS, dtype=bool)
        confidence = np.zeros(NUM_HANDS)
        uncertainty, height_uncertainty = np.full(NUM_HANDS, np.nan), np.full(NUM_HANDS, np.nan)
        for (detection, position), track, bound in zip(kept, tracks, bounds):
            out_positions[track.row], visible[track.row] = position, True
            confidence[track.row] = detection.presence
            uncertainty[track.row], height_uncertainty[track.row] = bound
        if not c.estimate_height:  # the fixed plane: no stated bound, the supervisor's own
            return HandReport(time, out_positions, visible, confidence)
        return HandReport(time, out_positions, visible, confidence, uncertainty,
                          height_uncertainty)  # fmt: skip

    def _associate(self, positions: list[np.ndarray], time: float) -> list[_Track]:
        """The track of each palm, in order, by continuity alone: the most palms continuing a
        track within the gate, nearest in sum; the others start new tracks. Tracks are moved
        to the palms (positions, velocities)."""
        c = self.config
        gaps = [[t.gap(p, time, c.predict_horizon) for t in self._tracks] for p in positions]

        def cost(choice: tuple[int | None, ...]) -> tuple[int, float]:  # fewest new, nearest
            continued = [(i, k) for i, k in enumerate(choice) if k is not None]
            return -len(continued), sum(gaps[i][k] for i, k in continued)

        options = [None, *range(len(self._tracks))]  # a track's index, or None: a new one
        choices = [
            choice
            for choice in itertools.product(options, repeat=len(positions))
            if all(k is None or gaps[i][k] <= c.gate for i, k in enumerate(choice))
            and len({k for k in choice if k is not None}) == sum(k is not None for k in choice)
        ]  # each palm continues one track within the gate (no track twice) or starts one
        choice = [None if k is None else self._tracks[k] for k in min(choices, key=cost)]
        spare = sorted((t for t in self._tracks if t not in choice), key=lambda t: t.time)
        tracks: list[_Track] = []
        for position, track in zip(positions, choice):
            if track is not None:
                velocity = np.zeros(3)
                if 0.0 < time - track.time <= c.predict_horizon * 2:
                    velocity = (position - track.position) / (time - track.time)
                track.position, track.time, track.velocity = position.copy(), time, velocity
            else:
                track = _Track(position.copy(), time, np.zeros(3))
                if len(self._tracks) >= NUM_HANDS:  # make room: forget the longest lost
                    self._tracks.remove(spare.pop(0))
                self._tracks.append(track)
            tracks.append(track)
        return tracks

    def _give_rows(self, tracks_seen: list[_Track]) -> None:
        """Rows from the tracks' evidence, with hysteresis (see the module's docstring)."""
        margin = self.config.switch_margin
        new = [t for t in self._tracks if t.row is None]
        held = [t for t in self._tracks if t.row is not None]
        if len(new) == 2:
            first_left = new[0].evidence >= new[1].evidence
            new[0].row, new[1].row = (LEFT, RIGHT) if first_left else (RIGHT, LEFT)
        elif new and held:
            new[0].row = 1 - held[0].row
        elif new:
            new[0].row = LEFT if new[0].evidence >= 0 else RIGHT
        if len(tracks_seen) == 2:
            left, right = sorted(tracks_seen, key=lambda t: t.row)
            if right.evidence - left.evidence > margin:
                left.row, right.row = RIGHT, LEFT
        elif len(tracks_seen) == 1:
            track = tracks_seen[0]
            if (track.row == LEFT and track.evidence < -margin / 2) or (
                track.row == RIGHT and track.evidence > margin / 2
            ):  # the one hand in view is clearly the other one: a lost track there was it
                track.row = 1 - track.row
                self._tracks = [t for t in self._tracks if t is track or t.row != track.row]

    def _left_evidence(self, detection: HandDetection, position: np.ndarray) -> float:
        """This frame's evidence that the palm is the person's left hand: its label and its
        side of the body (both in [-1, 1] times their weights; < 0 says right)."""
        c = self.config
        left = detection.handedness_score if detection.handedness == "Left" else (
            1.0 - detection.handedness_score
        )  # fmt: skip
        person_left = left if c.image_mirrored else 1.0 - left  # unmirrored: labels swap
        side = float(np.clip((position[0] - c.body_x) / c.side_scale, -1.0, 1.0))
        return c.label_weight * (2 * person_left - 1) - c.side_weight * side


def locate_hand(
    detection: HandDetection,
    camera: Camera,
    config: CameraHandsConfig | None = None,
    knuckle_span: float | None = None,
    span_error: float | None = None,
) -> HandLocation:
    """Where a detected hand's palm is: its 3D position (world metres), height above the table
    and the bounds on their errors (:mod:`~forehand.hrc.perception.hand_height`), for a person
    whose knuckle span is ``knuckle_span`` (m; None: ``config.knuckle_span``, an adult's) known
    to ``span_error`` (relative, one sigma; None: the config's prior or learned error, as
    ``knuckle_span`` is given or not). ``camera`` is the workcell's (calibrated, distorted).
    With ``config.estimate_height`` false: on the plane ``palm_height``, height bound 0."""
    c = config or CameraHandsConfig()
    palm = detection.palm_centre
    if not c.estimate_height:
        position = camera.pixel_to_plane(palm, c.palm_height)
        return HandLocation(position, c.palm_height, 0.0, c.lateral_uncertainty)
    if span_error is None:
        span_error = c.prior_span_error if knuckle_span is None else c.learned_span_error
    span = c.knuckle_span if knuckle_span is None else float(knuckle_span)
    crops = detection.crop_landmarks
    table_span, spread = measured_span(detection.landmarks, camera, crops)
    several = crops is not None and len(crops) > 1
    return locate(
        palm, table_span, camera, span, span_error,
        floor=c.palm_height, ceiling=c.max_height,
        span_noise=c.crops_span_noise if several else c.span_noise,
        lateral_uncertainty=c.lateral_uncertainty, spread=spread,
    )  # fmt: skip


def span_learner(config: CameraHandsConfig) -> SpanLearner:
    """A session's learner of the person's knuckle span, with the config's prior."""
    return SpanLearner(config.knuckle_span, config.prior_span_error, config.learned_span_error,
                       min_samples=config.span_samples)  # fmt: skip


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
