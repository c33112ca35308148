"""Label-consistent transforms for FHP clips: one affine resampling moves pixels and hand labels.

Pixels and labels share the convention of :mod:`forehand.forecasting.geometry`: pixel (column
``i``, row ``j``) covers ``[i, i + 1) x [j, j + 1)``, its centre is ``(i + 0.5, j + 0.5)``.
Every geometric op (random resized crop, short-side resize + left/centre/right crop, horizontal
flip, RandAugment-style rotation/shear/translation) is one affine matrix; a clip's ops are
composed and the frames resampled once. The hand labels (entries 0..19 of the 21-vector) move
with the same matrix; a flip also swaps the left and right entries (4k, 4k+1 <-> 4k+2, 4k+3)
and their masks. Missing labels (mask 0) stay 0. The contact delay (entry 20) never changes. A
label that lands outside the output frame keeps its value and mask (the metric still scores
it) unless ``drop_outside``.

Samples are dicts; each step is a ``(sample, rng) -> sample`` callable (pytorchvideo style) over
the functional core in :mod:`~forehand.forecasting.geometry` and the photometric functions here.
Input keys: ``"video"`` uint8 (T, H, W, 3) RGB (numpy or torch), ``"target"`` and ``"mask"``
(21,) in source pixels. Output: ``"video"`` float32 (3, T, S, S) normalised,
``"target"``/``"mask"`` float32 tensors (21,) in input pixels, ``"affine"`` float64 tensor
(2, 3) and ``"flipped"`` bool: the mapping applied to the *labels*, which
:func:`labels_to_source` inverts. With ``labels_follow_pixels=False`` (the public code's quirk:
pixels move, labels stay in source pixels) ``"affine"`` is the identity and ``"flipped"``
False, so the same evaluation code is right in both modes. Other keys pass through.

Random steps draw only from the ``rng`` they are handed (a numpy Generator), never from global
state, so a seeded generator reproduces a sample exactly.
"""

from __future__ import annotations

import inspect
import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import asdict, dataclass
from typing import Any, Protocol

import numpy as np
import torch

from .geometry import (
    crop_resize_matrix,
    flip_matrix,
    labels_to_source,
    random_geometric_matrix,
    random_resized_crop_box,
    short_side_crop_matrix,
    transform_labels,
    warp_video,
)

__all__ = [
    "IMAGENET_MEAN",
    "IMAGENET_STD",
    "AffineWarp",
    "ColorJitter",
    "Compose",
    "Normalize",
    "RandomErase",
    "TestGeometry",
    "TrainGeometry",
    "TransformConfig",
    "labels_to_source",
    "test_transform",
    "test_transforms",
    "train_transform",
]

IMAGENET_MEAN: tuple[float, float, float] = (0.485, 0.456, 0.406)
IMAGENET_STD: tuple[float, float, float] = (0.229, 0.224, 0.225)
ERASE_AREA = (0.02, 1.0 / 3.0)  # random erasing, as timm / the public code
ERASE_LOG_ASPECT = (math.log(0.3), math.log(1.0 / 0.3))


