"""A picture of a workcell: the overhead and the side camera next to each other, as a PNG.

The robot stands at its home pose and both hands reach towards workpieces, so one image shows
whether a workcell file says what its author meant. PNGs are written with pillow when it is
installed, otherwise with a small zlib writer (no new dependency).
"""

from __future__ import annotations

import struct
import zlib
from pathlib import Path

import numpy as np

from forehand.hrc.cell.workcell import Workcell
from forehand.hrc.sim.scene import Appearance, HandPose, SimScene


def reaching_hands(workcell: Workcell) -> tuple[HandPose, HandPose]:
    """Left and right hand on their way to the leftmost and rightmost workpiece."""
    pieces = sorted(workcell.workpieces, key=lambda w: w.position[0])
    edge = -workcell.table.width / 2
    poses = []
    for piece in (pieces[0], pieces[-1]):
        x, y = piece.position
        target = np.array([x, y - piece.size / 2 - 0.08, 0.0])  # short of the piece's near side
        start = np.array([x * 0.6, edge, 0.0])
        palm = start + 0.75 * (target - start)
        palm[2] = max(piece.height, 0.03) + 0.02
        poses.append(HandPose(tuple(palm)))
    return poses[0], poses[1]


def snapshot(
    workcell: Workcell,
    path: str | Path,
    size: tuple[int, int] = (640, 480),
    appearance: Appearance | None = None,
    overwrite: bool = False,
) -> Path:
    """Write the overhead (left) and side (right) views, each ``size`` = (width, height)."""
    path = Path(path)
    if path.exists() and not overwrite:
        raise FileExistsError(
            f"{path}: already exists (overwrite it with --overwrite or overwrite=True)"
        )
    width, height = size
    with SimScene(workcell, appearance) as scene:
        scene.set_robot(workcell.robot.home_joints)
        scene.set_hands(*reaching_hands(workcell))
        views = [scene.render(camera, width, height) for camera in ("overhead", "side")]
    gap = np.full((height, 4, 3), 255, dtype=np.uint8)
    write_png(path, np.concatenate([views[0], gap, views[1]], axis=1))
    return path


def write_png(path: str | Path, image: np.ndarray) -> None:
    """Save a uint8 (H, W, 3) image as PNG."""
    image = np.ascontiguousarray(image, dtype=np.uint8)
    if image.ndim != 3 or image.shape[2] != 3:
        raise ValueError(f"expected an (H, W, 3) image, got shape {image.shape}")
    try:
        from PIL import Image
    except ImportError:
        Path(path).write_bytes(png_bytes(image))
    else:
        Image.fromarray(image).save(path, format="PNG")


def png_bytes(image: np.ndarray) -> bytes:
    """Encode a uint8 (H, W, 3) image as an 8-bit RGB PNG (filter 0 on every row)."""
    height, width, _ = image.shape
    rows = np.concatenate([np.zeros((height, 1), np.uint8), image.reshape(height, -1)], axis=1)

    def chunk(kind: bytes, payload: bytes) -> bytes:
        body = kind + payload
        return struct.pack(">I", len(payload)) + body + struct.pack(">I", zlib.crc32(body))

    header = struct.pack(">IIBBBBB", width, height, 8, 2, 0, 0, 0)
    return (
        b"\x89PNG\r\n\x1a\n"
        + chunk(b"IHDR", header)
        + chunk(b"IDAT", zlib.compress(rows.tobytes(), 6))
        + chunk(b"IEND", b"")
    )
