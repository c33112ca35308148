"""Hands in one still image: every palm the detector finds gets the landmark model, duplicates go.

:class:`~forehand.hrc.perception.mediapipe_hands.MediaPipeHands` follows hands through a video:
it looks for palms only while fewer than ``max_hands`` are tracked and keeps the best few. A still
image (``forehand hands detect``: the first thing to run on a frame from one's own camera) has
no previous frame, and may show more hands than a cell's two, so here:

* the palm detector sees the whole image (MediaPipe's single 192 x 192 view) and, with
  ``palm_tiles`` (columns, rows), also overlapping tiles of it, each its own input: a hand under
  about a tenth of a view's side is missed in the whole image and found in a tile (the people in
  front of the bus in ultralytics' ``bus.jpg``, hands about 30 pixels in 810 x 1080: none found
  whole, all three with 3 x 3 tiles; over the 36 tilings from 1 x 1 to 6 x 6, 12 find all
  three, the others fewer: a 30-pixel hand's palm score is near the 0.5 threshold in many
  tiles). A large hand close to the camera is whole only in the
  whole-image view, so tiles add to it, never replace it;
* every distinct palm (boxes overlapping by IoU <= 0.3, the detector's own suppression) gets
  the landmark model on its crop, and a hand counts when its presence score reaches
  ``min_presence``: the landmark model rejects the detector's false palms (with 3 x 3 tiles
  the palms it finds on the crowd, a coat and the pavement of the two photographs get a
  presence under 0.01; over all 36 tilings from 1 x 1 to 6 x 6 neither photograph gives a
  false hand);
* each hand is then refined ``refine_passes`` times as the video tracker would on the next
  frames of a still scene: the crop rebuilt from its own landmarks, the landmark model run
  again (it must stay present). Two palms on one hand (Zidane's pointing hand gives two with
  some tilings: the hand and its fist) first give two different answers, the second a fist
  with the wrist misplaced by 50 pixels and the other label; two passes mostly bring both onto
  the same landmarks, but not always (with 3 x 5 tiles the fist's answer stays a fist inside
  the pointing hand's box). So of two hands whose landmark boxes share more than
  ``DUPLICATE_OVERLAP`` of the smaller one, the more present is kept. (Two real hands that
  overlap that much, one holding the other, are reported as one.)
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from forehand.hrc.perception.camera_hands import HandDetection
from forehand.hrc.perception.hand_landmarks import (
    HandLandmarker,
    roi_from_landmarks,
    roi_from_palm,
)
from forehand.hrc.perception.mediapipe_hands import (
    MediaPipeHandsConfig,
    as_detection,
    distinct_palms,
    palm_tiles,
)
from forehand.hrc.perception.palm_detector import PalmDetection, PalmDetector

DUPLICATE_OVERLAP = 0.5  # landmark boxes sharing more of the smaller: one hand found twice


@dataclass(frozen=True)
class ImageHandsConfig:
    """How a still image is searched (the detector's thresholds are MediaPipe's defaults)."""

    palm_tiles: tuple[int, int] = (1, 1)  # columns, rows of tiles searched besides the whole
    tile_overlap: float = 0.25  # of a tile's side, shared with its neighbour
    max_hands: int = 10  # most hands reported, the most present first
    min_palm_score: float = 0.5  # palm detector score for a palm to get the landmark model
    min_presence: float = 0.5  # landmark model presence for a hand to count
    refine_passes: int = 2  # landmark runs on the crop from the previous run's landmarks
    models: str | None = None  # models folder (default: forehand models install's)
    num_threads: int = 2

    def __post_init__(self) -> None:
        tiles = tuple(self.palm_tiles)
        if len(tiles) != 2 or not all(isinstance(n, int) and n >= 1 for n in tiles):
            raise ValueError(
                f"palm_tiles must be two positive integers (columns, rows), got {tiles!r}"
            )
        object.__setattr__(self, "palm_tiles", tiles)
        if not isinstance(self.max_hands, int) or self.max_hands < 1:
            raise ValueError(f"max_hands must be a positive integer, got {self.max_hands!r}")
        for name in ("min_palm_score", "min_presence"):
            value = getattr(self, name)
            if not (isinstance(value, int | float) and 0.0 <= value <= 1.0):
                raise ValueError(f"{name} must be in [0, 1], got {value!r}")
        if not isinstance(self.refine_passes, int) or self.refine_passes < 0:
            raise ValueError(f"refine_passes must be an integer >= 0, got {self.refine_passes!r}")
        if not 0.0 <= self.tile_overlap < 1.0:
            raise ValueError(f"tile_overlap must be in [0, 1), got {self.tile_overlap!r}")


@dataclass(frozen=True)
class ImageHand:
    """One hand found in an image: the palm that led to it and the landmark model's answer."""

    palm: PalmDetection  # frame pixels: score, box (x_min, y_min, x_max, y_max), 7 keypoints
    hand: HandDetection  # 21 landmarks (pixels), MediaPipe's handedness label, presence


