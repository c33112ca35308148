"""MediaPipe's palm detector (``palm_detection_full.tflite``) run with LiteRT, decoded in numpy.

The model is a single-shot detector: for each of 2016 fixed anchors on a 192 x 192 input it
predicts a score logit and 18 numbers, a box (centre x, centre y, width, height) and 7 palm
keypoints (x, y), in input pixels relative to the anchor's centre. What MediaPipe's graph
(``palm_detection_cpu.pbtxt``) does around the model is rebuilt here from its configuration:

* the input: the whole frame fitted into 192 x 192 keeping its aspect ratio, zero padding
  centred (letterbox), RGB scaled to [0, 1];
* the anchors: ``SsdAnchorsCalculator`` with 4 layers, strides 8, 16, 16, 16, scales 0.1484375
  to 0.75, aspect ratio 1 plus the interpolated one (2 anchors per layer and cell), offset 0.5,
  fixed anchor size: 24 x 24 x 2 + 12 x 12 x 6 = 2016 centres;
* decoding: values / 192 plus the anchor centre; score = sigmoid(logit clipped to +-100),
  kept from 0.5;
* weighted non-maximum suppression at IoU 0.3: each kept detection is the score-weighted mean of
  the detections it suppresses (box and keypoints), with the best one's score;
* the letterbox removed, so boxes and keypoints are in the frame's pixels.

Keypoints, as MediaPipe orders them: 0 wrist centre, 1 index finger MCP, 2 middle finger MCP,
3 ring finger MCP, 4 pinky MCP, 5 thumb CMC, 6 thumb MCP. Pixels follow
``forehand.hrc.cell.camera``: pixel i covers [i, i + 1).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

INPUT_SIZE = 192
NUM_KEYPOINTS = 7
WRIST, MIDDLE_MCP = 0, 2  # keypoints the hand crop is rotated by
NMS_THRESHOLD = 0.3  # NonMaxSuppressionCalculator's min_suppression_threshold (IoU)


@dataclass(frozen=True)
class AnchorOptions:
    """``SsdAnchorsCalculatorOptions`` of MediaPipe's full palm detector."""

    input_size: int = INPUT_SIZE
    num_layers: int = 4
    min_scale: float = 0.1484375
    max_scale: float = 0.75
    strides: tuple[int, ...] = (8, 16, 16, 16)
    aspect_ratios: tuple[float, ...] = (1.0,)
    interpolated_scale_aspect_ratio: float = 1.0
    anchor_offset: float = 0.5

    def __post_init__(self) -> None:
        if len(self.strides) != self.num_layers:
            raise ValueError(
                f"AnchorOptions.strides must have num_layers ({self.num_layers}) entries, got "
                f"{self.strides}"
            )


def ssd_anchors(options: AnchorOptions | None = None) -> np.ndarray:
    """(N, 2) anchor centres (x, y) in [0, 1], in the model's output order.

    Layers with the same stride share one feature map; each cell of it gets, per layer, one
    anchor per aspect ratio and one for the interpolated scale. With a fixed anchor size only
    the centres matter (every anchor's width and height is 1).
    """
    options = options or AnchorOptions()
    centres = []
    layer = 0
    while layer < options.num_layers:
        stride = options.strides[layer]
        per_cell = 0
        while layer < options.num_layers and options.strides[layer] == stride:
            per_cell += len(options.aspect_ratios) + (
                1 if options.interpolated_scale_aspect_ratio > 0 else 0
            )
            layer += 1
        cells = math.ceil(options.input_size / stride)
        grid = (np.arange(cells) + options.anchor_offset) / cells
        y, x = np.meshgrid(grid, grid, indexing="ij")  # rows (y) outer, then x, then anchors
        xy = np.stack([x, y], axis=-1).reshape(-1, 1, 2)
        centres.append(np.repeat(xy, per_cell, axis=1).reshape(-1, 2))
    return np.concatenate(centres)