@dataclass(frozen=True)
class TransformConfig:
    """Input geometry and augmentation; the defaults are the public UniFormer FHP recipe."""

    input_size: int = 320  # square network input, pixels
    short_side: int = 320  # test: resize the short side to this, then crop input_size
    train_scale: tuple[float, float] = (0.9, 1.0)  # random resized crop: area fraction
    train_ratio: tuple[float, float] = (3.0 / 4.0, 4.0 / 3.0)  # and its aspect (w / h) range
    flip_prob: float = 0.0  # the public UniFormer code did not flip; the I3D baseline did
    rotate_degrees: float = 0.0  # uniform in [-r, r] about the centre
    shear_degrees: float = 0.0  # x and y shear angles, each uniform in [-s, s]
    translate_fraction: float = 0.0  # x and y shifts, each uniform in [-f, f] x input_size
    color_jitter: float = 0.0  # brightness, contrast, saturation factors in [1 - j, 1 + j]
    erase_prob: float = 0.25  # random erasing after normalisation (public code: 0.25)
    labels_follow_pixels: bool = True  # False: the public code's quirk
    drop_outside: bool = False  # mask out labels that leave the output frame
    test_crops: int = 1  # 1 = centre; 3 = left/centre/right (top/centre/bottom) on the long side
    mean: tuple[float, float, float] = IMAGENET_MEAN
    std: tuple[float, float, float] = IMAGENET_STD

    def __post_init__(self) -> None:
        _positive_int(self.input_size, "input_size")
        _positive_int(self.short_side, "short_side")
        if self.short_side < self.input_size:
            raise ValueError(
                f"short_side ({self.short_side}) must be at least input_size ({self.input_size})"
            )
        _range_pair(self.train_scale, "train_scale", 0.0, 1.0)
        _range_pair(self.train_ratio, "train_ratio", 0.0, math.inf)
        _in_range(self.flip_prob, "flip_prob", 0.0, 1.0)
        _in_range(self.rotate_degrees, "rotate_degrees", 0.0, 180.0)
        _in_range(self.shear_degrees, "shear_degrees", 0.0, 45.0)
        _in_range(self.translate_fraction, "translate_fraction", 0.0, 0.5)
        _in_range(self.color_jitter, "color_jitter", 0.0, 1.0)
        _in_range(self.erase_prob, "erase_prob", 0.0, 1.0)
        if self.test_crops not in (1, 3):
            raise ValueError(f"test_crops must be 1 or 3, got {self.test_crops!r}")
        if len(self.mean) != 3 or len(self.std) != 3:
            raise ValueError(f"mean and std must have 3 entries, got {self.mean}, {self.std}")
        if not all(s > 0 for s in self.std):
            raise ValueError(f"std must be positive, got {self.std}")

    @classmethod
    def from_dict(cls, values: Mapping[str, Any]) -> TransformConfig:
        """Build from a (TOML) table; unknown keys raise naming them, lists become tuples."""
        unknown = sorted(set(values) - set(cls.__dataclass_fields__))
        if unknown:
            raise ValueError(
                f"unknown TransformConfig keys: {', '.join(unknown)} "
                f"(known: {', '.join(cls.__dataclass_fields__)})"
            )
        return cls(**{k: tuple(v) if isinstance(v, list) else v for k, v in values.items()})

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)


def _positive_int(value: Any, name: str) -> None:
    if isinstance(value, bool) or not isinstance(value, int) or value < 1:
        raise ValueError(f"{name} must be a positive integer, got {value!r}")


def _in_range(value: Any, name: str, low: float, high: float) -> None:
    if isinstance(value, bool) or not isinstance(value, int | float) or not low <= value <= high:
        raise ValueError(f"{name} must be a number in [{low}, {high}], got {value!r}")


def _range_pair(value: Any, name: str, low: float, high: float) -> None:
    if not isinstance(value, tuple) or len(value) != 2 or not low < value[0] <= value[1] <= high:
        raise ValueError(f"{name} must be (lo, hi) with {low} < lo <= hi <= {high}, got {value!r}")


# ---------------------------------------------------------------------------------------------
# Photometry.


def _grayscale(video: torch.Tensor) -> torch.Tensor:
    """(3, T, H, W) -> (1, T, H, W) luma (ITU-R 601, as torchvision)."""
    weights = torch.tensor([0.299, 0.587, 0.114], dtype=video.dtype).view(3, 1, 1, 1)
    return (video * weights).sum(dim=0, keepdim=True)


def adjust_brightness(video: torch.Tensor, factor: float) -> torch.Tensor:
    return (video * factor).clamp(0.0, 1.0)


def adjust_contrast(video: torch.Tensor, factor: float) -> torch.Tensor:
    """Blend each frame with its mean grey level."""
    mean = _grayscale(video).mean(dim=(-2, -1), keepdim=True)
    return (factor * video + (1.0 - factor) * mean).clamp(0.0, 1.0)


def adjust_saturation(video: torch.Tensor, factor: float) -> torch.Tensor:
    """Blend each pixel with its grey level."""
    return (factor * video + (1.0 - factor) * _grayscale(video)).clamp(0.0, 1.0)


def normalize(video: torch.Tensor, mean: Sequence[float], std: Sequence[float]) -> torch.Tensor:
    """Per-channel ``(x - mean) / std`` of (3, T, H, W)."""
    mean_t = torch.tensor(mean, dtype=video.dtype).view(3, 1, 1, 1)
    std_t = torch.tensor(std, dtype=video.dtype).view(3, 1, 1, 1)
    return video.sub(mean_t).div_(std_t)


