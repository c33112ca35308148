"""MediaPipe Hands, two stages on LiteRT: palm detection, then landmarks, tracked between frames.

As MediaPipe's ``hand_landmark_tracking_cpu`` graph does it: while as many hands as wanted
(``max_hands``) are tracked, a frame goes only to the landmark model, each hand's crop built from
its landmarks in the previous frame; otherwise the palm detector runs too, its best
``max_hands`` palms become crops, and a palm crop overlapping a tracked one (IoU > 0.5) is
dropped in favour of the tracked one. A hand whose presence score falls below
``min_tracking_confidence`` is not reported and stops being tracked, so the next frame looks
for palms again.

An overhead camera sees small hands; ``palm_region`` (frame pixels x0, y0, x1, y1, e.g. the
table from :func:`forehand.hrc.perception.camera_hands.table_region`) gives the palm detector
only that part of the frame, so the 192 x 192 input spends its pixels on the table. The landmark
crops are always taken from the full-resolution frame.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from forehand.hrc.perception.camera_hands import HandDetection
from forehand.hrc.perception.hand_landmarks import (
    HandLandmarker,
    HandRoi,
    Landmarks,
    roi_from_landmarks,
    roi_from_palm,
)
from forehand.hrc.perception.palm_detector import PalmDetection, PalmDetector

ASSOCIATION_IOU = 0.5  # AssociationNormRectCalculator's min_similarity_threshold


@dataclass(frozen=True)
class MediaPipeHandsConfig:
    """The two-stage tracker's settings (MediaPipe Hands' own defaults)."""

    max_hands: int = 2
    min_detection_confidence: float = 0.5  # palm score to start a hand
    min_tracking_confidence: float = 0.5  # presence score to report and keep tracking a hand
    palm_region: tuple[int, int, int, int] | None = None  # x0, y0, x1, y1 frame pixels
    models: str | None = None  # models folder (default: forehand models install's)
    num_threads: int = 2

    def __post_init__(self) -> None:
        if not isinstance(self.max_hands, int) or self.max_hands < 1:
            raise ValueError(f"hands.max_hands must be a positive integer, got {self.max_hands!r}")
        for name in ("min_detection_confidence", "min_tracking_confidence"):
            value = getattr(self, name)
            if not (isinstance(value, int | float) and 0.0 <= value <= 1.0):
                raise ValueError(f"hands.{name} must be in [0, 1], got {value!r}")
        if not isinstance(self.num_threads, int) or self.num_threads < 1:
            raise ValueError(
                f"hands.num_threads must be a positive integer, got {self.num_threads!r}"
            )
        if self.palm_region is not None:
            region = tuple(int(v) for v in self.palm_region)
            if len(region) != 4 or not (0 <= region[0] < region[2] and 0 <= region[1] < region[3]):
                raise ValueError(
                    f"hands.palm_region must be x0, y0, x1, y1 with 0 <= x0 < x1 and "
                    f"0 <= y0 < y1, got {self.palm_region!r}"
                )
            object.__setattr__(self, "palm_region", region)


@dataclass
class StageTimes:
    """Milliseconds the last frame spent in each stage (palm: 0 when skipped)."""

    palm_ms: float = 0.0
    landmarks_ms: float = 0.0
    hands: int = 0


class MediaPipeHands:
    """A :class:`~forehand.hrc.perception.camera_hands.HandDetector` on MediaPipe's models.

    Not thread safe by itself (it keeps the tracked crops); ``CameraHandSource`` calls it under
    its lock.
    """

    def __init__(
        self,
        config: MediaPipeHandsConfig | None = None,
        palms: PalmDetector | None = None,
        landmarker: HandLandmarker | None = None,
    ) -> None:
        """``palms`` / ``landmarker``: stages to use instead of loading the installed models."""
        from forehand.hrc.perception.hand_models import HAND_LANDMARK, PALM_DETECTION, model_path

        self.config = config or MediaPipeHandsConfig()
        c = self.config
        if palms is None:
            palms = PalmDetector(
                model_path(PALM_DETECTION, c.models), c.min_detection_confidence,
                num_threads=c.num_threads,
            )  # fmt: skip
        if landmarker is None:
            landmarker = HandLandmarker(model_path(HAND_LANDMARK, c.models), c.num_threads)
        self.palms, self.landmarker = palms, landmarker
        self.tracked: list[HandRoi] = []
        self.times = StageTimes()
        self.last_palms: list[PalmDetection] = []  # for drawing and debugging

    def reset(self) -> None:
        """Forget the tracked hands (a new video): the next frame runs palm detection."""
        self.tracked = []

    def detect(self, frame: np.ndarray) -> list[HandDetection]:
        frame = _rgb_uint8(frame)
        rois = list(self.tracked)
        start = time.perf_counter()
        self.last_palms = []
        ran_palms = len(rois) < self.config.max_hands
        if ran_palms:
            self.last_palms = self._detect_palms(frame)[: self.config.max_hands]
            rois = associate([roi_from_palm(p) for p in self.last_palms], rois)
        middle = time.perf_counter()
        found = [self.landmarker.run(frame, roi) for roi in rois]
        found = [f for f in found if f.presence >= self.config.min_tracking_confidence]
        found = sorted(found, key=lambda f: -f.presence)[: self.config.max_hands]
        self.tracked = [roi_from_landmarks(f.points) for f in found]
        end = time.perf_counter()
        palm_ms = (middle - start) * 1e3 if ran_palms else 0.0
        self.times = StageTimes(palm_ms, (end - middle) * 1e3, len(found))
        return [as_detection(f) for f in found]

    def _detect_palms(self, frame: np.ndarray) -> list[PalmDetection]:
        region = self.config.palm_region
        if region is None:
            return self.palms.detect(frame)
        x0, y0 = region[0], region[1]
        x1, y1 = min(region[2], frame.shape[1]), min(region[3], frame.shape[0])
        if x1 <= x0 or y1 <= y0:
            raise ValueError(
                f"hands.palm_region {region} lies outside the {frame.shape[1]}x"
                f"{frame.shape[0]} frame"
            )
        shift = np.array([x0, y0], dtype=np.float64)
        return [
            PalmDetection(p.score, p.box + np.tile(shift, 2), p.keypoints + shift)
            for p in self.palms.detect(frame[y0:y1, x0:x1])
        ]


def associate(from_palms: list[HandRoi], tracked: list[HandRoi]) -> list[HandRoi]:
    """Crops to run the landmark model on: later ones replace earlier ones they overlap, so a
    tracked hand wins over a palm detection of the same hand (MediaPipe's association)."""
    kept: list[HandRoi] = []
    for roi in [*from_palms, *tracked]:
        kept = [k for k in kept if k.iou(roi) <= ASSOCIATION_IOU]
        kept.append(roi)
    return kept


def as_detection(found: Landmarks) -> HandDetection:
    left = found.left_score
    label, score = ("Left", left) if left >= 0.5 else ("Right", 1.0 - left)
    return HandDetection(found.points[:, :2].copy(), label, score, found.presence)


def _rgb_uint8(frame: np.ndarray) -> np.ndarray:
    frame = np.asarray(frame)
    if frame.ndim != 3 or frame.shape[2] != 3 or frame.dtype != np.uint8:
        raise ValueError(
            f"hand detection needs an (H, W, 3) uint8 RGB frame, got {frame.shape} {frame.dtype}"
        )
    return np.ascontiguousarray(frame)
