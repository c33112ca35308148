"""Joint-space motion: synchronised trapezoidal moves (UR ``movej``) and a visit timeline.

A :class:`JointTrajectory` moves all six joints along one shared normalised profile ``s(t)``
from 0 to 1, so they start and stop together: ``q(t) = q0 + (q1 - q0) s(t)``. The profile is
the fastest trapezoid (a triangle for short moves) whose scaled velocity and acceleration keep
every joint within ``min(speed, its velocity limit)`` and ``acceleration``; the leading joint
runs at its caps. For a single joint moving ``D`` with cap ``v`` and acceleration ``a`` this is
``D / v + v / a`` (when ``D >= v^2 / a``) or ``2 sqrt(D / a)``.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from forehand.hrc.arm.ur10e import VELOCITY_LIMITS


@dataclass(frozen=True)
class JointTrajectory:
    """A synchronised trapezoidal move from ``q0`` to ``q1``; time 0 is its start."""

    q0: np.ndarray
    q1: np.ndarray
    duration: float
    accel_time: float  # length of the acceleration (and of the deceleration) phase

    def _profile(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Normalised s(t), s'(t), s''(t) for times t (clipped to the move)."""
        T, ta = self.duration, self.accel_time
        if T <= 0:
            zero = np.zeros_like(t)
            return np.ones_like(t), zero, zero
        peak = 1.0 / (T - ta)  # normalised cruise velocity
        acc = peak / ta
        t = np.clip(t, 0.0, T)
        rising, falling = t < ta, t > T - ta
        s = np.where(rising, 0.5 * acc * t**2, 0.5 * acc * ta**2 + peak * (t - ta))
        s = np.where(falling, 1.0 - 0.5 * acc * (T - t) ** 2, s)
        ds = np.where(rising, acc * t, np.where(falling, acc * (T - t), peak))
        dds = np.where(rising, acc, np.where(falling, -acc, 0.0))
        return s, ds, dds

    def position(self, t: float | np.ndarray) -> np.ndarray:
        """Joint angles at ``t`` (scalar -> (6,), (N,) -> (N, 6)); held before and after."""
        s, _, _ = self._profile(np.asarray(t, dtype=np.float64))
        s = s[..., None]
        return np.where(s >= 1.0, self.q1, self.q0 + (self.q1 - self.q0) * s)

    def velocity(self, t: float | np.ndarray) -> np.ndarray:
        _, ds, _ = self._profile(np.asarray(t, dtype=np.float64))
        return (self.q1 - self.q0) * ds[..., None]

    def acceleration(self, t: float | np.ndarray) -> np.ndarray:
        _, _, dds = self._profile(np.asarray(t, dtype=np.float64))
        return (self.q1 - self.q0) * dds[..., None]

    def sample(self, dt: float) -> tuple[np.ndarray, np.ndarray]:
        """Times (N,) every ``dt`` from 0, ending exactly at ``duration``, and positions (N, 6)."""
        times = _sample_times(self.duration, dt)
        return times, self.position(times)


def movej(
    q0: Sequence[float] | np.ndarray,
    q1: Sequence[float] | np.ndarray,
    speed: float = 1.05,
    acceleration: float = 1.4,
    velocity_limits: np.ndarray = VELOCITY_LIMITS,
) -> JointTrajectory:
    """The fastest synchronised trapezoidal move ``q0 -> q1`` (rad) under per-joint velocity
    caps ``min(speed, velocity_limits)`` (rad/s) and ``acceleration`` (rad/s^2)."""
    if not speed > 0 or not acceleration > 0:
        raise ValueError(f"speed and acceleration must be positive, got {speed}, {acceleration}")
    q0, q1 = np.asarray(q0, dtype=np.float64), np.asarray(q1, dtype=np.float64)
    if q0.shape != (6,) or q1.shape != (6,):
        raise ValueError(f"movej needs two 6-joint poses, got shapes {q0.shape} and {q1.shape}")
    distance = np.abs(q1 - q0)
    if not distance.max() > 0:
        return JointTrajectory(q0, q1, 0.0, 0.0)
    caps = np.minimum(speed, np.asarray(velocity_limits, dtype=np.float64))
    # Caps on the normalised profile (unit distance): velocity and acceleration.
    v = float(np.min(caps[distance > 0] / distance[distance > 0]))
    a = acceleration / float(distance.max())
    if v * v / a <= 1.0:
        duration, accel_time = 1.0 / v + v / a, v / a
    else:
        duration = 2.0 * math.sqrt(1.0 / a)
        accel_time = duration / 2
    return JointTrajectory(q0, q1, duration, accel_time)


