"""MediaPipe Hands, two stages on LiteRT: palm detection, then landmarks, tracked between frames.

As MediaPipe's ``hand_landmark_tracking_cpu`` graph does it: while as many hands as wanted
(``max_hands``) are tracked, a frame goes only to the landmark model, each hand's crop built from
its landmarks in the previous frame; otherwise the palm detector runs too, its best
``max_hands`` palms become crops, and a palm crop overlapping a tracked one (IoU > 0.5) is
dropped in favour of the tracked one. A hand whose presence score falls below
``min_tracking_confidence`` is not reported and stops being tracked, so the next frame looks
for palms again.

An overhead camera sees small hands, and the palm detector, which sees its input at 192 x 192,
misses a hand under about a tenth of that input. ``palm_region`` (frame pixels x0, y0, x1, y1,
e.g. the table from :func:`forehand.hrc.perception.camera_hands.table_region`) gives it only that
part of the frame, cut into ``palm_tiles`` (columns, rows) overlapping tiles, each its own
input; ``tiles_per_frame`` spreads the tiles over frames in turn, so a search for a new hand
costs a few tiles per frame and covers the table within a few frames. (A 640 x 480 render of
the simulated cell: a hand is about 60 pixels long; the whole table as one input finds no palm,
3 x 2 tiles find both at scores above 0.9.) Palms found twice in overlapping tiles are merged.
The landmark crops are always taken from the full-resolution frame.

Two additions to MediaPipe's graph (issue 26), both measured on renders of the simulated cell's
hands lifted 0-25 cm (``benchmarks/hand_height.py``):

* a second look at a palm (``retry_palm_crop``): a palm crop whose landmarks come back below
  ``min_tracking_confidence`` is tried once more, moved ``RETRY_SHIFT`` of its side back
  towards the wrist. A hand lifted towards the camera is foreshortened along its length, and
  the palm crop's shift towards the fingers (half the palm box) then leaves the wrist out: all
  six rendered hands lifted 10-25 cm in the corners nearest the person were lost so (palm
  scores 0.82-0.96, landmark presence 0.09-0.48); moved back, they are found.
* several crops per hand (``landmark_crops``): the landmark model's points move with its crop
  (one frame's knuckle span by 2-4 %, MediaPipe's precision being relative to its 224-pixel
  input); with more than one crop, the extra ones moved a little (``crop_offsets``), every
  landmark is the median over the crops and the detection keeps each
  crop's landmarks (``HandDetection.crop_landmarks``) for the hand's size and its spread. Each
  crop costs a landmark run (about 10-25 ms on a CPU core), hence the default of one.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, replace

import numpy as np

from forehand.hrc.perception.camera_hands import HandDetection
from forehand.hrc.perception.hand_landmarks import (
    HandLandmarker,
    HandRoi,
    Landmarks,
    roi_from_landmarks,
    roi_from_palm,
)
from forehand.hrc.perception.palm_detector import (
    NMS_THRESHOLD,
    PalmDetection,
    PalmDetector,
    iou,
)

ASSOCIATION_IOU = 0.5  # AssociationNormRectCalculator's min_similarity_threshold
RETRY_SHIFT = 0.15  # of the crop's side: a failed palm crop tried again this far towards the wrist


@dataclass(frozen=True)
class MediaPipeHandsConfig:
    """The two-stage tracker's settings (MediaPipe Hands' own defaults)."""

    max_hands: int = 2
    min_detection_confidence: float = 0.5  # palm score to start a hand
    min_tracking_confidence: float = 0.5  # presence score to report and keep tracking a hand
    palm_region: tuple[int, int, int, int] | None = None  # x0, y0, x1, y1 frame pixels
    palm_tiles: tuple[int, int] = (1, 1)  # the region cut into columns x rows tiles
    tile_overlap: float = 0.25  # of a tile's side, shared with its neighbour
    tiles_per_frame: int = 0  # tiles searched per frame, in turn (0: all of them)
    models: str | None = None  # models folder (default: forehand models install's)
    num_threads: int = 2
    retry_palm_crop: bool = True  # a palm crop that fails is tried once more, nearer the wrist
    landmark_crops: int = 1  # crops per hand for the landmark model (more: steadier, slower)

    def __post_init__(self) -> None:
        if not isinstance(self.max_hands, int) or self.max_hands < 1:
            raise ValueError(f"hands.max_hands must be a positive integer, got {self.max_hands!r}")
        if not isinstance(self.landmark_crops, int) or not 1 <= self.landmark_crops <= 9:
            raise ValueError(
                f"hands.landmark_crops must be an integer from 1 to 9, got {self.landmark_crops!r}"
            )
        if not isinstance(self.retry_palm_crop, bool):
            raise ValueError(
                f"hands.retry_palm_crop must be true or false, got {self.retry_palm_crop!r}"
            )
        for name in ("min_detection_confidence", "min_tracking_confidence"):
            value = getattr(self, name)
            if not (isinstance(value, int | float) and 0.0 <= value <= 1.0):
                raise ValueError(f"hands.{name} must be in [0, 1], got {value!r}")
        if not isinstance(self.num_threads, int) or self.num_threads < 1:
            raise ValueError(
                f"hands.num_threads must be a positive integer, got {self.num_threads!r}"
            )
        tiles = tuple(self.palm_tiles)
        if len(tiles) != 2 or not all(isinstance(n, int) and n >= 1 for n in tiles):
            raise ValueError(
                f"hands.palm_tiles must be two positive integers (columns, rows), got {tiles!r}"
            )
        object.__setattr__(self, "palm_tiles", tiles)
        if not 0.0 <= self.tile_overlap < 1.0:
            raise ValueError(f"hands.tile_overlap must be in [0, 1), got {self.tile_overlap!r}")
        if not isinstance(self.tiles_per_frame, int) or self.tiles_per_frame < 0:
            raise ValueError(
                f"hands.tiles_per_frame must be an integer >= 0, got {self.tiles_per_frame!r}"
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
        self._next_tile = 0
        self.times = StageTimes()
        self.last_palms: list[PalmDetection] = []  # for drawing and debugging

    def reset(self) -> None:
        """Forget the tracked hands (a new video): the next frame runs palm detection."""
        self.tracked = []

    def detect(self, frame: np.ndarray) -> list[HandDetection]:
        frame = _rgb_uint8(frame)
        # Tracked crops that converged on one hand count once (and free a place for a search).
        rois = associate([], self.tracked)
        start = time.perf_counter()
        self.last_palms = []
        ran_palms = len(rois) < self.config.max_hands
        if ran_palms:
            self.last_palms = self._detect_palms(frame)[: self.config.max_hands]
            rois = associate([roi_from_palm(p) for p in self.last_palms], rois)
        middle = time.perf_counter()
        tracked_ids = {id(roi) for roi in self.tracked}
        found = [self._landmarks(frame, roi, id(roi) not in tracked_ids) for roi in rois]
        found = [f for f in found if f[0].presence >= self.config.min_tracking_confidence]
        found = sorted(found, key=lambda f: -f[0].presence)[: self.config.max_hands]
        self.tracked = [roi_from_landmarks(f.points) for f, _ in found]
        end = time.perf_counter()
        palm_ms = (middle - start) * 1e3 if ran_palms else 0.0
        self.times = StageTimes(palm_ms, (end - middle) * 1e3, len(found))
        return [as_detection(f, crops) for f, crops in found]

    def _landmarks(
        self, frame: np.ndarray, roi: HandRoi, from_palm: bool
    ) -> tuple[Landmarks, np.ndarray | None]:
        """The hand in ``roi`` (a palm crop that fails tried again nearer the wrist), its
        landmarks the median over ``landmark_crops`` crops, with each crop's (K, 21, 2), or
        None for one crop."""
        c = self.config
        found = self.landmarker.run(frame, roi)
        if from_palm and c.retry_palm_crop and found.presence < c.min_tracking_confidence:
            again = self.landmarker.run(frame, toward_wrist(roi, RETRY_SHIFT))
            found = again if again.presence > found.presence else found
        if c.landmark_crops == 1 or found.presence < c.min_tracking_confidence:
            return found, None
        crops = [found.points[:, :2]] + [
            self.landmarker.run(frame, moved).points[:, :2]
            for moved in crop_offsets(found.roi, c.landmark_crops - 1)
        ]
        stack = np.stack(crops)
        points = found.points.copy()
        points[:, :2] = np.median(stack, axis=0)
        return replace(found, points=points), stack

    def _detect_palms(self, frame: np.ndarray) -> list[PalmDetection]:
        """Palms in this frame's turn of tiles, best first, in frame pixels."""
        tiles = palm_tiles(frame.shape[:2], self.config)
        count = self.config.tiles_per_frame or len(tiles)
        turn = [tiles[(self._next_tile + k) % len(tiles)] for k in range(min(count, len(tiles)))]
        self._next_tile = (self._next_tile + len(turn)) % len(tiles)
        palms = []
        for x0, y0, x1, y1 in turn:
            shift = np.array([x0, y0], dtype=np.float64)
            palms += [
                PalmDetection(p.score, p.box + np.tile(shift, 2), p.keypoints + shift)
                for p in self.palms.detect(frame[y0:y1, x0:x1])
            ]
        return distinct_palms(palms)