@dataclass(frozen=True)
class Letterbox:
    """How a frame was fitted into the square model input: scale and padding in input pixels."""

    scale: float  # input pixels per frame pixel
    pad_x: float  # input pixels left of the frame
    pad_y: float  # input pixels above the frame

    def to_frame(self, points: np.ndarray, size: int = INPUT_SIZE) -> np.ndarray:
        """(..., 2) normalised input coordinates -> frame pixels."""
        return (np.asarray(points) * size - [self.pad_x, self.pad_y]) / self.scale


def letterbox(frame: np.ndarray, size: int = INPUT_SIZE) -> tuple[np.ndarray, Letterbox]:
    """(H, W, 3) uint8 RGB -> (size, size, 3) float32 in [0, 1], the frame centred, zero padded."""
    import cv2

    height, width = frame.shape[:2]
    scale = size / max(height, width)
    new_w = max(1, round(width * scale))
    new_h = max(1, round(height * scale))
    # Area averaging when shrinking (no aliasing of fine texture), bilinear when enlarging a
    # small tile (where INTER_AREA degenerates to nearest neighbour).
    interpolation = cv2.INTER_AREA if scale < 1 else cv2.INTER_LINEAR
    resized = cv2.resize(frame, (new_w, new_h), interpolation=interpolation)
    pad_x, pad_y = (size - new_w) // 2, (size - new_h) // 2
    tensor = np.zeros((size, size, 3), dtype=np.float32)
    tensor[pad_y : pad_y + new_h, pad_x : pad_x + new_w] = resized.astype(np.float32) / 255.0
    # The exact scale per axis differs from `scale` by the rounding of new_w / new_h; use the
    # one of the long side (exact) for both, the short side's error is under half a pixel.
    return tensor, Letterbox(scale, float(pad_x), float(pad_y))


def decode_boxes(
    raw: np.ndarray, anchors: np.ndarray, size: int = INPUT_SIZE
) -> tuple[np.ndarray, np.ndarray]:
    """(N, 18) raw regressors -> boxes (N, 4) as (x_min, y_min, x_max, y_max) and keypoints
    (N, 7, 2), both normalised to the model input ([0, 1] on its square)."""
    raw = np.asarray(raw, dtype=np.float64)
    centre = raw[:, 0:2] / size + anchors
    half = raw[:, 2:4] / size / 2.0
    boxes = np.concatenate([centre - half, centre + half], axis=1)
    keypoints = raw[:, 4 : 4 + 2 * NUM_KEYPOINTS].reshape(-1, NUM_KEYPOINTS, 2) / size
    return boxes, keypoints + anchors[:, None, :]


def sigmoid_scores(logits: np.ndarray, clip: float = 100.0) -> np.ndarray:
    """Score logits -> probabilities, clipped first as MediaPipe does (score_clipping_thresh)."""
    return 1.0 / (1.0 + np.exp(-np.clip(np.asarray(logits, dtype=np.float64), -clip, clip)))


def iou(box: np.ndarray, boxes: np.ndarray) -> np.ndarray:
    """Intersection over union of one (4,) box with (N, 4) boxes (x_min, y_min, x_max, y_max)."""
    low = np.maximum(box[:2], boxes[:, :2])
    high = np.minimum(box[2:], boxes[:, 2:])
    intersection = np.prod(np.clip(high - low, 0.0, None), axis=1)
    area = np.prod(box[2:] - box[:2])
    areas = np.prod(boxes[:, 2:] - boxes[:, :2], axis=1)
    union = area + areas - intersection
    return np.where(union > 0, intersection / np.where(union > 0, union, 1.0), 0.0)