def random_erase(video: torch.Tensor, rng: np.random.Generator) -> torch.Tensor:
    """Replace one random box (the same in every frame) with standard normal noise.

    timm's RandomErasing in "pixel" mode: area 2%..33% of the frame, aspect 0.3..3.3, ten tries.
    """
    video = video.clone()
    _, frames, height, width = video.shape
    for _ in range(10):
        area = height * width * rng.uniform(*ERASE_AREA)
        aspect = math.exp(rng.uniform(*ERASE_LOG_ASPECT))
        h = int(round(math.sqrt(area * aspect)))
        w = int(round(math.sqrt(area / aspect)))
        if w < width and h < height:
            top = int(rng.integers(0, height - h + 1))
            left = int(rng.integers(0, width - w + 1))
            noise = rng.standard_normal((3, frames, h, w)).astype(np.float32)
            video[:, :, top : top + h, left : left + w] = torch.from_numpy(noise)
            break
    return video


# ---------------------------------------------------------------------------------------------
# Dict -> dict steps.


class SampleTransform(Protocol):
    def __call__(self, sample: dict, rng: np.random.Generator | None = None) -> dict: ...


class Geometry(Protocol):
    """``(frame_size (H, W), rng) -> (matrix 3x3 source -> output, flipped)``."""

    def __call__(
        self, frame_size: tuple[int, int], rng: np.random.Generator | None
    ) -> tuple[np.ndarray, bool]: ...


@dataclass(frozen=True)
class TrainGeometry:
    """Random resized crop to ``size``, optional flip, optional rotate/shear/translate."""

    size: int
    scale: tuple[float, float] = (0.9, 1.0)
    ratio: tuple[float, float] = (3.0 / 4.0, 4.0 / 3.0)
    flip_prob: float = 0.0
    rotate_degrees: float = 0.0
    shear_degrees: float = 0.0
    translate_fraction: float = 0.0

    def __call__(
        self, frame_size: tuple[int, int], rng: np.random.Generator | None
    ) -> tuple[np.ndarray, bool]:
        if rng is None:
            raise ValueError("TrainGeometry is random: pass a numpy Generator as rng")
        box = random_resized_crop_box(frame_size, self.scale, self.ratio, rng)
        matrix = crop_resize_matrix(box, (self.size, self.size))
        flipped = bool(self.flip_prob > 0 and rng.random() < self.flip_prob)
        if flipped:
            matrix = flip_matrix(self.size) @ matrix
        if self.rotate_degrees or self.shear_degrees or self.translate_fraction:
            extra = random_geometric_matrix(
                self.size, self.rotate_degrees, self.shear_degrees, self.translate_fraction, rng
            )
            matrix = extra @ matrix
        return matrix, flipped


@dataclass(frozen=True)
class TestGeometry:
    """Short side to ``short_side``, then the left/centre/right crop ``position`` of ``size``."""

    __test__ = False  # not a pytest test class

    size: int
    short_side: int
    position: int = 1

    def __call__(
        self, frame_size: tuple[int, int], rng: np.random.Generator | None = None
    ) -> tuple[np.ndarray, bool]:
        matrix = short_side_crop_matrix(frame_size, self.short_side, self.size, self.position)
        return matrix, False


@dataclass(frozen=True)
class AffineWarp:
    """Resample ``"video"`` through the geometry's matrix; move ``"target"`` with it."""

    geometry: Geometry
    size: int
    labels_follow_pixels: bool = True
    drop_outside: bool = False

    def __call__(self, sample: dict, rng: np.random.Generator | None = None) -> dict:
        video = sample["video"]
        matrix, flipped = self.geometry(tuple(video.shape[1:3]), rng)
        out = dict(sample)
        out["video"] = warp_video(video, matrix, (self.size, self.size))
        if self.labels_follow_pixels:
            target, mask = transform_labels(
                sample["target"],
                sample["mask"],
                matrix,
                flipped,
                (self.size,) * 2,
                self.drop_outside,
            )
        else:  # quirk: labels stay in source pixels, so their mapping is the identity
            target = np.array(sample["target"], dtype=np.float32)
            mask = np.array(sample["mask"], dtype=np.float32)
            matrix, flipped = np.eye(3), False
        out["target"], out["mask"] = torch.from_numpy(target), torch.from_numpy(mask)
        out["affine"] = torch.from_numpy(np.ascontiguousarray(matrix[:2], dtype=np.float64))
        out["flipped"] = bool(flipped)
        return out


