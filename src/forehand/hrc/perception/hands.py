"""Hands as perception reports them: the `HandSource` contract and the simulated tracker.

A :class:`HandReport` is what a camera-based hand tracker delivers: per hand (0 left, 1 right) a
palm centre in the world frame (metres, on or above the table: its z is its height above the
table top), whether it is seen, the tracker's confidence, where the tracker states one a bound
on its position error, and the time stamp of the *capture* (older than the time it is read: the
perception latency). The loop, the supervisor and the planners see hands only through reports.

:class:`SimulatedHandSource` turns a simulated episode's truth into such reports, with the
failings of a real tracker, each a setting of :class:`HandSourceConfig` (defaults in brackets):

* latency [0.05 s]: the report read at ``t`` shows the hands at ``t - latency``;
* noise [0.01 m per axis, Gaussian]: the tracker's position error;
* dropouts [2 % of frames start one, lasting 3 frames on average]: a hand missed although in view;
* occlusion by the arm [on]: a hand the arm hides from the overhead camera (the camera's ray to the
  palm passes through an arm link's capsule) is not seen.

``HandSourceConfig.perfect()`` turns all of them off (the truth, at once), for tests.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, fields
from typing import Protocol

import numpy as np

NUM_HANDS = 2


@dataclass(frozen=True, eq=False)
class HandReport:
    """One tracker output. ``positions_m`` (2, 3) world metres, NaN rows where not seen;
    ``visible`` (2,) bool; ``confidence`` (2,) in [0, 1]; ``time``: capture time stamp (s);
    ``uncertainty_m`` (2,) or None: a bound (3 sigma) on each seen hand's 3D position error,
    NaN where not seen (None: the tracker states none, and the safety supervisor assumes its
    configured ``position_uncertainty``); ``height_uncertainty_m`` likewise for the height
    (:attr:`heights_m`) alone."""

    time: float
    positions_m: np.ndarray
    visible: np.ndarray
    confidence: np.ndarray
    uncertainty_m: np.ndarray | None = None
    height_uncertainty_m: np.ndarray | None = None

    def __post_init__(self) -> None:
        positions = np.asarray(self.positions_m, dtype=np.float64)
        visible = np.asarray(self.visible, dtype=bool)
        confidence = np.asarray(self.confidence, dtype=np.float64)
        if positions.shape != (NUM_HANDS, 3):
            raise ValueError(f"HandReport.positions_m must be (2, 3), got {positions.shape}")
        if visible.shape != (NUM_HANDS,) or confidence.shape != (NUM_HANDS,):
            raise ValueError(
                f"HandReport.visible and .confidence must be (2,), got {visible.shape} and "
                f"{confidence.shape}"
            )
        if not math.isfinite(self.time):
            raise ValueError(f"HandReport.time must be finite, got {self.time}")
        if np.any(visible & ~np.isfinite(positions).all(axis=1)):
            raise ValueError("HandReport: a visible hand must have a finite position")
        positions = np.where(visible[:, None], positions, np.nan)
        object.__setattr__(self, "positions_m", positions)
        object.__setattr__(self, "visible", visible)
        object.__setattr__(self, "confidence", np.where(visible, confidence, 0.0))
        for name in ("uncertainty_m", "height_uncertainty_m"):
            bound = getattr(self, name)
            if bound is None:
                continue
            bound = np.asarray(bound, dtype=np.float64)
            if bound.shape != (NUM_HANDS,):
                raise ValueError(f"HandReport.{name} must be (2,), got {bound.shape}")
            if np.any(visible & ~(np.isfinite(bound) & (bound >= 0))):
                raise ValueError(f"HandReport.{name} of a visible hand must be finite and >= 0")
            object.__setattr__(self, name, np.where(visible, bound, np.nan))

    @property
    def heights_m(self) -> np.ndarray:
        """(2,) each hand's height above the table top (m; NaN where not seen)."""
        return self.positions_m[:, 2].copy()

    @classmethod
    def unseen(cls, time: float) -> HandReport:
        return cls(time, np.full((2, 3), np.nan), np.zeros(2, bool), np.zeros(2))


class HandSource(Protocol):
    """Where the loop gets hands from: a simulated tracker, or a camera and a hand detector."""

    def read(self, now: float) -> HandReport:
        """The newest report available at ``now`` (its ``time`` is the capture, <= now)."""
        ...


