"""Pixel geometry shared by frames and hand labels: affine matrices, one-pass warping, labels.

Pixel convention. Frames and labels share one continuous coordinate system in which pixel
(column ``i``, row ``j``) covers the square ``[i, i + 1) x [j, j + 1)``, so its centre is at
``(i + 0.5, j + 0.5)`` and a frame spans ``[0, W] x [0, H]``. In this system resizing a frame by
``s`` is exactly ``x' = s x`` and a horizontal flip is exactly ``x' = W - x``; it is the convention
of ``affine_grid`` / ``grid_sample`` / ``interpolate`` with ``align_corners=False``. The Ego4D hand
centres are read as points of this system (a label of ``(10.5, 20.5)`` lies at the centre of
pixel column 10, row 20).

Every geometric op is a 3x3 homogeneous float64 matrix mapping source pixel coordinates to
output pixel coordinates; ops compose by matrix product (the later op on the left).
:func:`warp_video` resamples frames through a matrix once (bilinear ``grid_sample``), first
shrinking with an antialiased ``interpolate`` where the matrix shrinks an axis below
:data:`ANTIALIAS_BELOW` (that resize is folded into the matrix, so labels stay exact).
:func:`transform_labels` moves the hand labels with the same matrix and :func:`labels_to_source`
maps predictions back.
"""

from __future__ import annotations

import math

import numpy as np
import torch
import torch.nn.functional as F

from .fhp_format import NUM_COORDINATES, NUM_TARGETS

ANTIALIAS_BELOW = 0.75  # pre-resize (antialiased) where the matrix shrinks an axis below this
_HAND_SWAP = np.array(
    [4 * k + i for k in range(5) for i in (2, 3, 0, 1)] + [20], dtype=np.int64
)  # entry permutation that swaps left and right hands, contact delay unchanged


# ---------------------------------------------------------------------------------------------
# Affine matrices: 3x3 float64, source pixel coordinates -> output pixel coordinates.


def scale_matrix(sx: float, sy: float) -> np.ndarray:
    return np.array([[sx, 0.0, 0.0], [0.0, sy, 0.0], [0.0, 0.0, 1.0]])


def translate_matrix(tx: float, ty: float) -> np.ndarray:
    return np.array([[1.0, 0.0, tx], [0.0, 1.0, ty], [0.0, 0.0, 1.0]])


def flip_matrix(width: float) -> np.ndarray:
    """Horizontal flip of a frame ``width`` wide: ``x' = width - x``."""
    return np.array([[-1.0, 0.0, width], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]])


def crop_resize_matrix(box: tuple[float, float, float, float], size: tuple[int, int]) -> np.ndarray:
    """Map the source box ``(x0, y0, w, h)`` onto an output of ``size = (height, width)``."""
    x0, y0, w, h = box
    return scale_matrix(size[1] / w, size[0] / h) @ translate_matrix(-x0, -y0)


def short_side_crop_matrix(
    frame_size: tuple[int, int], short_side: int, size: int, position: int = 1
) -> np.ndarray:
    """Resize the short side to ``short_side`` then crop ``size`` (public SlowFast rounding).

    ``position`` 0, 1, 2 = left/top, centre, right/bottom along the long side.
    """
    height, width = frame_size
    if width < height:
        new_w, new_h = short_side, int(math.floor(height / width * short_side))
    else:
        new_w, new_h = int(math.floor(width / height * short_side)), short_side
    x0, y0 = math.ceil((new_w - size) / 2), math.ceil((new_h - size) / 2)
    if position in (0, 2):
        if new_h > new_w:
            y0 = 0 if position == 0 else new_h - size
        else:
            x0 = 0 if position == 0 else new_w - size
    return translate_matrix(-x0, -y0) @ scale_matrix(new_w / width, new_h / height)


def random_resized_crop_box(
    frame_size: tuple[int, int],
    scale: tuple[float, float],
    ratio: tuple[float, float],
    rng: np.random.Generator,
) -> tuple[int, int, int, int]:
    """``(x0, y0, w, h)`` as torchvision's RandomResizedCrop: 10 tries, then a centre crop."""
    height, width = frame_size
    area = height * width
    log_ratio = (math.log(ratio[0]), math.log(ratio[1]))
    for _ in range(10):
        target_area = area * rng.uniform(*scale)
        aspect = math.exp(rng.uniform(*log_ratio))
        w = int(round(math.sqrt(target_area * aspect)))
        h = int(round(math.sqrt(target_area / aspect)))
        if 0 < w <= width and 0 < h <= height:
            return int(rng.integers(0, width - w + 1)), int(rng.integers(0, height - h + 1)), w, h
    in_ratio = width / height
    w, h = width, height
    if in_ratio < ratio[0]:
        h = int(round(width / ratio[0]))
    elif in_ratio > ratio[1]:
        w = int(round(height * ratio[1]))
    return (width - w) // 2, (height - h) // 2, w, h


