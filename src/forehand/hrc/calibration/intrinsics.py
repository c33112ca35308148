"""Camera intrinsics and lens distortion from several images of the ChArUco board.

``cv2.calibrateCameraExtended`` on the detected corners (OpenCV's five-coefficient model k1, k2,
p1, p2, k3). An image with fewer than ``min_corners`` corners (or with all of them on one line,
which says nothing about perspective) is skipped with a warning naming it and its count, as long
as ``min_images`` usable ones remain; otherwise the calibration is refused, naming every image
it could not use. Skipping rather than refusing: in a batch of twenty photos one with the board
half out of view is normal, and the per-image errors show what was used.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from forehand.hrc.calibration.board import CharucoBoardSpec
from forehand.hrc.calibration.detect import CornerDetection

MIN_CORNERS = 8  # per image: OpenCV's homography start needs 4; a margin for noise
MIN_IMAGES = 3  # a planar target needs several views to separate focal length from distance


@dataclass(frozen=True)
class ImageFit:
    name: str
    corners: int
    rms: float  # px, reprojection error of this image's corners


@dataclass(frozen=True, eq=False)
class IntrinsicsCalibration:
    """The result, in OpenCV's conventions (pixel centres at integers)."""

    camera_matrix: np.ndarray  # 3x3
    distortion: np.ndarray  # (5,) k1, k2, p1, p2, k3
    image_size: tuple[int, int]  # (width, height)
    rms: float  # px over all corners used
    images: tuple[ImageFit, ...]  # the images used
    skipped: tuple[tuple[str, int, str], ...]  # (name, corners, reason) of images not used
    std: np.ndarray  # (9,) standard deviations of fx, fy, cx, cy, k1, k2, p1, p2, k3

    @property
    def intrinsics(self) -> tuple[float, float, float, float]:
        """(fx, fy, cx, cy) in the camera module's convention (OpenCV's cx, cy + 0.5)."""
        K = self.camera_matrix
        return float(K[0, 0]), float(K[1, 1]), float(K[0, 2]) + 0.5, float(K[1, 2]) + 0.5

    @property
    def fovy_degrees(self) -> float:
        return math.degrees(2 * math.atan(0.5 * self.image_size[1] / self.camera_matrix[1, 1]))


def calibrate_intrinsics(
    detections: list[CornerDetection],
    spec: CharucoBoardSpec,
    min_corners: int = MIN_CORNERS,
    min_images: int = MIN_IMAGES,
) -> IntrinsicsCalibration:
    """Fit K and distortion to the corners of several board images (same camera, same size)."""
    import cv2

    if not detections:
        raise ValueError("no images given")
    size = detections[0].image_size
    for detection in detections[1:]:
        if detection.image_size != size:
            raise ValueError(
                f"{detection.name}: image size {detection.image_size[0]}x"
                f"{detection.image_size[1]} differs from {detections[0].name}'s "
                f"{size[0]}x{size[1]} (one camera, one resolution)"
            )
    used, skipped = _usable(detections, spec, min_corners)
    if len(used) < min_images:
        refused = "; ".join(f"{name}: {count} corners, {why}" for name, count, why in skipped)
        raise ValueError(
            f"only {len(used)} usable image(s), at least {min_images} are needed"
            + (f" (not usable: {refused})" if refused else "")
        )
    objects = [spec.corner_positions(d.ids).astype(np.float32) for d in used]
    pixels = [d.pixels.astype(np.float32).reshape(-1, 1, 2) for d in used]
    rms, K, dist, rvecs, tvecs, std, _, per_view = cv2.calibrateCameraExtended(
        objects, pixels, size, None, None
    )
    return IntrinsicsCalibration(
        camera_matrix=np.asarray(K, dtype=np.float64),
        distortion=np.asarray(dist, dtype=np.float64).ravel()[:5],
        image_size=size,
        rms=float(rms),
        images=tuple(ImageFit(d.name, d.count, float(e)) for d, e in zip(used, np.ravel(per_view))),
        skipped=tuple(skipped),
        std=np.asarray(std, dtype=np.float64).ravel()[:9],
    )


def _usable(
    detections: list[CornerDetection], spec: CharucoBoardSpec, min_corners: int
) -> tuple[list[CornerDetection], list[tuple[str, int, str]]]:
    used, skipped = [], []
    for detection in detections:
        if detection.count < min_corners:
            skipped.append((detection.name, detection.count, f"fewer than {min_corners}"))
        elif _collinear(spec.corner_positions(detection.ids)[:, :2]):
            skipped.append((detection.name, detection.count, "all on one line"))
        else:
            used.append(detection)
    return used, skipped


def _collinear(points: np.ndarray) -> bool:
    centred = points - points.mean(axis=0)
    singular = np.linalg.svd(centred, compute_uv=False)
    return bool(singular[-1] < 1e-6 * max(singular[0], 1e-12))
