"""A torch Dataset over FHP samples and their cut 60-frame clips.

One item is a dict (default ``DataLoader`` collation works on it):

- ``"video"``: float32 (3, T, S, S), normalised network input (T = ``sampler.num_frames``).
- ``"target"``: float32 (21,): hand centres in the pixels of the network input (in source
  pixels with ``labels_follow_pixels=False``), entry 20 the contact delay in frames.
- ``"mask"``: float32 (21,): 1 where the target exists.
- ``"affine"``: float64 (2, 3): source -> input pixel mapping applied to the labels, and
  ``"flipped"``: bool; :func:`~forehand.forecasting.transforms.labels_to_source` inverts them.
- ``"sample_id"``: str, ``"<clip_id>_<pre_45.frame - 1>"``.
- ``"frame_size"``: int64 (2,): (H, W) of the source clip.
- ``"frame_indices"``: int64 (T,): the clip frames used.
- ``"view"``: int, the temporal view; ``"crop"``: int, the spatial crop.

Train mode has one item per sample, with a fresh random draw of frames and augmentation at each
access from a generator seeded by ``(seed, epoch, index)``: a run is reproducible given its seed
and :meth:`FHPClipDataset.set_epoch`, whatever the number of DataLoader workers (call
``set_epoch`` before iterating; with ``persistent_workers`` the workers keep the epoch they
started with). Test mode has one item per (sample, temporal view, spatial crop), in that order,
so ``len = samples x sampler.num_views x crops``; ``transform`` is then one callable per crop
(e.g. :func:`~forehand.forecasting.transforms.test_transforms`).

Clips may differ in frame size: each keeps its own and the transform maps it to the fixed input
size. A clip is decoded only up to the last frame a view needs, by :func:`read_frames`, which
stays safe in forked DataLoader workers. Missing, short or undecodable clips are found at
construction (``check``) and skipped with a warning, or raise (``on_missing``).
"""

from __future__ import annotations

import warnings
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Literal

import numpy as np
import torch
from torch.utils.data import Dataset

from .annotations import FHPSample
from .sampling import ClipSampler
from .transforms import accepts_rng
from .video import ClipError, clip_info, read_clip

CheckLevel = Literal["none", "exists", "header", "decode"]
_SHOWN = 5  # sample ids named in a warning or an error


class MissingClipWarning(UserWarning):
    """Samples were left out because their clips are missing or unreadable."""


@dataclass(frozen=True)
class ClipReport:
    """Samples whose clips are missing, too short or undecodable; ``reasons`` says why."""

    missing: tuple[str, ...] = ()
    short: tuple[str, ...] = ()
    corrupt: tuple[str, ...] = ()
    reasons: dict[str, str] = field(default_factory=dict)

    @property
    def bad(self) -> frozenset[str]:
        return frozenset(self.missing + self.short + self.corrupt)

    @property
    def ok(self) -> bool:
        return not self.bad

    def summary(self, shown: int = _SHOWN) -> str:
        ids = [*self.missing, *self.short, *self.corrupt]
        named = "; ".join(f"{sid} ({self.reasons[sid]})" for sid in ids[:shown])
        more = f"; and {len(ids) - shown} more" if len(ids) > shown else ""
        return (
            f"{len(self.missing)} missing, {len(self.short)} short, {len(self.corrupt)} corrupt: "
            f"{named}{more}"
        )


def check_clips(
    samples: Sequence[FHPSample],
    video_dir: str | Path,
    clip_frames: int,
    level: CheckLevel = "header",
) -> ClipReport:
    """Find the samples whose clip under ``video_dir`` cannot serve ``clip_frames`` frames.

    ``"exists"`` only looks for the file; ``"header"`` also opens it and reads its frame count;
    ``"decode"`` decodes the frames (slow, finds damage past the header).
    """
    if level not in ("none", "exists", "header", "decode"):
        raise ValueError(f"level must be none, exists, header or decode, got {level!r}")
    found: dict[str, list[str]] = {"missing": [], "short": [], "corrupt": []}
    reasons: dict[str, str] = {}
    for sample in samples if level != "none" else ():
        kind, reason = _check_clip(Path(video_dir) / sample.clip_name, clip_frames, level)
        if kind is not None:
            found[kind].append(sample.sample_id)
            reasons[sample.sample_id] = reason
    return ClipReport(*(tuple(found[k]) for k in ("missing", "short", "corrupt")), reasons)


def _check_clip(path: Path, clip_frames: int, level: str) -> tuple[str | None, str]:
    if not path.is_file():
        return "missing", f"{path.name} not found"
    if level == "exists":
        return None, ""
    try:
        count = clip_info(path)[0]
    except ClipError as error:
        return "corrupt", str(error)
    if count < clip_frames:
        return "short", f"{path.name} has {count} frames, {clip_frames} needed"
    if level == "decode":
        try:
            read_frames(path, clip_frames)
        except ClipError as error:
            return "corrupt", str(error)
    return None, ""