def random_geometric_matrix(
    size: int,
    rotate_degrees: float,
    shear_degrees: float,
    translate_fraction: float,
    rng: np.random.Generator,
) -> np.ndarray:
    """RandAugment's geometric ops on the output frame: rotate, shear about the centre, shift."""
    angle = math.radians(rng.uniform(-rotate_degrees, rotate_degrees))
    shear_x, shear_y = np.radians(rng.uniform(-shear_degrees, shear_degrees, size=2))
    shift = rng.uniform(-translate_fraction, translate_fraction, size=2) * size
    cos, sin = math.cos(angle), math.sin(angle)
    rotation = np.array([[cos, -sin, 0.0], [sin, cos, 0.0], [0.0, 0.0, 1.0]])
    shear = np.array([[1.0, math.tan(shear_x), 0.0], [math.tan(shear_y), 1.0, 0.0], [0, 0, 1.0]])
    centre = size / 2.0
    return (
        translate_matrix(centre + shift[0], centre + shift[1])
        @ rotation
        @ shear
        @ translate_matrix(-centre, -centre)
    )


# ---------------------------------------------------------------------------------------------
# Pixels and labels.


def warp_video(
    video: np.ndarray | torch.Tensor,
    matrix: np.ndarray,
    size: tuple[int, int],
    antialias_below: float = ANTIALIAS_BELOW,
) -> torch.Tensor:
    """Resample (T, H, W, 3) frames through ``matrix`` into float32 (3, T, h, w) in [0, 1].

    uint8 frames are scaled by 1/255; float frames are taken to be in [0, 1] already. Output
    pixels that map outside the source are 0.
    """
    frames = torch.as_tensor(video)
    if frames.ndim != 4 or frames.shape[-1] != 3:
        raise ValueError(f"video must be (T, H, W, 3), got shape {tuple(frames.shape)}")
    matrix = np.asarray(matrix, dtype=np.float64)
    out_h, out_w = size
    frames, matrix = _crop_to_support(frames, matrix, size)
    if frames is None:  # the output frame sees none of the source
        return torch.zeros(3, video.shape[0], out_h, out_w)
    frames = frames.permute(0, 3, 1, 2)  # (T, 3, h, w)
    frames = frames.float().div_(255.0) if frames.dtype == torch.uint8 else frames.float()
    frames, matrix = _antialias_resize(frames, matrix, antialias_below)
    theta = _normalised_theta(matrix, tuple(frames.shape[-2:]), size)
    grid = F.affine_grid(theta[None], [1, 3, out_h, out_w], align_corners=False)
    out = F.grid_sample(
        frames,
        grid.expand(frames.shape[0], -1, -1, -1),
        mode="bilinear",
        padding_mode="zeros",
        align_corners=False,
    )
    return out.permute(1, 0, 2, 3).contiguous()  # (3, T, h, w)


def _crop_to_support(
    frames: torch.Tensor, matrix: np.ndarray, size: tuple[int, int]
) -> tuple[torch.Tensor | None, np.ndarray]:
    """Cut the source to the part the output sees (plus a filter margin); fold the shift in."""
    height, width = frames.shape[1:3]
    out_h, out_w = size
    corners = np.array([[0, 0, 1], [out_w, 0, 1], [0, out_h, 1], [out_w, out_h, 1]], float)
    source = corners @ np.linalg.inv(matrix).T
    margin = 2 + math.ceil(1.0 / max(min(_axis_scales(matrix)), 1e-6))
    x0 = max(0, math.floor(source[:, 0].min()) - margin)
    y0 = max(0, math.floor(source[:, 1].min()) - margin)
    x1 = min(width, math.ceil(source[:, 0].max()) + margin)
    y1 = min(height, math.ceil(source[:, 1].max()) + margin)
    if x1 <= x0 or y1 <= y0:
        return None, matrix
    return frames[:, y0:y1, x0:x1], matrix @ translate_matrix(x0, y0)


def _axis_scales(matrix: np.ndarray) -> tuple[float, float]:
    """How long a unit source step along x and along y becomes in the output."""
    return float(np.hypot(*matrix[:2, 0])), float(np.hypot(*matrix[:2, 1]))


