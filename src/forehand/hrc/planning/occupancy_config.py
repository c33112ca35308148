"""The settings of the occupancy rule: how a hand forecast marks workpieces busy.

One frozen dataclass shared by the stages of :mod:`forehand.hrc.planning.occupancy`: the hand
tracks (:mod:`~forehand.hrc.planning.tracks`: sampling, holds, persistence) and the busy
intervals (:mod:`~forehand.hrc.planning.intervals`: radii, margins, growth, horizon).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields


@dataclass(frozen=True)
class OccupancyConfig:
    """How a hand forecast marks workpieces busy (see :mod:`forehand.hrc.planning.occupancy`)."""

    safety_radius: float = 0.15  # m: a hand point this close to a footprint occupies it
    probability_threshold: float = 0.5  # key points with lower existence probability are ignored
    time_margin: float = 0.3  # s added before and after each busy interval
    uncertainty_growth: float = 0.02  # m per s of look-ahead added to the radius (or margin)
    max_growth: float = 0.05  # m: the growth stops here (a far contact would cover the table)
    sample_spacing: float = 0.01  # m between samples along a segment between key points
    sample_interval: float = 0.05  # s between samples along a segment (and the contact hold)
    horizon: float = 10.0  # s after t0 beyond which nothing is known
    hold_after_contact: float = 1.0  # s the hand stays at its contact point
    max_move_seconds: float = 1.5  # s: a longer gap between key points is a wait, then a move
    # With an ArmClearance (robot-aware occupancy): a hand point occupies a workpiece when the
    # supervisor's margin while the robot serves it would be below this (m), plus the growth.
    clearance_margin: float = 0.03
    # s the hand is assumed to stay at its last known key point (the forecast says nothing after)
    persist_seconds: float = 0.5

    def __post_init__(self) -> None:
        positive = ("sample_spacing", "sample_interval", "horizon", "max_move_seconds")
        for f in fields(self):
            value = getattr(self, f.name)
            if isinstance(value, bool) or not isinstance(value, int | float):
                raise ValueError(f"occupancy.{f.name} must be a number, got {value!r}")
            if not math.isfinite(value):
                raise ValueError(f"occupancy.{f.name} must be finite, got {value}")
            if f.name in positive and value <= 0:
                raise ValueError(f"occupancy.{f.name} must be positive, got {value}")
            if value < 0:
                raise ValueError(f"occupancy.{f.name} must be non-negative, got {value}")
        if self.probability_threshold > 1:
            raise ValueError(
                f"occupancy.probability_threshold must be in [0, 1], got {self.probability_threshold}"
            )

    @property
    def track_gap(self) -> float:
        """s: the widest gap between a track's samples that is still interpolated (wider gaps,
        and the breaks of unknown stretches, are unknown)."""
        return 2 * self.sample_interval + 0.1
