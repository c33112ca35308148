"""Synthetic camera images of a ChArUco board at a known pose, for tests and for checking a
calibration by eye.

For each output pixel the ray through it (this project's :class:`~forehand.hrc.cell.camera.Camera`:
its intrinsics, its lens distortion undone, its pose) is intersected with the board's plane and
the board's texture (``board.generateImage``) is sampled there with ``cv2.remap``. Each pixel
averages ``supersample`` x ``supersample`` rays spread over its area, so edges are anti-aliased
as a real sensor integrates light and corners land where the geometry puts them. The rays depend
only on the camera, so a :class:`BoardRenderer` computes them once for many board poses.
"""

from __future__ import annotations

import numpy as np

from forehand.hrc.calibration.board import CharucoBoardSpec
from forehand.hrc.cell.camera import Camera


class BoardRenderer:
    """Renders ``spec``'s board as ``camera`` sees it, for any board pose in the world."""

    def __init__(
        self,
        camera: Camera,
        spec: CharucoBoardSpec,
        supersample: int = 3,
        pixels_per_metre: float = 6000.0,
        margin: float = 0.01,
        background: int = 70,
    ) -> None:
        if supersample < 1:
            raise ValueError(f"supersample must be >= 1, got {supersample}")
        self.camera, self.spec, self.supersample = camera, spec, supersample
        self.pixels_per_metre, self.margin, self.background = pixels_per_metre, margin, background
        self.texture = _texture(spec, pixels_per_metre, margin)
        self.origin, self.directions = camera.ray(_sample_pixels(camera, supersample))

    def render(
        self,
        board_to_world: np.ndarray,
        noise: float = 0.0,
        rng: np.random.Generator | None = None,
    ) -> np.ndarray:
        """(H, W) uint8 image of the board whose frame is ``board_to_world`` (4x4: board ->
        world), with Gaussian sensor noise of standard deviation ``noise`` grey levels."""
        import cv2

        height, width = self.camera.size
        S = self.supersample
        T = np.asarray(board_to_world, dtype=np.float64)
        board_xy = _ray_plane_board_xy(self.origin, self.directions, T)
        # board metres -> texture pixels in OpenCV's convention (pixel centres at integers)
        map_xy = ((board_xy + self.margin) * self.pixels_per_metre - 0.5).astype(np.float32)
        map_xy = np.where(np.isfinite(map_xy), map_xy, -1e6).astype(np.float32)
        samples = cv2.remap(
            self.texture,
            map_xy[..., 0].reshape(height, width * S * S),
            map_xy[..., 1].reshape(height, width * S * S),
            cv2.INTER_LINEAR,
            borderMode=cv2.BORDER_CONSTANT,
            borderValue=self.background,
        ).astype(np.float64)
        image = samples.reshape(height, width, S * S).mean(axis=-1)
        if noise > 0:
            rng = rng if rng is not None else np.random.default_rng(0)
            image = image + rng.normal(0.0, noise, image.shape)
        return np.clip(np.rint(image), 0, 255).astype(np.uint8)


def render_board(
    camera: Camera,
    spec: CharucoBoardSpec,
    board_to_world: np.ndarray,
    noise: float = 0.0,
    rng: np.random.Generator | None = None,
    supersample: int = 3,
) -> np.ndarray:
    """One image: see :meth:`BoardRenderer.render`."""
    return BoardRenderer(camera, spec, supersample).render(board_to_world, noise, rng)


def _texture(spec: CharucoBoardSpec, pixels_per_metre: float, margin: float) -> np.ndarray:
    """The board with a white ``margin``; texture pixel edges at whole multiples of the scale,
    so board point (x, y) is at texture coordinate ((x + margin) * ppm) in edge units."""
    width, height = spec.size
    margin_px = margin * pixels_per_metre
    squares = (width * pixels_per_metre, height * pixels_per_metre)
    if not all(abs(v - round(v)) < 1e-6 for v in (*squares, margin_px)):
        raise ValueError(
            "the renderer's pixels_per_metre must make the board and margin whole pixels"
        )
    size = (int(round(squares[0] + 2 * margin_px)), int(round(squares[1] + 2 * margin_px)))
    return spec.make_board().generateImage(size, marginSize=int(round(margin_px)), borderBits=1)


def _sample_pixels(camera: Camera, supersample: int) -> np.ndarray:
    """(H, W, S*S, 2) sample points in the camera module's pixel convention (centres at +0.5)."""
    height, width = camera.size
    offsets = (np.arange(supersample) + 0.5) / supersample
    du, dv = np.meshgrid(offsets, offsets)
    sub = np.stack([du.ravel(), dv.ravel()], axis=-1)  # (S*S, 2) within [0, 1)^2
    v, u = np.mgrid[0:height, 0:width]
    corner = np.stack([u, v], axis=-1).astype(np.float64)  # each pixel's top-left edge
    return corner[:, :, None, :] + sub[None, None]


def _ray_plane_board_xy(origin: np.ndarray, directions: np.ndarray, T: np.ndarray) -> np.ndarray:
    """(..., 2) board-frame x, y where the rays meet the board's z = 0 plane (NaN if they miss
    it: parallel, or the plane behind the camera)."""
    R, o = T[:3, :3], T[:3, 3]
    normal = R[:, 2]
    dn = directions @ normal
    with np.errstate(divide="ignore", invalid="ignore"):
        s = float((o - origin) @ normal) / dn
    s = np.where((np.abs(dn) > 1e-12) & (s > 0), s, np.nan)
    points = origin + directions * s[..., None]
    return ((points - o) @ R)[..., :2]
