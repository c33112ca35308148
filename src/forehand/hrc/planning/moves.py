"""Joint-move durations in batches: :func:`forehand.hrc.arm.motion.movej`'s timing, vectorised.

The planners time many moves per replan (from the robot's pose to every workpiece, every move
of every rollout candidate, every resumed move after a predicted pause); one ``movej`` object
per move costs more than the planning around it. :func:`movej_durations` is the same arithmetic
on arrays, equal to ``movej(q0, q1, speed, acceleration).duration`` move by move.
"""

from __future__ import annotations

import numpy as np

from forehand.hrc.arm.ur10e import VELOCITY_LIMITS


def movej_durations(
    q0: np.ndarray,
    q1: np.ndarray,
    speed: float,
    acceleration: float,
    velocity_limits: np.ndarray = VELOCITY_LIMITS,
) -> np.ndarray:
    """(...) seconds of the synchronised trapezoidal moves ``q0 -> q1`` ((..., 6) each,
    broadcast): per joint the cap is ``min(speed, its velocity limit)``; 0 for no move."""
    if not speed > 0 or not acceleration > 0:
        raise ValueError(f"speed and acceleration must be positive, got {speed}, {acceleration}")
    distance = np.abs(np.asarray(q1, dtype=np.float64) - np.asarray(q0, dtype=np.float64))
    caps = np.minimum(speed, np.asarray(velocity_limits, dtype=np.float64))
    moving = distance > 0
    with np.errstate(divide="ignore", invalid="ignore"):
        v = np.min(np.where(moving, caps / np.where(moving, distance, 1.0), np.inf), axis=-1)
        largest = distance.max(axis=-1)
        a = acceleration / np.where(largest > 0, largest, 1.0)
        trapezoid = 1.0 / v + v / a
        triangle = 2.0 * np.sqrt(1.0 / a)
    duration = np.where(v * v / a <= 1.0, trapezoid, triangle)
    return np.where(largest > 0, duration, 0.0)
