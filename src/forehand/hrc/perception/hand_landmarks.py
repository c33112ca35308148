"""MediaPipe's hand landmark model (``hand_landmark_full.tflite``) on a rotated crop of the frame.

The model sees a 224 x 224 crop in which the hand stands upright (wrist at the bottom, fingers
up) and returns 21 landmarks in crop pixels, a hand presence score and a handedness score. The
crop (a :class:`HandRoi`: a rotated square in frame pixels) comes, as in MediaPipe's graphs, from

* a palm detection (``palm_detection_detection_to_roi.pbtxt``): the palm box, rotated so that
  the wrist -> middle finger MCP keypoints point up, shifted by -0.5 of its height along that
  direction (towards the fingers), squared on its long side and scaled by 2.6;
* the previous frame's landmarks (``hand_landmark_landmarks_to_roi.pbtxt``, tracking): rotated
  so that the wrist -> mean of the index, middle and ring MCPs points up, the rotated bounding
  box of landmarks 0, 1, 2, 3, 5, 6, 9, 10, 13, 14, 17, 18, shifted by -0.1, squared, scaled 2.

Handedness: the model's score is the probability of "Left" (``handedness.txt``: Left, Right)
*for a mirrored (selfie) image*; :mod:`forehand.hrc.perception.camera_hands` says what that
means for the cell's camera. Pixels follow ``forehand.hrc.cell.camera``: pixel i covers
[i, i + 1).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from forehand.hrc.perception.palm_detector import (
    MIDDLE_MCP,
    WRIST,
    PalmDetection,
    model_interpreter,
)

CROP_SIZE = 224
NUM_LANDMARKS = 21
PALM_SCALE, PALM_SHIFT = 2.6, -0.5
TRACK_SCALE, TRACK_SHIFT = 2.0, -0.1
TRACK_SUBSET = (0, 1, 2, 3, 5, 6, 9, 10, 13, 14, 17, 18)
NORMALIZE_Z = 0.4  # TensorsToLandmarksCalculator: z is the model's value / 224 / 0.4


@dataclass(frozen=True)
class HandRoi:
    """A square in frame pixels: centre (x, y), side, rotation (radians; 0: upright).

    A rotation r turns the crop's axes by r in the image (clockwise on screen, y down): the
    crop's "up" points along (sin r, -cos r) in the frame.
    """

    center: tuple[float, float]
    size: float
    rotation: float

    def crop_to_frame(self, points: np.ndarray, crop_size: int = CROP_SIZE) -> np.ndarray:
        """(..., 2) crop pixels -> frame pixels."""
        c, s = math.cos(self.rotation), math.sin(self.rotation)
        local = (np.asarray(points, dtype=np.float64) / crop_size - 0.5) * self.size
        x = c * local[..., 0] - s * local[..., 1] + self.center[0]
        y = s * local[..., 0] + c * local[..., 1] + self.center[1]
        return np.stack([x, y], axis=-1)

    def iou(self, other: HandRoi) -> float:
        """Overlap of the two squares' axis-aligned bounding boxes (for associating crops)."""
        a, b = self._bounds(), other._bounds()
        low, high = np.maximum(a[:2], b[:2]), np.minimum(a[2:], b[2:])
        inter = float(np.prod(np.clip(high - low, 0.0, None)))
        union = float(np.prod(a[2:] - a[:2]) + np.prod(b[2:] - b[:2])) - inter
        return inter / union if union > 0 else 0.0

    def _bounds(self) -> np.ndarray:
        corners = self.crop_to_frame(np.array([[0, 0], [1, 0], [1, 1], [0, 1]]) * CROP_SIZE)
        return np.concatenate([corners.min(axis=0), corners.max(axis=0)])


def normalize_radians(angle: float) -> float:
    """``angle`` into [-pi, pi)."""
    return angle - 2 * math.pi * math.floor((angle + math.pi) / (2 * math.pi))


def upright_rotation(start: np.ndarray, end: np.ndarray) -> float:
    """The rotation that makes the frame direction start -> end point up in the crop."""
    dx, dy = float(end[0] - start[0]), float(end[1] - start[1])
    return normalize_radians(math.pi / 2 - math.atan2(-dy, dx))


def transform_rect(
    center: np.ndarray, width: float, height: float, rotation: float, scale: float, shift_y: float
) -> HandRoi:
    """MediaPipe's RectTransformationCalculator in pixels: shift along the rotated y axis by
    ``shift_y`` heights, square on the long side, scale."""
    c, s = math.cos(rotation), math.sin(rotation)
    dy = height * shift_y
    moved = (float(center[0]) - s * dy, float(center[1]) + c * dy)
    return HandRoi(moved, max(width, height) * scale, rotation)


def roi_from_palm(palm: PalmDetection) -> HandRoi:
    """The crop for the landmark model around a detected palm."""
    x0, y0, x1, y1 = palm.box
    rotation = upright_rotation(palm.keypoints[WRIST], palm.keypoints[MIDDLE_MCP])
    centre = np.array([(x0 + x1) / 2, (y0 + y1) / 2])
    return transform_rect(centre, x1 - x0, y1 - y0, rotation, PALM_SCALE, PALM_SHIFT)


