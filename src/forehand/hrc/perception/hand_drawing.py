"""Hands drawn over an image: the palm box, the 21-landmark skeleton and a label per hand."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

# MediaPipe's hand topology: the thumb, then each finger from its MCP, and the palm's outline.
HAND_CONNECTIONS = (
    (0, 1), (1, 2), (2, 3), (3, 4),
    (0, 5), (5, 6), (6, 7), (7, 8),
    (5, 9), (9, 10), (10, 11), (11, 12),
    (9, 13), (13, 14), (14, 15), (15, 16),
    (13, 17), (17, 18), (18, 19), (19, 20), (0, 17),
)  # fmt: skip
LEFT_RGB, RIGHT_RGB = (40, 120, 255), (255, 140, 0)  # the person's left hand blue, right orange
BOX_RGB = (255, 255, 0)


def draw_hands(
    image: np.ndarray,
    landmarks: Sequence[np.ndarray],
    boxes: Sequence[np.ndarray],
    labels: Sequence[str],
    lefts: Sequence[bool],
) -> np.ndarray:
    """A copy of the (H, W, 3) uint8 RGB ``image`` with, per hand, its palm box (x_min, y_min,
    x_max, y_max pixels), its (21, 2) landmarks (pixels: i covers [i, i + 1)) joined as a hand
    and ``labels`` written above the box, in the colour of the person's hand (``lefts``)."""
    import cv2

    out = np.ascontiguousarray(image).copy()
    scale = max(out.shape[:2]) / 1000.0  # lines and text readable on small and large images
    thick = max(1, round(2 * scale))
    for points, box, label, left in zip(landmarks, boxes, labels, lefts):
        colour = LEFT_RGB if left else RIGHT_RGB
        centres = np.asarray(points, dtype=np.float64) - 0.5  # OpenCV draws at integer centres
        x0, y0, x1, y1 = (int(round(v - 0.5)) for v in box)
        cv2.rectangle(out, (x0, y0), (x1, y1), BOX_RGB, 1)
        extent = float(np.ptp(centres, axis=0).max())  # small hands get fine lines and dots
        line = max(1, min(thick, round(extent / 40)))
        for a, b in HAND_CONNECTIONS:
            cv2.line(out, _pixel(centres[a]), _pixel(centres[b]), colour, line, cv2.LINE_AA)
        for point in centres:
            cv2.circle(out, _pixel(point), line, (255, 255, 255), -1, cv2.LINE_AA)
        top = int(min(y0, centres[:, 1].min())) - 4
        at = (int(min(x0, centres[:, 0].min())), max(top, int(14 * scale) + 2))
        font, size = cv2.FONT_HERSHEY_SIMPLEX, 0.5 * max(scale, 0.6)
        cv2.putText(out, label, at, font, size, (0, 0, 0), thick + 2, cv2.LINE_AA)
        cv2.putText(out, label, at, font, size, colour, thick, cv2.LINE_AA)
    return out


def _pixel(point: np.ndarray) -> tuple[int, int]:
    return int(round(float(point[0]))), int(round(float(point[1])))
