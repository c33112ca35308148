"""The loop's clock: simulation time that the simulated arm advances, or the wall clock.

The loop asks ``clock.wait_until(t)`` between its steps. The simulated clock advances the
simulated arm to ``t`` and wakes early, at the exact instant, when the arm finishes its last
queued command (so the next command starts without losing time); the wall clock sleeps.
"""

from __future__ import annotations

import time as _time
from typing import Protocol


class Clock(Protocol):
    def now(self) -> float:
        """Seconds on this clock (the same clock as the robot's observations)."""
        ...

    def wait_until(self, t: float) -> float:
        """Return at ``t`` or earlier (when the robot went idle), with the time it woke."""
        ...


class SimulatedClock:
    """Simulation time, owned by a simulated arm with ``advance_to(t, until_idle)``."""

    def __init__(self, robot) -> None:
        self.robot = robot

    def now(self) -> float:
        return float(self.robot.time)

    def wait_until(self, t: float) -> float:
        return float(self.robot.advance_to(t, until_idle=True))


class WallClock:
    """``time.monotonic()`` less ``origin``: with origin 0 the clock
    :class:`~forehand.hrc.arm.robot.URRTDERobot` stamps with by default; :meth:`from_now` is a
    live session's clock (seconds since it began), which the live robots are given too."""

    def __init__(self, origin: float = 0.0) -> None:
        self.origin = float(origin)

    @classmethod
    def from_now(cls) -> WallClock:
        return cls(_time.monotonic())

    def now(self) -> float:
        return _time.monotonic() - self.origin

    def wait_until(self, t: float) -> float:
        left = t - self.now()
        if left > 0:
            _time.sleep(left)
        return self.now()