def roi_from_landmarks(landmarks: np.ndarray) -> HandRoi:
    """The next frame's crop from this frame's (21, 2+) landmarks in frame pixels (tracking)."""
    points = np.asarray(landmarks, dtype=np.float64)[list(TRACK_SUBSET), :2]
    knuckles = (points[4] + points[8]) / 2  # subset 4, 6, 8: index, middle, ring MCP
    rotation = upright_rotation(points[0], (knuckles + points[6]) / 2)
    centre = (points.max(axis=0) + points.min(axis=0)) / 2
    c, s = math.cos(-rotation), math.sin(-rotation)  # into the crop's (upright) axes
    d = points - centre
    upright = np.stack([c * d[:, 0] - s * d[:, 1], s * d[:, 0] + c * d[:, 1]], axis=-1)
    low, high = upright.min(axis=0), upright.max(axis=0)
    mid = (low + high) / 2
    c, s = math.cos(rotation), math.sin(rotation)  # the box centre back into the frame
    box_centre = centre + [c * mid[0] - s * mid[1], s * mid[0] + c * mid[1]]
    width, height = high - low
    return transform_rect(box_centre, width, height, rotation, TRACK_SCALE, TRACK_SHIFT)


def crop(frame: np.ndarray, roi: HandRoi, size: int = CROP_SIZE) -> np.ndarray:
    """(size, size, 3) float32 in [0, 1]: the rotated square ``roi`` of the uint8 RGB frame,
    bilinear, edges replicated (MediaPipe's default border for the landmark crop)."""
    import cv2

    c, s = math.cos(roi.rotation), math.sin(roi.rotation)
    k = roi.size / size
    # crop pixel (u, v) -> frame point = centre + R k ((u, v) + 0.5 - size / 2); OpenCV indexes
    # pixel centres at integers, this module at i + 0.5, hence the half-pixel terms.
    linear = np.array([[c, -s], [s, c]]) * k
    offset = np.asarray(roi.center) + linear @ np.full(2, 0.5 - size / 2) - 0.5
    inverse_map = np.hstack([linear, offset[:, None]])
    warped = cv2.warpAffine(
        frame, inverse_map, (size, size), flags=cv2.INTER_LINEAR | cv2.WARP_INVERSE_MAP,
        borderMode=cv2.BORDER_REPLICATE,
    )  # fmt: skip
    return warped.astype(np.float32) / 255.0


@dataclass(frozen=True)
class Landmarks:
    """The landmark model's answer for one crop.

    ``points`` (21, 3): x, y in frame pixels and z (depth relative to the wrist, same scale as x;
    smaller is nearer the camera); ``presence`` in [0, 1]; ``left_score``: the model's
    probability that this is a left hand *if the image were mirrored* (MediaPipe's convention);
    ``world`` (21, 3): the model's metric hand shape (m, origin at the hand's centre).
    """

    points: np.ndarray
    presence: float
    left_score: float
    world: np.ndarray
    roi: HandRoi


class HandLandmarker:
    """``run(frame, roi)`` -> :class:`Landmarks` (MediaPipe's hand landmark graph)."""

    def __init__(
        self, model: str | Path | None = None, num_threads: int = 2, interpreter=None
    ) -> None:
        """``interpreter``: an already loaded LiteRT interpreter (or a fake one in tests)."""
        from forehand.hrc.perception.hand_models import HAND_LANDMARK

        self.interpreter, path = model_interpreter(HAND_LANDMARK, model, num_threads, interpreter)
        inputs = self.interpreter.get_input_details()
        if tuple(inputs[0]["shape"]) != (1, CROP_SIZE, CROP_SIZE, 3):
            raise ValueError(f"{path}: expected a 1x224x224x3 input, got {inputs[0]['shape']}")
        outputs = {o["name"]: o["index"] for o in self.interpreter.get_output_details()}
        names = ("Identity", "Identity_1", "Identity_2", "Identity_3")
        if not set(names) <= set(outputs):
            raise ValueError(f"{path}: expected outputs {names}, got {sorted(outputs)}")
        self._input = inputs[0]["index"]
        # landmarks (63), presence (1), handedness (1), world landmarks (63)
        self._outputs = tuple(outputs[name] for name in names)

    def run(self, frame: np.ndarray, roi: HandRoi) -> Landmarks:
        self.interpreter.set_tensor(self._input, crop(np.asarray(frame), roi)[None])
        self.interpreter.invoke()
        raw, presence, left, world = (self.interpreter.get_tensor(i) for i in self._outputs)
        raw = raw.reshape(NUM_LANDMARKS, 3).astype(np.float64)
        points = np.empty_like(raw)
        points[:, :2] = roi.crop_to_frame(raw[:, :2])
        points[:, 2] = raw[:, 2] / CROP_SIZE / NORMALIZE_Z * roi.size
        return Landmarks(
            points,
            float(presence.ravel()[0]),
            float(left.ravel()[0]),
            world.reshape(NUM_LANDMARKS, 3).astype(np.float64),
            roi,
        )
