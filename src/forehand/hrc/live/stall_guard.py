"""Perception that stalls holds the arm: the live supervisor's watchdog on the hand reports.

The loop reads the newest hand report every step. When the camera stops delivering (a stream
that stalls, a cable pulled) or perception falls behind, that report only gets older: the hands
it shows are where they *were*. The cell's safety mode judges an old report by its age where it
has a separation to keep (SSM, strict), but the PFL mode has no proximity rule at all, and no
mode can know where a hand went once nothing has been seen for long. :class:`StaleReportGuard`
wraps the mode's supervisor and holds the arm, in every mode, while the newest report is older
than ``stale_after`` seconds (the hands are taken as lost), and releases it as soon as a fresh
report comes (the loop then resumes the interrupted move).

Each stall is announced once when it begins and once when it ends (``on_stall(time, stalled,
age)``, which the runtime turns into a console line and a recorded event); the guard counts
the stalls and the seconds held by them.
"""

from __future__ import annotations

import math
from collections.abc import Callable

from forehand.hrc.perception.hands import HandReport
from forehand.hrc.safety.causes import LOST_HAND

__all__ = ["StaleReportGuard"]


class StaleReportGuard:
    """``supervisor`` (any mode's: the loop's ``update`` API) with the arm held while the hand
    report is older than ``stale_after`` s (module docstring). Every other attribute is the
    wrapped supervisor's."""

    def __init__(self, supervisor, stale_after: float,
                 on_stall: Callable[[float, bool, float], None] | None = None) -> None:  # fmt: skip
        if not (math.isfinite(stale_after) and stale_after > 0):
            raise ValueError(f"stale_after must be a positive number of seconds, got {stale_after}")
        self.inner = supervisor
        self.stale_after = float(stale_after)
        self.on_stall = on_stall
        self.stalled = False
        self.stalls = 0  # stall onsets
        self.stalled_seconds = 0.0  # time held because of a stall
        self.longest_age = 0.0  # s: the oldest report the loop was left with
        self._extra_stops = 0  # stall onsets while the mode's supervisor was not holding
        self._extra_seconds = 0.0  # stalled time while it was not holding
        self._last_time: float | None = None

    def update(self, time: float, q, target_workpiece, hands_m, qd=None,
               speed_fraction: float = 1.0, **kwargs) -> bool:  # fmt: skip
        """The mode's decision, or a hold while the report is stale; returns whether to hold."""
        mode_held = bool(self.inner.paused)
        hold = self.inner.update(time, q, target_workpiece, hands_m, qd, speed_fraction, **kwargs)
        age = max(0.0, time - hands_m.time) if isinstance(hands_m, HandReport) else 0.0
        stale = age > self.stale_after
        if self.stalled and self._last_time is not None:
            elapsed = max(0.0, time - self._last_time)
            self.stalled_seconds += elapsed
            if not mode_held:
                self._extra_seconds += elapsed
        self._last_time = time
        if stale:
            self.longest_age = max(self.longest_age, age)
        if stale != self.stalled:
            self.stalled = stale
            if stale:
                self.stalls += 1
                if not hold:
                    self._extra_stops += 1
            if self.on_stall is not None:
                self.on_stall(time, stale, age)
        return hold or stale

    @property
    def last_cause(self) -> int:
        return LOST_HAND if self.stalled else getattr(self.inner, "last_cause", 0)

    @property
    def safety_stops(self) -> int:
        return int(self.inner.safety_stops) + self._extra_stops

    @property
    def paused_seconds(self) -> float:
        return float(self.inner.paused_seconds) + self._extra_seconds

    @property
    def paused(self) -> bool:
        return bool(self.inner.paused) or self.stalled

    def __getattr__(self, name: str):
        # only called for what the guard does not define itself: the mode supervisor's rest
        if name == "inner":
            raise AttributeError(name)
        return getattr(self.inner, name)