class ImageHands:
    """``find(image)`` -> the hands in an (H, W, 3) uint8 RGB image, the most present first."""

    def __init__(
        self,
        config: ImageHandsConfig | None = None,
        palms: PalmDetector | None = None,
        landmarker: HandLandmarker | None = None,
    ) -> None:
        """``palms`` / ``landmarker``: stages to use instead of loading the installed models."""
        from forehand.hrc.perception.hand_models import HAND_LANDMARK, PALM_DETECTION, model_path

        self.config = c = config or ImageHandsConfig()
        if palms is None:
            palms = PalmDetector(
                model_path(PALM_DETECTION, c.models), c.min_palm_score, num_threads=c.num_threads
            )
        if landmarker is None:
            landmarker = HandLandmarker(model_path(HAND_LANDMARK, c.models), c.num_threads)
        self.palms, self.landmarker = palms, landmarker

    def find(self, image: np.ndarray) -> list[ImageHand]:
        image = np.asarray(image)
        if image.ndim != 3 or image.shape[2] != 3 or image.dtype != np.uint8:
            raise ValueError(
                f"hand detection needs an (H, W, 3) uint8 RGB image, got {image.shape} "
                f"{image.dtype}"
            )
        image = np.ascontiguousarray(image)
        found = []
        for palm in self.find_palms(image):
            landmarks = self.landmarker.run(image, roi_from_palm(palm))
            for _ in range(self.config.refine_passes):
                if landmarks.presence < self.config.min_presence:
                    break  # lost, as the tracker would lose it
                landmarks = self.landmarker.run(image, roi_from_landmarks(landmarks.points))
            if landmarks.presence >= self.config.min_presence:
                found.append(ImageHand(palm, as_detection(landmarks)))
        return distinct_hands(found)[: self.config.max_hands]

    def find_palms(self, image: np.ndarray) -> list[PalmDetection]:
        """Distinct palms in the whole image and its tiles, best first, in image pixels."""
        height, width = image.shape[:2]
        windows = [(0, 0, width, height)]
        if self.config.palm_tiles != (1, 1):
            tiling = MediaPipeHandsConfig(
                palm_tiles=self.config.palm_tiles, tile_overlap=self.config.tile_overlap
            )
            windows += palm_tiles((height, width), tiling)
        palms = []
        for x0, y0, x1, y1 in windows:
            shift = np.array([x0, y0], dtype=np.float64)
            palms += [
                PalmDetection(p.score, p.box + np.tile(shift, 2), p.keypoints + shift)
                for p in self.palms.detect(image[y0:y1, x0:x1])
            ]
        return distinct_palms(palms)


def landmark_box(hand: HandDetection) -> np.ndarray:
    """(4,) x_min, y_min, x_max, y_max of the 21 landmarks (pixels)."""
    return np.concatenate([hand.landmarks.min(axis=0), hand.landmarks.max(axis=0)])


def overlap(a: np.ndarray, b: np.ndarray) -> float:
    """The part of the smaller of two boxes (x_min, y_min, x_max, y_max) inside the other."""
    sides = np.clip(np.minimum(a[2:], b[2:]) - np.maximum(a[:2], b[:2]), 0.0, None)
    smaller = min(np.prod(a[2:] - a[:2]), np.prod(b[2:] - b[:2]))
    return float(np.prod(sides) / smaller) if smaller > 0 else 0.0


def distinct_hands(
    found: list[ImageHand], threshold: float = DUPLICATE_OVERLAP
) -> list[ImageHand]:
    """The most present first, without the less present of two hands whose landmark boxes
    overlap by more than ``threshold`` of the smaller one (one hand reached from two palms)."""
    kept: list[ImageHand] = []
    for candidate in sorted(found, key=lambda h: -h.hand.presence):
        box = landmark_box(candidate.hand)
        if all(overlap(box, landmark_box(k.hand)) <= threshold for k in kept):
            kept.append(candidate)
    return kept