def _antialias_resize(
    frames: torch.Tensor, matrix: np.ndarray, antialias_below: float
) -> tuple[torch.Tensor, np.ndarray]:
    """Shrink (T, 3, h, w) frames near the output scale with an antialiased filter."""
    height, width = frames.shape[-2:]
    scale_x, scale_y = _axis_scales(matrix)
    new_w = max(1, round(width * scale_x)) if scale_x < antialias_below else width
    new_h = max(1, round(height * scale_y)) if scale_y < antialias_below else height
    if (new_h, new_w) == (height, width):
        return frames, matrix
    frames = F.interpolate(
        frames, size=(new_h, new_w), mode="bilinear", antialias=True, align_corners=False
    )
    return frames, matrix @ scale_matrix(width / new_w, height / new_h)


def _normalised_theta(
    matrix: np.ndarray, source_size: tuple[int, int], size: tuple[int, int]
) -> torch.Tensor:
    """``affine_grid``'s theta: output [-1, 1] coordinates -> source [-1, 1] coordinates."""

    def to_normalised(height: int, width: int) -> np.ndarray:
        return np.array([[2.0 / width, 0.0, -1.0], [0.0, 2.0 / height, -1.0], [0.0, 0.0, 1.0]])

    theta = (
        to_normalised(*source_size) @ np.linalg.inv(matrix) @ np.linalg.inv(to_normalised(*size))
    )
    return torch.from_numpy(theta[:2]).float()


def swap_hands(values: np.ndarray | torch.Tensor) -> np.ndarray | torch.Tensor:
    """Swap left- and right-hand entries along the last axis of (..., 21) values."""
    if isinstance(values, torch.Tensor):
        return values[..., torch.from_numpy(_HAND_SWAP).to(values.device)]
    return np.asarray(values)[..., _HAND_SWAP]


def transform_labels(
    target: np.ndarray | torch.Tensor,
    mask: np.ndarray | torch.Tensor,
    matrix: np.ndarray,
    flipped: bool,
    size: tuple[int, int],
    drop_outside: bool = False,
) -> tuple[np.ndarray, np.ndarray]:
    """Move the hand labels of one sample with ``matrix``; swap hands if ``flipped``.

    Returns float32 ``(target, mask)``. Masked-out entries keep their value; entry 20 is
    untouched. With ``drop_outside`` a label outside ``[0, w) x [0, h)`` gets target 0, mask 0.
    """
    target = np.array(target, dtype=np.float64).reshape(NUM_TARGETS)
    mask = np.array(mask, dtype=np.float32).reshape(NUM_TARGETS)
    matrix = np.asarray(matrix, dtype=np.float64)
    points = target[:NUM_COORDINATES].reshape(-1, 2)
    valid = mask[:NUM_COORDINATES].reshape(-1, 2)[:, 0] > 0
    moved = points @ matrix[:2, :2].T + matrix[:2, 2]
    points = np.where(valid[:, None], moved, points)
    if drop_outside:
        inside = (
            (points[:, 0] >= 0)
            & (points[:, 0] < size[1])
            & (points[:, 1] >= 0)
            & (points[:, 1] < size[0])
        )
        dropped = valid & ~inside
        points[dropped] = 0.0
        mask[:NUM_COORDINATES].reshape(-1, 2)[dropped] = 0.0
    target[:NUM_COORDINATES] = points.reshape(-1)
    if flipped:
        target, mask = swap_hands(target), swap_hands(mask)
    return target.astype(np.float32), mask.astype(np.float32)


def labels_to_source(
    regression: np.ndarray | torch.Tensor,
    affine: np.ndarray | torch.Tensor,
    flipped: bool | np.ndarray | torch.Tensor,
) -> np.ndarray | torch.Tensor:
    """Map (B, 21) or (21,) values from input pixels back to source pixels.

    ``affine`` (B, 2, 3) or (2, 3) and ``flipped`` (B,) or a bool are the sample's recorded
    ``"affine"`` and ``"flipped"``. Hands are swapped back where flipped; entry 20 is untouched.
    Returns the type, shape and dtype of ``regression``; computed in float64.
    """
    is_numpy = not isinstance(regression, torch.Tensor)
    values = torch.as_tensor(np.asarray(regression) if is_numpy else regression)
    batch = values.reshape(-1, NUM_TARGETS).double()
    matrix = torch.as_tensor(affine).to(batch.device, torch.float64).reshape(-1, 2, 3)
    flips = torch.as_tensor(flipped, device=batch.device).reshape(-1).bool()
    batch = torch.where(flips[:, None], swap_hands(batch), batch)
    points = batch[:, :NUM_COORDINATES].reshape(batch.shape[0], -1, 2)  # (B, 10, 2)
    inverse = torch.linalg.inv(matrix[:, :, :2])  # (B, 2, 2)
    source = (points - matrix[:, None, :, 2]) @ inverse.transpose(1, 2)
    out = torch.cat([source.reshape(batch.shape[0], -1), batch[:, NUM_COORDINATES:]], dim=1)
    out = out.to(values.dtype).reshape(values.shape)
    return out.numpy() if is_numpy else out
