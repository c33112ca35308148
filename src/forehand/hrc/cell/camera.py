"""A pinhole camera over the table: intrinsics, lens distortion, extrinsics, pixels <-> table plane.

Frames follow REP-103: the world is right-handed, z up, metres. The camera's *optical* frame has
z forward (the viewing direction), x right and y down in the image. Pixel convention (shared with
``forehand.forecasting``): pixel (column i, row j) covers [i, i+1) x [j, j+1), so its centre is at
(i + 0.5, j + 0.5) and the principal point of a centred camera is (W/2, H/2).

A simulated camera is described by where it is, where it looks and its vertical field of view.
A calibrated one (``forehand calibrate``) adds its measured ``intrinsics`` (fx, fy, cx, cy in
pixels, OpenCV's convention: the centre of the top-left pixel is (0, 0), so cx here is OpenCV's
cx + 0.5) and ``distortion`` (OpenCV's k1, k2, p1, p2[, k3[, k4, k5, k6]]); its pose stays in
``position`` / ``look_at`` / ``up``, which represent any rotation exactly when ``up`` is minus the
image's y axis and ``look_at`` a point on the optical axis.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class CameraConfig:
    """Where the camera is, where it looks, and its image."""

    position: tuple[float, float, float] = (0.0, -0.1, 1.3)  # metres, world frame
    look_at: tuple[float, float, float] = (0.0, 0.0, 0.0)
    up: tuple[float, float, float] = (0.0, 1.0, 0.0)  # world direction that appears "up"
    fovy_degrees: float = 60.0  # vertical field of view
    width: int = 320
    height: int = 240
    # Calibrated (fx, fy, cx, cy) in pixels, this module's pixel convention; None: from fovy.
    intrinsics: tuple[float, float, float, float] | None = None
    distortion: tuple[float, ...] = ()  # OpenCV k1, k2, p1, p2[, k3[, k4, k5, k6]]

    def __post_init__(self) -> None:
        for name in ("position", "look_at", "up"):
            value = tuple(float(v) for v in getattr(self, name))
            if len(value) != 3 or not all(math.isfinite(v) for v in value):
                raise ValueError(f"camera.{name} must be 3 finite numbers, got {value!r}")
            object.__setattr__(self, name, value)
        if not 1.0 < self.fovy_degrees < 179.0:
            raise ValueError(f"camera.fovy_degrees must be in (1, 179), got {self.fovy_degrees}")
        for name in ("width", "height"):
            value = getattr(self, name)
            if not isinstance(value, int) or value < 2 or value % 2:
                raise ValueError(f"camera.{name} must be an even integer >= 2, got {value!r}")
        if self.intrinsics is not None:
            values = tuple(float(v) for v in self.intrinsics)
            if len(values) != 4 or not all(math.isfinite(v) for v in values):
                raise ValueError(
                    f"camera.intrinsics must be 4 finite numbers (fx, fy, cx, cy), got {values!r}"
                )
            if not (values[0] > 0 and values[1] > 0):
                raise ValueError(f"camera.intrinsics: fx and fy must be positive, got {values!r}")
            object.__setattr__(self, "intrinsics", values)
        distortion = tuple(float(v) for v in self.distortion)
        if len(distortion) not in DISTORTION_LENGTHS or not all(
            math.isfinite(v) for v in distortion
        ):
            raise ValueError(
                f"camera.distortion must be 0, 4, 5 or 8 finite numbers (OpenCV's k1, k2, p1, "
                f"p2[, k3[, k4, k5, k6]]), got {distortion!r}"
            )
        object.__setattr__(self, "distortion", distortion)
        forward = np.subtract(self.look_at, self.position)
        if np.linalg.norm(forward) < 1e-9:
            raise ValueError("camera.look_at must differ from camera.position")
        if np.linalg.norm(np.cross(forward, self.up)) < 1e-9 * np.linalg.norm(forward):
            raise ValueError("camera.up must not be parallel to the viewing direction")


DISTORTION_LENGTHS = (0, 4, 5, 8)


class Camera:
    """Projection with a pinhole model and OpenCV's lens distortion (none by default)."""

    def __init__(self, config: CameraConfig) -> None:
        self.config = config
        if config.intrinsics is None:
            self.K = intrinsics(config.fovy_degrees, config.width, config.height)
        else:
            fx, fy, cx, cy = config.intrinsics
            self.K = np.array([[fx, 0.0, cx], [0.0, fy, cy], [0.0, 0.0, 1.0]])
        self.distortion = np.zeros(8)
        self.distortion[: len(config.distortion)] = config.distortion
        self.distorted = bool(np.any(self.distortion != 0.0))
        self.R, self.t = extrinsics(config.position, config.look_at, config.up)

    @property
    def size(self) -> tuple[int, int]:
        """(height, width) in pixels."""
        return self.config.height, self.config.width

    def world_to_camera(self, points: np.ndarray) -> np.ndarray:
        """(..., 3) world points -> (..., 3) in the optical frame."""
        return np.asarray(points, dtype=np.float64) @ self.R.T + self.t

    def project(self, points: np.ndarray) -> np.ndarray:
        """(..., 3) world points -> (..., 2) pixel coordinates (NaN behind the camera)."""
        p = self.world_to_camera(points)
        z = p[..., 2:3]
        with np.errstate(divide="ignore", invalid="ignore"):
            xy = p[..., :2] / z
        if self.distorted:
            xy = distort(xy, self.distortion)
        uv = xy @ self.K[:2, :2].T + self.K[:2, 2]
        return np.where(z > 1e-9, uv, np.nan)

    def normalised(self, pixels: np.ndarray) -> np.ndarray:
        """(..., 2) pixels -> (..., 2) undistorted normalised image coordinates (x/z, y/z)."""
        pixels = np.asarray(pixels, dtype=np.float64)
        fx, fy, cx, cy = self.K[0, 0], self.K[1, 1], self.K[0, 2], self.K[1, 2]
        xy = np.stack([(pixels[..., 0] - cx) / fx, (pixels[..., 1] - cy) / fy], axis=-1)
        return undistort(xy, self.distortion) if self.distorted else xy

    def ray(self, pixels: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Origin (3,) and unit world directions (..., 2) -> (..., 3) through pixel coordinates."""
        pixels = np.asarray(pixels, dtype=np.float64)
        xy = self.normalised(pixels)
        homogeneous = np.concatenate([xy, np.ones(pixels.shape[:-1] + (1,))], axis=-1)
        directions = homogeneous.reshape(-1, 3) @ self.R  # optical -> world
        directions /= np.linalg.norm(directions, axis=-1, keepdims=True)
        return np.asarray(self.config.position), directions.reshape(pixels.shape[:-1] + (3,))

    def pixel_to_plane(self, pixels: np.ndarray, height: float = 0.0) -> np.ndarray:
        """(..., 2) pixels -> (..., 3) world points on the plane z = ``height`` (NaN if parallel)."""
        origin, directions = self.ray(pixels)
        dz = directions[..., 2]
        with np.errstate(divide="ignore", invalid="ignore"):
            s = (height - origin[2]) / dz
        s = np.where((np.abs(dz) > 1e-12) & (s > 0), s, np.nan)
        return origin + directions * s[..., None]

    def in_image(self, pixels: np.ndarray) -> np.ndarray:
        """Whether (..., 2) pixel coordinates fall inside the image."""
        u, v = pixels[..., 0], pixels[..., 1]
        return (u >= 0) & (u < self.config.width) & (v >= 0) & (v < self.config.height)


def intrinsics(fovy_degrees: float, width: int, height: int) -> np.ndarray:
    """3x3 K of a centred pinhole with square pixels and vertical field of view ``fovy``."""
    f = 0.5 * height / math.tan(math.radians(fovy_degrees) / 2)
    return np.array([[f, 0.0, width / 2], [0.0, f, height / 2], [0.0, 0.0, 1.0]])


def distort(xy: np.ndarray, coefficients: np.ndarray) -> np.ndarray:
    """OpenCV's radial-tangential (rational) model on (..., 2) normalised coordinates."""
    k1, k2, p1, p2, k3, k4, k5, k6 = coefficients
    x, y = xy[..., 0], xy[..., 1]
    r2 = x * x + y * y
    radial = (1 + r2 * (k1 + r2 * (k2 + r2 * k3))) / (1 + r2 * (k4 + r2 * (k5 + r2 * k6)))
    xd = x * radial + 2 * p1 * x * y + p2 * (r2 + 2 * x * x)
    yd = y * radial + p1 * (r2 + 2 * y * y) + 2 * p2 * x * y
    return np.stack([xd, yd], axis=-1)


def undistort(xy: np.ndarray, coefficients: np.ndarray, iterations: int = 20) -> np.ndarray:
    """Invert :func:`distort` by fixed-point iteration (as ``cv2.undistortPoints`` does)."""
    k1, k2, p1, p2, k3, k4, k5, k6 = coefficients
    xd, yd = xy[..., 0], xy[..., 1]
    x, y = xd.copy(), yd.copy()
    for _ in range(iterations):
        r2 = x * x + y * y
        radial = (1 + r2 * (k4 + r2 * (k5 + r2 * k6))) / (1 + r2 * (k1 + r2 * (k2 + r2 * k3)))
        x = (xd - 2 * p1 * x * y - p2 * (r2 + 2 * x * x)) * radial
        y = (yd - p1 * (r2 + 2 * y * y) - 2 * p2 * x * y) * radial
    return np.stack([x, y], axis=-1)


def pose_as_look_at(R: np.ndarray, position: np.ndarray) -> tuple[tuple, tuple, tuple]:
    """``position`` / ``look_at`` / ``up`` that reproduce the world -> optical rotation ``R``
    exactly through :func:`extrinsics` (look_at one metre along the optical axis, up = -y)."""
    R = np.asarray(R, dtype=np.float64)
    position = np.asarray(position, dtype=np.float64)
    look_at = position + R[2]
    up = -R[1]
    return (
        tuple(float(v) for v in position),
        tuple(float(v) for v in look_at),
        tuple(float(v) for v in up),
    )


def extrinsics(position, look_at, up) -> tuple[np.ndarray, np.ndarray]:
    """World -> optical frame rotation R (3x3) and translation t: p_cam = R p_world + t."""
    z = np.subtract(look_at, position).astype(np.float64)
    z /= np.linalg.norm(z)
    x = np.cross(-np.asarray(up, dtype=np.float64), z)  # image y (down) is -up, x = y cross z
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    R = np.stack([x, y, z])
    return R, -R @ np.asarray(position, dtype=np.float64)
