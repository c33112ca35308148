"""ChArUco corners in an image, refined to sub-pixel accuracy.

``CharucoDetector.detectBoard`` (OpenCV >= 4.7) finds the markers and interpolates the chessboard
corners between them. Up to OpenCV 4.13 those corners are biased by about +0.5 px in u and v
(opencv/opencv #25539), which would move the principal point by half a pixel and a table pose by
about a millimetre, so every corner is refined again with ``cv2.cornerSubPix``, which has no such
bias. Pixel coordinates here are OpenCV's (the centre of the top-left pixel is (0, 0)); the
camera module's convention is these plus 0.5.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from forehand.hrc.calibration.board import CharucoBoardSpec


@dataclass(frozen=True, eq=False)
class CornerDetection:
    """The ChArUco corners found in one image."""

    name: str  # the image's file name (or a label), for messages
    ids: np.ndarray  # (n,) int ChArUco corner ids
    pixels: np.ndarray  # (n, 2) OpenCV pixel coordinates (top-left pixel centre at 0, 0)
    image_size: tuple[int, int]  # (width, height)

    @property
    def count(self) -> int:
        return int(len(self.ids))


def load_gray(path: str | Path) -> np.ndarray:
    """The image at ``path`` as (H, W) uint8 grey levels; a clear error if it cannot be read."""
    import cv2

    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"{path}: image not found")
    image = cv2.imread(str(path), cv2.IMREAD_GRAYSCALE)
    if image is None:
        raise ValueError(f"{path}: not an image OpenCV can read")
    return image


def detect_corners(
    image: np.ndarray, spec: CharucoBoardSpec, name: str = "image"
) -> CornerDetection:
    """ChArUco corners of ``spec``'s board in ``image`` (grey or BGR), sub-pixel refined.

    Finding no corner is not an error here (the callers decide how many they need)."""
    import cv2

    gray = _gray(image)
    detector = cv2.aruco.CharucoDetector(spec.make_board())
    corners, ids, _, _ = detector.detectBoard(gray)
    size = (int(gray.shape[1]), int(gray.shape[0]))
    if ids is None or len(ids) == 0:
        return CornerDetection(name, np.zeros(0, np.int64), np.zeros((0, 2)), size)
    ids, raw = ids.ravel().astype(np.int64), corners.reshape(-1, 2).astype(np.float64)
    half = _search_half_window(raw, ids, spec)
    pixels = _refine(gray, raw, half)
    # A corner that slid to the edge of its window found no chessboard corner there (blur, a
    # shadow, a fold): dropped rather than trusted.
    kept = np.linalg.norm(pixels - raw, axis=-1) < half
    order = np.argsort(ids[kept])
    return CornerDetection(name, ids[kept][order], pixels[kept][order], size)


def _gray(image: np.ndarray) -> np.ndarray:
    import cv2

    image = np.asarray(image)
    if image.ndim == 3:
        image = cv2.cvtColor(image, cv2.COLOR_BGR2GRAY)
    if image.ndim != 2 or image.dtype != np.uint8:
        raise ValueError(f"expected an 8-bit grey or BGR image, got {image.dtype} {image.shape}")
    return image


def _refine(gray: np.ndarray, pixels: np.ndarray, half: int) -> np.ndarray:
    """(n, 2) corners after ``cornerSubPix`` in a (2 half + 1)-pixel square window."""
    import cv2

    criteria = (cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_MAX_ITER, 100, 1e-3)
    corners = np.ascontiguousarray(pixels, dtype=np.float32).reshape(-1, 1, 2)
    refined = cv2.cornerSubPix(gray, corners, (half, half), (-1, -1), criteria)
    return refined.reshape(-1, 2).astype(np.float64)


def _search_half_window(pixels: np.ndarray, ids: np.ndarray, spec: CharucoBoardSpec) -> int:
    """Half the search window, 2 to 10 px: 90 % of the white gap between a corner and the
    nearest marker, at the smallest image scale seen (the most foreshortened direction).

    A window reaching a marker's edges would pull the corner towards them."""
    if len(ids) < 2:
        return 3
    board = spec.corner_positions(ids)[:, :2]
    d_image = np.linalg.norm(pixels[:, None] - pixels[None], axis=-1)
    d_board = np.linalg.norm(board[:, None] - board[None], axis=-1)
    pairs = d_board > 0
    pixels_per_metre = float(np.min(d_image[pairs] / d_board[pairs]))
    gap = 0.5 * (spec.square_length - spec.marker_length)
    return int(np.clip(0.9 * gap * pixels_per_metre, 2, 10))