def weighted_nms(
    boxes: np.ndarray, keypoints: np.ndarray, scores: np.ndarray, threshold: float = 0.3
) -> list[tuple[float, np.ndarray, np.ndarray]]:
    """MediaPipe's weighted non-maximum suppression, best first: (score, box (4,), keypoints).

    The best remaining detection takes every remaining one that overlaps it by IoU above
    ``threshold`` (itself included); its box and keypoints become their score-weighted mean.
    """
    order = np.argsort(-scores, kind="stable")
    kept = []
    while order.size:
        best = order[0]
        overlapping = iou(boxes[best], boxes[order]) > threshold
        overlapping[0] = True  # a degenerate (zero-area) box still absorbs itself
        group = order[overlapping]
        weights = scores[group] / scores[group].sum()
        box = np.tensordot(weights, boxes[group], axes=1)
        points = np.tensordot(weights, keypoints[group], axes=1)
        kept.append((float(scores[best]), box, points))
        order = order[~overlapping]
    return kept


@dataclass(frozen=True)
class PalmDetection:
    """One palm in frame pixels: score, box (x_min, y_min, x_max, y_max), keypoints (7, 2)."""

    score: float
    box: np.ndarray
    keypoints: np.ndarray


def model_interpreter(file, model: str | Path | None, num_threads: int, interpreter=None):
    """``(interpreter, path)``: ``interpreter`` when given (already loaded, or a fake in
    tests), else one loaded from ``model`` or the installed model ``file``
    (:mod:`~forehand.hrc.perception.hand_models`)."""
    if interpreter is not None:
        return interpreter, Path("<interpreter>")
    from forehand.hrc.perception.hand_models import model_path

    path = Path(model) if model is not None else model_path(file)
    return load_interpreter(path, num_threads), path


def load_interpreter(path: Path, num_threads: int):
    """A LiteRT interpreter for ``path``, tensors allocated (ImportError names the extra)."""
    try:
        from ai_edge_litert.interpreter import Interpreter
    except ImportError as error:
        raise ImportError(
            f"the hand tracker needs ai-edge-litert: pip install -e '.[cell]' ({error})"
        ) from None
    interpreter = Interpreter(model_path=str(path), num_threads=num_threads)
    interpreter.allocate_tensors()
    return interpreter


class PalmDetector:
    """``detect(frame)`` -> palms in the frame, best first (MediaPipe's palm detection graph)."""

    def __init__(
        self,
        model: str | Path | None = None,
        min_score: float = 0.5,
        nms_threshold: float = NMS_THRESHOLD,
        num_threads: int = 2,
        interpreter=None,
    ) -> None:
        """``interpreter``: an already loaded LiteRT interpreter (or a fake one in tests)."""
        from forehand.hrc.perception.hand_models import PALM_DETECTION

        self.interpreter, path = model_interpreter(PALM_DETECTION, model, num_threads, interpreter)
        inputs = self.interpreter.get_input_details()
        outputs = self.interpreter.get_output_details()
        if tuple(inputs[0]["shape"]) != (1, INPUT_SIZE, INPUT_SIZE, 3):
            raise ValueError(f"{path}: expected a 1x192x192x3 input, got {inputs[0]['shape']}")
        by_width = {int(o["shape"][-1]): o["index"] for o in outputs}
        if set(by_width) != {18, 1}:
            raise ValueError(f"{path}: expected outputs (1, N, 18) and (1, N, 1)")
        self._input = inputs[0]["index"]
        self._regressors, self._logits = by_width[18], by_width[1]
        self.anchors = ssd_anchors()
        self.min_score, self.nms_threshold = float(min_score), float(nms_threshold)

    def detect(self, frame: np.ndarray) -> list[PalmDetection]:
        tensor, box = letterbox(np.asarray(frame))
        self.interpreter.set_tensor(self._input, tensor[None])
        self.interpreter.invoke()
        raw = self.interpreter.get_tensor(self._regressors)[0]
        scores = sigmoid_scores(self.interpreter.get_tensor(self._logits)[0, :, 0])
        keep = scores >= self.min_score
        if not keep.any():
            return []
        boxes, keypoints = decode_boxes(raw[keep], self.anchors[keep])
        palms = []
        for score, corners, points in weighted_nms(
            boxes, keypoints, scores[keep], self.nms_threshold
        ):
            corners = box.to_frame(corners.reshape(2, 2)).reshape(4)
            palms.append(PalmDetection(score, corners, box.to_frame(points)))
        return palms