def palm_tiles(shape: tuple[int, int], config: MediaPipeHandsConfig) -> list[tuple[int, ...]]:
    """(x0, y0, x1, y1) pixel tiles covering the palm region of an (H, W) frame, neighbours
    overlapping by ``tile_overlap`` of a tile (so a hand on a seam is whole in one of them)."""
    height, width = shape
    x0, y0, x1, y1 = config.palm_region or (0, 0, width, height)
    x1, y1 = min(x1, width), min(y1, height)
    if x1 <= x0 or y1 <= y0:
        raise ValueError(
            f"hands.palm_region {config.palm_region} lies outside the {width}x{height} frame"
        )
    columns, rows = config.palm_tiles
    xs = _splits(x0, x1, columns, config.tile_overlap)
    ys = _splits(y0, y1, rows, config.tile_overlap)
    return [(a, b, c, d) for b, d in ys for a, c in xs]


def _splits(start: int, end: int, count: int, overlap: float) -> list[tuple[int, int]]:
    # count tiles of side t with steps t (1 - overlap): t (1 + (count - 1)(1 - overlap)) = span
    side = (end - start) / (1 + (count - 1) * (1 - overlap))
    step = side * (1 - overlap)
    return [
        (start + round(k * step), min(end, start + round(k * step + side))) for k in range(count)
    ]


