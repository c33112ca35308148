"""JPEG frames and the camera at a frame's size.

A recording's frames may be smaller than the workcell's camera (a recorder that downscales) and
a replay may draw at another size, so every projection goes through :func:`camera_for_size`:
a calibrated camera's intrinsics scale with the image (this package's pixel convention puts
pixel centres at i + 0.5, so fx, fy, cx and cy all scale by the same factor per axis); an
uncalibrated one keeps its field of view, as the simulator renders it at any size.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from forehand.hrc.cell.camera import Camera, CameraConfig


def camera_for_size(config: CameraConfig, size: tuple[int, int]) -> Camera:
    """The camera of ``config`` for images of ``size`` = (height, width) pixels."""
    height, width = int(size[0]), int(size[1])
    if (height, width) == (config.height, config.width):
        return Camera(config)
    if height < 2 or width < 2 or height % 2 or width % 2:
        raise ValueError(f"frame size {width}x{height}: width and height must be even and >= 2")
    intrinsics = config.intrinsics
    if intrinsics is not None:
        sx, sy = width / config.width, height / config.height
        fx, fy, cx, cy = intrinsics
        intrinsics = (fx * sx, fy * sy, cx * sx, cy * sy)
    return Camera(dataclasses.replace(config, width=width, height=height, intrinsics=intrinsics))


def encode_jpeg(image_rgb: np.ndarray, quality: int = 85) -> bytes:
    import cv2

    bgr = np.ascontiguousarray(image_rgb[..., ::-1])
    ok, data = cv2.imencode(".jpg", bgr, [cv2.IMWRITE_JPEG_QUALITY, int(quality)])
    if not ok:
        raise ValueError(f"cannot encode a {image_rgb.shape} frame as JPEG")
    return data.tobytes()


def decode_jpeg(data: bytes) -> np.ndarray:
    """(H, W, 3) uint8 RGB of JPEG bytes; ValueError when they are not an image."""
    import cv2

    bgr = cv2.imdecode(np.frombuffer(data, dtype=np.uint8), cv2.IMREAD_COLOR)
    if bgr is None:
        raise ValueError("not a decodable JPEG image")
    return np.ascontiguousarray(bgr[..., ::-1])
