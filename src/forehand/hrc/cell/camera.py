"""A pinhole camera over the table: intrinsics, extrinsics, pixels <-> table plane.

Frames follow REP-103: the world is right-handed, z up, metres. The camera's *optical* frame has
z forward (the viewing direction), x right and y down in the image. Pixel convention (shared with
``forehand.forecasting``): pixel (column i, row j) covers [i, i+1) x [j, j+1), so its centre is at
(i + 0.5, j + 0.5) and the principal point of a centred camera is (W/2, H/2).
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
        forward = np.subtract(self.look_at, self.position)
        if np.linalg.norm(forward) < 1e-9:
            raise ValueError("camera.look_at must differ from camera.position")
        if np.linalg.norm(np.cross(forward, self.up)) < 1e-9 * np.linalg.norm(forward):
            raise ValueError("camera.up must not be parallel to the viewing direction")


class Camera:
    """Projection with a calibrated pinhole model (no distortion)."""

    def __init__(self, config: CameraConfig) -> None:
        self.config = config
        self.K = intrinsics(config.fovy_degrees, config.width, config.height)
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
            uv = (p @ self.K.T)[..., :2] / z
        return np.where(z > 1e-9, uv, np.nan)

    def ray(self, pixels: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Origin (3,) and unit world directions (..., 2) -> (..., 3) through pixel coordinates."""
        pixels = np.asarray(pixels, dtype=np.float64)
        homogeneous = np.concatenate([pixels, np.ones(pixels.shape[:-1] + (1,))], axis=-1)
        directions = np.linalg.solve(self.K, homogeneous.reshape(-1, 3).T).T @ self.R  # to world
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


def extrinsics(position, look_at, up) -> tuple[np.ndarray, np.ndarray]:
    """World -> optical frame rotation R (3x3) and translation t: p_cam = R p_world + t."""
    z = np.subtract(look_at, position).astype(np.float64)
    z /= np.linalg.norm(z)
    x = np.cross(-np.asarray(up, dtype=np.float64), z)  # image y (down) is -up, x = y cross z
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    R = np.stack([x, y, z])
    return R, -R @ np.asarray(position, dtype=np.float64)
