"""``HandForecast``: what the forecaster tells the robot loop (shared/DESIGN.md contract).

Times are seconds. The observation ends at ``t0`` (the time of the last observed frame); the FHP
key frames p3, p2, p1, p lie 1, 16, 31 and 46 frames (at 30 fps) after it, and the contact frame
``c`` lies ``1 + contact delay`` frames after it, the delay being predicted by the model.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from .fhp_format import (
    CONTACT_DELAY_INDEX,
    FPS,
    KEYFRAME_NAMES,
    KEYFRAME_OFFSETS_FRAMES,
    NUM_TARGETS,
)

# pre_frame is at least 45 frames after pre_45, and contact is never before pre_frame.
MIN_CONTACT_DELAY_FRAMES = float(KEYFRAME_OFFSETS_FRAMES[-1])


@dataclass(frozen=True, eq=False)
class WorkpieceOccupancy:
    """Per workpiece, the probability that it is occupied (serving it would stop the arm) in
    each ``bin_seconds`` bin after the forecast's ``t0``: ``probabilities`` (W, B) in [0, 1]."""

    probabilities: np.ndarray
    bin_seconds: float = 0.25

    def __post_init__(self) -> None:
        p = np.asarray(self.probabilities, dtype=np.float64)
        if p.ndim != 2 or p.shape[1] < 1:
            raise ValueError(
                f"occupancy probabilities must be (workpieces, bins), got shape {p.shape}"
            )
        if not np.isfinite(p).all() or (p < 0).any() or (p > 1).any():
            raise ValueError("occupancy probabilities must be finite and within [0, 1]")
        if not (math.isfinite(self.bin_seconds) and self.bin_seconds > 0):
            raise ValueError(f"occupancy bin_seconds must be positive, got {self.bin_seconds}")
        object.__setattr__(self, "probabilities", p)

    @property
    def horizon(self) -> float:
        """Seconds after t0 the occupancy covers."""
        return self.probabilities.shape[1] * self.bin_seconds

    def busy_intervals(self, t0: float, threshold: float) -> list[list[tuple[float, float]]]:
        """Per workpiece, the merged intervals (absolute s) of the bins whose probability is
        at least ``threshold`` (a risk level: 0.3 marks a bin busy at a 30 % chance)."""
        out = []
        for row in self.probabilities >= threshold:
            runs: list[tuple[float, float]] = []
            for b in np.flatnonzero(row):
                a, e = t0 + b * self.bin_seconds, t0 + (b + 1) * self.bin_seconds
                if runs and abs(runs[-1][1] - a) < 1e-9:
                    runs[-1] = (runs[-1][0], e)
                else:
                    runs.append((a, e))
            out.append(runs)
        return out


@dataclass(frozen=True, eq=False)
class HandForecast:
    """Both hands at the five FHP key times.

    ``positions_px``: (2, 5, 2) — hand (0 left, 1 right), key time (p3, p2, p1, p, c), (x, y) in
    pixels of the camera frame. ``existence``: (2, 5) probabilities that the hand is in view at
    that key time. ``positions_m``: the same points on the table plane in metres, filled in by
    an application that has a calibrated camera (None until then).
    """

    t0: float
    key_offsets: np.ndarray  # (5,) seconds after t0
    positions_px: np.ndarray  # (2, 5, 2)
    existence: np.ndarray  # (2, 5)
    contact_probability: float  # that a contact happens within the horizon
    frame_size: tuple[int, int]  # (height, width) of the frames the pixels refer to
    positions_m: np.ndarray | None = None  # (2, 5, 2)

    key_names: tuple[str, ...] = KEYFRAME_NAMES
    # A track forecaster's extras: the spread (m, a Laplace scale's standard deviation) of each
    # key point on the table, and the workpieces' occupancy.
    uncertainty_m: np.ndarray | None = None  # (2, 5)
    occupancy: WorkpieceOccupancy | None = None

    def __post_init__(self) -> None:
        if self.uncertainty_m is not None:
            u = np.asarray(self.uncertainty_m, dtype=np.float64)
            if u.shape != (2, 5) or not np.isfinite(u).all() or (u < 0).any():
                raise ValueError(
                    f"uncertainty_m must be (2, 5) finite and >= 0, got shape {u.shape}"
                )
            object.__setattr__(self, "uncertainty_m", u)
        if self.occupancy is not None and not isinstance(self.occupancy, WorkpieceOccupancy):
            raise ValueError(
                f"occupancy must be a WorkpieceOccupancy, got {type(self.occupancy).__name__}"
            )

    @property
    def key_times(self) -> np.ndarray:
        """Absolute times (s) of p3, p2, p1, p, c."""
        return self.t0 + self.key_offsets

    def with_table_positions(self, positions_m: np.ndarray) -> HandForecast:
        """A copy with table-plane positions (2, 5, 2) in metres."""
        positions_m = np.asarray(positions_m, dtype=np.float64)
        if positions_m.shape != (2, 5, 2):
            raise ValueError(f"positions_m must have shape (2, 5, 2), got {positions_m.shape}")
        return replace(self, positions_m=positions_m)

    @classmethod
    def from_outputs(
        cls,
        regression: np.ndarray,
        existence: np.ndarray,
        t0: float,
        frame_size: tuple[int, int],
        fps: float = FPS,
    ) -> HandForecast:
        """Build from a 21-value regression (source pixels, delay in frames) and 21 probabilities.

        x and y of one point have separate existence outputs; their mean is the point's
        probability. The contact delay is clamped to at least 45 frames (contact cannot come
        before the pre-condition frame).
        """
        regression = np.asarray(regression, dtype=np.float64).reshape(NUM_TARGETS)
        existence = np.asarray(existence, dtype=np.float64).reshape(NUM_TARGETS)
        points = regression[:CONTACT_DELAY_INDEX].reshape(5, 2, 2)  # key, hand, xy
        point_probability = existence[:CONTACT_DELAY_INDEX].reshape(5, 2, 2).mean(axis=2)
        delay = max(float(regression[CONTACT_DELAY_INDEX]), MIN_CONTACT_DELAY_FRAMES)
        offsets_frames = np.array([*KEYFRAME_OFFSETS_FRAMES, delay], dtype=np.float64) + 1.0
        return cls(
            t0=float(t0),
            key_offsets=offsets_frames / fps,
            positions_px=points.transpose(1, 0, 2).copy(),
            existence=point_probability.T.copy(),
            contact_probability=float(existence[CONTACT_DELAY_INDEX]),
            frame_size=(int(frame_size[0]), int(frame_size[1])),
        )