@dataclass(frozen=True)
class ColorJitter:
    """Brightness, contrast, saturation factors each uniform in [1 - s, 1 + s], per clip."""

    strength: float

    def __call__(self, sample: dict, rng: np.random.Generator | None = None) -> dict:
        if self.strength <= 0:
            return sample
        if rng is None:
            raise ValueError("ColorJitter is random: pass a numpy Generator as rng")
        low, high = max(0.0, 1.0 - self.strength), 1.0 + self.strength
        video = sample["video"]
        for adjust in (adjust_brightness, adjust_contrast, adjust_saturation):
            video = adjust(video, float(rng.uniform(low, high)))
        return {**sample, "video": video}


@dataclass(frozen=True)
class Normalize:
    mean: tuple[float, float, float] = IMAGENET_MEAN
    std: tuple[float, float, float] = IMAGENET_STD

    def __call__(self, sample: dict, rng: np.random.Generator | None = None) -> dict:
        return {**sample, "video": normalize(sample["video"], self.mean, self.std)}


@dataclass(frozen=True)
class RandomErase:
    """With probability ``prob``, :func:`random_erase` the (normalised) video."""

    prob: float = 0.25

    def __call__(self, sample: dict, rng: np.random.Generator | None = None) -> dict:
        if self.prob <= 0:
            return sample
        if rng is None:
            raise ValueError("RandomErase is random: pass a numpy Generator as rng")
        if rng.random() >= self.prob:
            return sample
        return {**sample, "video": random_erase(sample["video"], rng)}


@dataclass(frozen=True)
class Compose:
    """Apply steps in order, handing each the same generator.

    Without ``rng`` a fresh, unseeded generator is used (not reproducible): pass one.
    """

    steps: tuple[SampleTransform, ...]

    def __call__(self, sample: dict, rng: np.random.Generator | None = None) -> dict:
        rng = np.random.default_rng() if rng is None else rng
        for step in self.steps:
            sample = step(sample, rng)
        return sample


def train_transform(config: TransformConfig) -> Compose:
    """Random resized crop (+ flip, rotate, shear, shift), colour jitter, normalise, erase."""
    geometry = TrainGeometry(
        size=config.input_size,
        scale=config.train_scale,
        ratio=config.train_ratio,
        flip_prob=config.flip_prob,
        rotate_degrees=config.rotate_degrees,
        shear_degrees=config.shear_degrees,
        translate_fraction=config.translate_fraction,
    )
    return Compose(
        (
            _warp(geometry, config),
            ColorJitter(config.color_jitter),
            Normalize(config.mean, config.std),
            RandomErase(config.erase_prob),
        )
    )


def test_transform(config: TransformConfig, crop_index: int = 0) -> Compose:
    """Short side to ``config.short_side``, crop ``crop_index`` of ``config.test_crops``, normalise.

    With one crop it is the centre crop; with three, 0/1/2 = left (top), centre, right (bottom).
    """
    if not 0 <= crop_index < config.test_crops:
        raise ValueError(f"crop_index must be in 0 .. {config.test_crops - 1}, got {crop_index}")
    position = 1 if config.test_crops == 1 else crop_index
    geometry = TestGeometry(config.input_size, config.short_side, position)
    return Compose((_warp(geometry, config), Normalize(config.mean, config.std)))


test_transform.__test__ = False  # type: ignore[attr-defined]  # not a pytest test


def test_transforms(config: TransformConfig) -> list[Compose]:
    """One :func:`test_transform` per spatial crop, for :class:`FHPClipDataset` test mode."""
    return [test_transform(config, i) for i in range(config.test_crops)]


test_transforms.__test__ = False  # type: ignore[attr-defined]


def _warp(geometry: Geometry, config: TransformConfig) -> AffineWarp:
    return AffineWarp(geometry, config.input_size, config.labels_follow_pixels, config.drop_outside)


def accepts_rng(transform: Callable[..., Any]) -> bool:
    """Whether ``transform`` takes an ``rng`` argument (else it is called with the sample only)."""
    try:
        return "rng" in inspect.signature(transform).parameters
    except (TypeError, ValueError):
        return False
