"""How long a UR joint stop takes and how far the arm turns meanwhile.

A UR ``stopj(a)`` (ur_rtde ``stopJ(a)``) brings all joints to rest together, the leading (fastest)
joint decelerating at ``a`` rad/s^2 and the others in proportion, so the arm stays on its joint
path. From joint velocities ``qd`` the stop takes ``max|qd| / a`` seconds and the leading joint
turns ``max|qd|^2 / (2 a)`` radians; every other joint turns less. This is what the safety
distance must cover between the moment a pause is commanded and the moment the arm stands still.
"""

from __future__ import annotations

import math

import numpy as np


def stopping_time(qd: np.ndarray, deceleration: float) -> np.ndarray:
    """(...,) seconds to rest for synchronised stops from joint velocities ``qd`` (..., 6), the
    leading joint decelerating at ``deceleration`` rad/s^2."""
    if not deceleration > 0 or not math.isfinite(deceleration):
        raise ValueError(f"deceleration must be positive and finite, got {deceleration}")
    return np.max(np.abs(np.asarray(qd, dtype=np.float64)), axis=-1) / deceleration


def stopping_time_and_angle(qd: np.ndarray, deceleration: float) -> tuple[float, float]:
    """(seconds to rest, largest joint angle turned in rad) for a synchronised stop from joint
    velocities ``qd`` (rad/s) with the leading joint decelerating at ``deceleration`` rad/s^2.

    An upper bound for :class:`~forehand.hrc.arm.robot.SimulatedUR10e`, which brakes harder
    when a move would otherwise overshoot its own target."""
    if not deceleration > 0 or not math.isfinite(deceleration):
        raise ValueError(f"deceleration must be positive and finite, got {deceleration}")
    qd = np.asarray(qd, dtype=np.float64)
    if qd.ndim != 1 or qd.size == 0 or not np.all(np.isfinite(qd)):
        raise ValueError(f"qd must be a non-empty vector of finite joint velocities, got {qd!r}")
    seconds = float(stopping_time(qd, deceleration))
    return seconds, 0.5 * deceleration * seconds * seconds
