"""Joint-move profiles in batches: :class:`~forehand.hrc.arm.motion.JointTrajectory`'s timing.

A ``movej`` moves the joints along the straight joint-space line from ``q0`` to ``q1``, the path
coordinate ``s`` (0 at ``q0``, 1 at ``q1``) following a trapezoid (a triangle for short moves):
``q(t) = q0 + (q1 - q0) s(t)``, so the joint velocity is ``(q1 - q0) ds/dt``. A rollout needs
``s`` and ``ds/dt`` of many moves at once (every candidate at every sample time, the supervisor
judging each move at its full-slider speed); one ``JointTrajectory`` per move costs more than
the rollout around it. :func:`movej_profiles` gives each move's duration and acceleration time,
:func:`path_progress` its ``s`` and ``ds/dt``; both equal ``movej``'s arithmetic move by move.
"""

from __future__ import annotations

import numpy as np

from forehand.hrc.arm.ur10e import VELOCITY_LIMITS


def movej_profiles(
    q0: np.ndarray,
    q1: np.ndarray,
    speed: float,
    acceleration: float,
    velocity_limits: np.ndarray = VELOCITY_LIMITS,
) -> tuple[np.ndarray, np.ndarray]:
    """(duration, acceleration time) (...) seconds of the synchronised trapezoidal moves
    ``q0 -> q1`` ((..., 6) each, broadcast), as :func:`~forehand.hrc.arm.motion.movej` plans
    them (per joint cap ``min(speed, its velocity limit)``); both 0 for no move."""
    if not speed > 0 or not acceleration > 0:
        raise ValueError(f"speed and acceleration must be positive, got {speed}, {acceleration}")
    distance = np.abs(np.asarray(q1, dtype=np.float64) - np.asarray(q0, dtype=np.float64))
    caps = np.minimum(speed, np.asarray(velocity_limits, dtype=np.float64))
    moving = distance > 0
    largest = distance.max(axis=-1)
    with np.errstate(divide="ignore", invalid="ignore"):
        v = np.min(np.where(moving, caps / np.where(moving, distance, 1.0), np.inf), axis=-1)
        a = acceleration / np.where(largest > 0, largest, 1.0)
        trapezoid = v * v / a <= 1.0
        duration = np.where(trapezoid, 1.0 / v + v / a, 2.0 * np.sqrt(1.0 / a))
        accel_time = np.where(trapezoid, v / a, duration / 2)
    still = ~(largest > 0)
    return np.where(still, 0.0, duration), np.where(still, 0.0, accel_time)


def path_progress(
    t: np.ndarray, duration: np.ndarray, accel_time: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """(s, ds/dt) (...) of moves (``duration``, ``accel_time``, (...)) ``t`` (...) seconds into
    them (clipped to the move); a move of no duration is done (s = 1, ds/dt = 0)."""
    t = np.asarray(t, dtype=np.float64)
    T, ta = np.asarray(duration, dtype=np.float64), np.asarray(accel_time, dtype=np.float64)
    real = T > 0
    T_, ta_ = np.where(real, T, 1.0), np.where(real, ta, 0.5)
    peak = 1.0 / (T_ - ta_)  # normalised cruise velocity
    acc = peak / ta_
    t = np.clip(t, 0.0, T_)
    rising, falling = t < ta_, t > T_ - ta_
    s = np.where(rising, 0.5 * acc * t * t, 0.5 * acc * ta_ * ta_ + peak * (t - ta_))
    s = np.where(falling, 1.0 - 0.5 * acc * (T_ - t) ** 2, s)
    ds = np.where(rising, acc * t, np.where(falling, acc * (T_ - t), peak))
    return np.where(real, s, 1.0), np.where(real, ds, 0.0)
