"""Clip samplers: which frames of the observed 60-frame clip the network sees.

A sampler is a small object, kept apart from the dataset (as in pytorchvideo): called with a
temporal view index and a random generator it returns ``num_frames`` frame indices into the
clip, in increasing order. The two below are exactly the public FHP code's sampling:

- :class:`TSNSampler` (training): the clip is cut into ``num_frames`` segments of
  ``L = clip_frames // num_frames`` frames and one frame is drawn at random from each,
  ``index_k = L * k + randint(0 .. L - 1)`` (``7k + randint(0..6)`` for 8 of 60 frames; the
  last ``clip_frames % num_frames`` frames are never drawn, as in the public code).
- :class:`EvenViewSampler` (testing): view ``t`` of ``V`` takes
  ``index_k = int(t * (clip_frames / num_frames) / V + (clip_frames / num_frames) * k)``,
  i.e. ``int(t * 7.5 / V + 7.5 k)`` for 8 of 60 frames; it draws nothing at random.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import numpy as np

from .fhp_format import CLIP_FRAMES


class ClipSampler(Protocol):
    """Frame indices for one temporal view of a clip of ``clip_frames`` frames."""

    num_frames: int  # frames per view
    clip_frames: int  # frames in the observed clip
    num_views: int  # temporal views per clip (1 for random training samplers)

    def __call__(self, view: int, rng: np.random.Generator) -> np.ndarray:
        """``num_frames`` increasing int64 indices in ``0 .. clip_frames - 1``."""
        ...


def _check_sizes(num_frames: int, clip_frames: int) -> None:
    if isinstance(num_frames, bool) or not isinstance(num_frames, int) or num_frames < 1:
        raise ValueError(f"num_frames must be a positive integer, got {num_frames!r}")
    if isinstance(clip_frames, bool) or not isinstance(clip_frames, int) or clip_frames < 1:
        raise ValueError(f"clip_frames must be a positive integer, got {clip_frames!r}")
    if num_frames > clip_frames:
        raise ValueError(f"num_frames ({num_frames}) must not exceed clip_frames ({clip_frames})")


def _check_view(view: int, num_views: int) -> None:
    if not 0 <= view < num_views:
        raise ValueError(f"view must be in 0 .. {num_views - 1}, got {view}")


@dataclass(frozen=True)
class TSNSampler:
    """One random frame from each of ``num_frames`` equal segments (training)."""

    num_frames: int = 8
    clip_frames: int = CLIP_FRAMES

    def __post_init__(self) -> None:
        _check_sizes(self.num_frames, self.clip_frames)

    @property
    def num_views(self) -> int:
        return 1

    @property
    def segment_length(self) -> int:
        return self.clip_frames // self.num_frames

    def __call__(self, view: int = 0, rng: np.random.Generator | None = None) -> np.ndarray:
        _check_view(view, self.num_views)
        if rng is None:
            raise ValueError("TSNSampler draws frames at random: pass a numpy Generator as rng")
        length = self.segment_length
        offsets = rng.integers(0, length, size=self.num_frames)
        return (length * np.arange(self.num_frames) + offsets).astype(np.int64)


@dataclass(frozen=True)
class EvenViewSampler:
    """``num_views`` evenly shifted, evenly spaced views (testing, the public formula)."""

    num_frames: int = 8
    num_views: int = 1
    clip_frames: int = CLIP_FRAMES

    def __post_init__(self) -> None:
        _check_sizes(self.num_frames, self.clip_frames)
        if isinstance(self.num_views, bool) or not isinstance(self.num_views, int):
            raise ValueError(f"num_views must be a positive integer, got {self.num_views!r}")
        if self.num_views < 1:
            raise ValueError(f"num_views must be a positive integer, got {self.num_views}")

    def __call__(self, view: int = 0, rng: np.random.Generator | None = None) -> np.ndarray:
        """Indices of view ``view``; ``rng`` is accepted for the protocol and not used."""
        _check_view(view, self.num_views)
        step = self.clip_frames / self.num_frames  # 7.5 for 8 of 60
        start = view * step / self.num_views  # same float operations as the public code
        return np.floor(start + step * np.arange(self.num_frames)).astype(np.int64)