def distinct_palms(
    palms: list[PalmDetection], threshold: float = NMS_THRESHOLD
) -> list[PalmDetection]:
    """Best first, without the weaker of two palms overlapping by IoU above ``threshold`` (the
    same hand seen in two overlapping tiles)."""
    kept: list[PalmDetection] = []
    for palm in sorted(palms, key=lambda p: -p.score):
        if all(iou(palm.box, other.box[None])[0] <= threshold for other in kept):
            kept.append(palm)
    return kept


def associate(from_palms: list[HandRoi], tracked: list[HandRoi]) -> list[HandRoi]:
    """Crops to run the landmark model on: later ones replace earlier ones they overlap, so a
    tracked hand wins over a palm detection of the same hand (MediaPipe's association)."""
    kept: list[HandRoi] = []
    for roi in [*from_palms, *tracked]:
        kept = [k for k in kept if k.iou(roi) <= ASSOCIATION_IOU]
        kept.append(roi)
    return kept


def toward_wrist(roi: HandRoi, shift: float) -> HandRoi:
    """``roi`` moved ``shift`` of its side down its crop (towards the wrist: the crop's "up"
    points from the wrist to the fingers)."""
    up = (math.sin(roi.rotation), -math.cos(roi.rotation))
    centre = (roi.center[0] - up[0] * shift * roi.size, roi.center[1] - up[1] * shift * roi.size)
    return HandRoi(centre, roi.size, roi.rotation)


CROP_SHIFT = 0.08  # of the crop's side: how far the extra crops are moved


def crop_offsets(roi: HandRoi, count: int) -> list[HandRoi]:
    """``count`` crops around ``roi``, moved ``CROP_SHIFT`` of its side in evenly spread
    directions (the first along the frame's +x). Chosen on renders: of crops moved, scaled
    (5-10 %) or turned (0.08-0.16 rad), four moved 8 % gave the steadiest median span; one
    crop in twenty, moved or not, is far off (a wrong knuckle), which the median ignores."""
    out = []
    for k in range(count):
        angle = 2 * math.pi * k / count
        centre = (
            roi.center[0] + CROP_SHIFT * roi.size * math.cos(angle),
            roi.center[1] + CROP_SHIFT * roi.size * math.sin(angle),
        )
        out.append(HandRoi(centre, roi.size, roi.rotation))
    return out


def as_detection(found: Landmarks, crops: np.ndarray | None = None) -> HandDetection:
    left = found.left_score
    label, score = ("Left", left) if left >= 0.5 else ("Right", 1.0 - left)
    return HandDetection(found.points[:, :2].copy(), label, score, found.presence, crops)


def _rgb_uint8(frame: np.ndarray) -> np.ndarray:
    frame = np.asarray(frame)
    if frame.ndim != 3 or frame.shape[2] != 3 or frame.dtype != np.uint8:
        raise ValueError(
            f"hand detection needs an (H, W, 3) uint8 RGB frame, got {frame.shape} {frame.dtype}"
        )
    return np.ascontiguousarray(frame)