def movej_duration(
    q0: np.ndarray, q1: np.ndarray, speed: float = 1.05, acceleration: float = 1.4
) -> float:
    """Seconds the synchronised move ``q0 -> q1`` takes (see :func:`movej`)."""
    return movej(q0, q1, speed, acceleration).duration


@dataclass(frozen=True)
class Hold:
    """Standing still at ``q`` for ``duration`` seconds (a dwell at a workpiece)."""

    q: np.ndarray
    duration: float

    def position(self, t: float | np.ndarray) -> np.ndarray:
        return np.broadcast_to(self.q, np.shape(t) + (6,)).copy()

    def velocity(self, t: float | np.ndarray) -> np.ndarray:
        return np.zeros(np.shape(t) + (6,))


@dataclass(frozen=True)
class Timeline:
    """Consecutive segments (moves and holds) from ``start``; ``position(t)`` over all of them.

    ``arrivals[k]`` / ``departures[k]`` are when the robot reaches and leaves visit ``k``.
    """

    segments: tuple[JointTrajectory | Hold, ...]
    starts: np.ndarray  # (len(segments),) start time of each segment
    arrivals: np.ndarray
    departures: np.ndarray

    @property
    def start(self) -> float:
        return float(self.starts[0])

    @property
    def end(self) -> float:
        return float(self.starts[-1] + self.segments[-1].duration)

    @property
    def duration(self) -> float:
        return self.end - self.start

    def _evaluate(self, t: float | np.ndarray, what: str) -> np.ndarray:
        t = np.asarray(t, dtype=np.float64)
        flat = t.reshape(-1)
        index = np.clip(np.searchsorted(self.starts, flat, side="right") - 1, 0, None)
        out = np.empty((flat.size, 6))
        for k in np.unique(index):
            mine = index == k
            out[mine] = getattr(self.segments[k], what)(flat[mine] - self.starts[k])
        if what == "velocity":
            out[(flat < self.start) | (flat > self.end)] = 0.0
        return out.reshape(t.shape + (6,))

    def position(self, t: float | np.ndarray) -> np.ndarray:
        """Joint angles at ``t`` (absolute seconds); held before the start and after the end."""
        return self._evaluate(t, "position")

    def velocity(self, t: float | np.ndarray) -> np.ndarray:
        return self._evaluate(t, "velocity")

    def sample(self, dt: float) -> tuple[np.ndarray, np.ndarray]:
        """Times every ``dt`` from ``start`` to exactly ``end`` and positions (N, 6)."""
        times = self.start + _sample_times(self.duration, dt)
        return times, self.position(times)


def timeline(
    home: Sequence[float] | np.ndarray,
    visits: Sequence[tuple[np.ndarray, float]],
    speed: float = 1.05,
    acceleration: float = 1.4,
    start: float = 0.0,
    return_home: bool = True,
) -> Timeline:
    """home -> visit 1 (hold its service time) -> visit 2 ... -> home, as one timeline.

    ``visits`` are ``(joints, service_time)`` pairs in visiting order.
    """
    current = np.asarray(home, dtype=np.float64)
    segments: list[JointTrajectory | Hold] = []
    starts: list[float] = []
    arrivals, departures = [], []
    clock = float(start)

    def add(segment: JointTrajectory | Hold) -> None:
        nonlocal clock
        segments.append(segment)
        starts.append(clock)
        clock += segment.duration

    for q, service in visits:
        if service < 0:
            raise ValueError(f"service times must be non-negative, got {service}")
        q = np.asarray(q, dtype=np.float64)
        add(movej(current, q, speed, acceleration))
        arrivals.append(clock)
        add(Hold(q, float(service)))
        departures.append(clock)
        current = q
    if return_home or not segments:
        add(movej(current, home, speed, acceleration))
    return Timeline(tuple(segments), np.array(starts), np.array(arrivals), np.array(departures))


def _sample_times(duration: float, dt: float) -> np.ndarray:
    if not dt > 0:
        raise ValueError(f"dt must be positive, got {dt}")
    times = np.arange(0.0, duration, dt)
    return np.append(times[times < duration - 1e-12], duration)