@dataclass(frozen=True)
class HandSourceConfig:
    """The simulated tracker's failings (see the module docstring)."""

    latency: float = 0.05  # s
    noise: float = 0.01  # m, standard deviation per axis
    dropout_rate: float = 0.02  # probability per frame that a seen hand starts a dropout
    dropout_frames: float = 3.0  # mean dropout length (frames, geometric)
    occlusion: bool = True  # the arm hides hands from the overhead camera
    seed: int = 0

    def __post_init__(self) -> None:
        for f in fields(self):
            value = getattr(self, f.name)
            if f.name == "occlusion":
                if not isinstance(value, bool):
                    raise ValueError(
                        f"HandSourceConfig.occlusion must be true or false, got {value!r}"
                    )
                continue
            if isinstance(value, bool) or not isinstance(value, int | float):
                raise ValueError(f"HandSourceConfig.{f.name} must be a number, got {value!r}")
            if not (math.isfinite(value) and value >= 0):
                raise ValueError(f"HandSourceConfig.{f.name} must be finite and >= 0, got {value}")
        if self.dropout_rate >= 1:
            raise ValueError(f"HandSourceConfig.dropout_rate must be < 1, got {self.dropout_rate}")
        if self.dropout_rate > 0 and self.dropout_frames < 1:
            raise ValueError(
                f"HandSourceConfig.dropout_frames must be >= 1, got {self.dropout_frames}"
            )

    @classmethod
    def perfect(cls) -> HandSourceConfig:
        """The truth, at once: no latency, noise, dropouts or occlusion."""
        return cls(latency=0.0, noise=0.0, dropout_rate=0.0, occlusion=False)


class SimulatedHandSource:
    """Reports of a simulated episode's hands as a camera tracker would give them.

    ``truth(frame)`` gives the (2, 3) true palm centres of a frame (NaN rows for hands not in
    the scene); ``camera_position`` (3,) is the overhead camera's centre, ``arm_capsules()`` the
    arm's capsules now (starts (S, 3), ends (S, 3), radii (S,)) for occlusion, or None.
    Dropouts are drawn per frame from the config's seed, so two sources with the same seed
    report the same dropouts whatever the robot does (paired comparisons stay paired).
    """

    def __init__(
        self,
        truth: Callable[[int], np.ndarray],
        num_frames: int,
        fps: float,
        config: HandSourceConfig | None = None,
        camera_position: np.ndarray | None = None,
        arm_capsules: Callable[[], tuple[np.ndarray, np.ndarray, np.ndarray]] | None = None,
    ) -> None:
        self.truth, self.num_frames, self.fps = truth, int(num_frames), float(fps)
        self.config = config or HandSourceConfig()
        self.camera_position = (
            None if camera_position is None else np.asarray(camera_position, float)
        )
        self.arm_capsules = arm_capsules
        if self.config.occlusion and (self.camera_position is None or arm_capsules is None):
            raise ValueError(
                "SimulatedHandSource: occlusion needs camera_position and arm_capsules "
                "(or HandSourceConfig(occlusion=False))"
            )
        rng = np.random.default_rng(self.config.seed)
        self._dropped = _dropouts(rng, self.num_frames, self.config)  # (T, 2)
        self._noise = rng.normal(0.0, 1.0, size=(self.num_frames, NUM_HANDS, 3))

    def read(self, now: float) -> HandReport:
        capture = now - self.config.latency
        frame = int(math.floor(capture * self.fps + 1e-9))
        if not 0 <= frame < self.num_frames:
            return HandReport.unseen(capture)
        true = np.asarray(self.truth(frame), dtype=np.float64)
        visible = np.isfinite(true).all(axis=1) & ~self._dropped[frame]
        if self.config.occlusion and visible.any():
            visible &= ~self._occluded(true)
        positions = true + self.config.noise * self._noise[frame]
        return HandReport(frame / self.fps, positions, visible, visible.astype(float))

    def _occluded(self, hands: np.ndarray) -> np.ndarray:
        starts, ends, radii = self.arm_capsules()
        seen = np.isfinite(hands).all(axis=1)
        hidden = np.zeros(NUM_HANDS, dtype=bool)
        if seen.any():
            gap = segment_distance(self.camera_position, hands[seen], starts, ends)  # (h, S)
            hidden[seen] = (gap < radii).any(axis=-1)
        return hidden


def _dropouts(rng: np.random.Generator, frames: int, config: HandSourceConfig) -> np.ndarray:
    dropped = np.zeros((frames, NUM_HANDS), dtype=bool)
    if config.dropout_rate <= 0:
        return dropped
    starts = rng.random((frames, NUM_HANDS)) < config.dropout_rate
    lengths = rng.geometric(1.0 / config.dropout_frames, size=(frames, NUM_HANDS))
    for frame, hand in zip(*np.nonzero(starts)):
        dropped[frame : frame + lengths[frame, hand], hand] = True
    return dropped


_RAY = np.linspace(0.0, 1.0, 64)[:, None]


def segment_distance(p0: np.ndarray, p1: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """(..., S) closest distance between the segment p0-p1 (p1 (3,) or (..., 3)) and each
    segment a-b (S, 3), sampled on p0-p1 (the camera ray: 64 points resolve a 4 cm capsule over
    1.5 m)."""
    p1 = np.asarray(p1, dtype=np.float64)
    ray = p0 + _RAY * (p1[..., None, :] - p0)  # (..., 64, 3)
    d = b - a  # (S, 3)
    length2 = np.maximum(np.sum(d * d, axis=-1), 1e-18)
    t = (ray @ d.T - np.sum(a * d, axis=-1)) / length2
    t = np.clip(t, 0.0, 1.0)  # (..., 64, S)
    nearest = a + t[..., None] * d  # (..., 64, S, 3)
    gap = ray[..., :, None, :] - nearest
    return np.sqrt(np.einsum("...k,...k->...", gap, gap)).min(axis=-2)