class FHPClipDataset(Dataset):
    """FHP samples as network-ready clips; see the module docstring for the item keys."""

    def __init__(
        self,
        samples: Sequence[FHPSample],
        video_dir: str | Path,
        sampler: ClipSampler,
        transform: Callable[..., dict] | Sequence[Callable[..., dict]],
        train: bool,
        seed: int = 0,
        on_missing: Literal["skip", "error"] = "skip",
        check: CheckLevel = "header",
    ) -> None:
        if on_missing not in ("skip", "error"):
            raise ValueError(f"on_missing must be 'skip' or 'error', got {on_missing!r}")
        self.video_dir = Path(video_dir)
        self.sampler = sampler
        self.train = bool(train)
        self.seed = int(seed)
        self.epoch = 0
        self.transforms = _transform_list(transform, self.train)
        self._with_rng = [accepts_rng(t) for t in self.transforms]
        self.samples = self._usable(tuple(samples), on_missing, check)

    def _usable(
        self, samples: tuple[FHPSample, ...], on_missing: str, check: CheckLevel
    ) -> tuple[FHPSample, ...]:
        report = check_clips(samples, self.video_dir, self.sampler.clip_frames, check)
        if report.ok:
            return samples
        message = (
            f"{len(report.bad)} of {len(samples)} samples have unusable clips under "
            f"{self.video_dir}: {report.summary()}"
        )
        if on_missing == "error":
            raise ClipError(message)
        warnings.warn(f"FHPClipDataset: skipping {message}", MissingClipWarning, stacklevel=3)
        return tuple(s for s in samples if s.sample_id not in report.bad)

    @property
    def num_views(self) -> int:
        """Temporal views per sample in test mode (one random view per access in train mode)."""
        return 1 if self.train else self.sampler.num_views

    @property
    def num_crops(self) -> int:
        return len(self.transforms)

    def set_epoch(self, epoch: int) -> None:
        """Choose the epoch whose random draws the next accesses make."""
        self.epoch = int(epoch)

    def check_clips(self, level: CheckLevel = "header") -> ClipReport:
        """Report this dataset's samples whose clips are missing, short or corrupt."""
        return check_clips(self.samples, self.video_dir, self.sampler.clip_frames, level)

    def __len__(self) -> int:
        return len(self.samples) * self.num_views * self.num_crops

    def locate(self, index: int) -> tuple[int, int, int]:
        """``(sample index, temporal view, spatial crop)`` of item ``index``."""
        if not 0 <= index < len(self):
            raise IndexError(f"index {index} out of range for {len(self)} items")
        sample_index, rest = divmod(index, self.num_views * self.num_crops)
        view, crop = divmod(rest, self.num_crops)
        return sample_index, view, crop

    def __getitem__(self, index: int) -> dict:
        sample_index, view, crop = self.locate(int(index))
        sample = self.samples[sample_index]
        rng = np.random.default_rng([self.seed, self.epoch, int(index)])
        if self.train and self.sampler.num_views > 1:
            view = int(rng.integers(self.sampler.num_views))
        indices = self._frame_indices(view, rng)
        frames = self._read(sample, int(indices.max()) + 1)
        item = {
            "video": torch.from_numpy(frames[indices]),
            "target": sample.target.copy(),
            "mask": sample.mask.copy(),
            "sample_id": sample.sample_id,
            "frame_size": torch.tensor(frames.shape[1:3], dtype=torch.int64),
            "frame_indices": torch.from_numpy(indices),
            "view": view,
            "crop": crop,
        }
        transform = self.transforms[crop]
        return transform(item, rng) if self._with_rng[crop] else transform(item)

    def _frame_indices(self, view: int, rng: np.random.Generator) -> np.ndarray:
        indices = np.asarray(self.sampler(view, rng), dtype=np.int64)
        clip_frames = self.sampler.clip_frames
        if indices.ndim != 1 or indices.size == 0 or indices.min() < 0:
            raise ValueError(f"sampler returned invalid frame indices {indices.tolist()}")
        if indices.max() >= clip_frames:
            raise ValueError(f"sampler returned index {indices.max()} >= clip_frames {clip_frames}")
        return indices

    def _read(self, sample: FHPSample, num_frames: int) -> np.ndarray:
        try:
            return read_frames(self.video_dir / sample.clip_name, num_frames)
        except ClipError as error:
            raise ClipError(f"sample {sample.sample_id}: {error}") from None


def read_frames(path: Path, num_frames: int) -> np.ndarray:
    """The first ``num_frames`` frames, uint8 (T, H, W, 3) RGB (fork-safe: see ``read_clip``)."""
    return read_clip(path, num_frames=num_frames)


def _transform_list(
    transform: Callable[..., dict] | Sequence[Callable[..., dict]], train: bool
) -> list[Callable[..., dict]]:
    transforms = list(transform) if isinstance(transform, Sequence) else [transform]
    if not transforms or not all(callable(t) for t in transforms):
        raise ValueError("transform must be a callable or a non-empty sequence of callables")
    if train and len(transforms) != 1:
        raise ValueError(f"train mode takes one transform, got {len(transforms)} (one per crop)")
    return transforms
