"""The ghost supervisor: the arm never slows or stops for hands (a reference, never a cell).

The ``ghost`` reference of the collaboration benchmark asks what a cell would do if safety
cost nothing: with this supervisor (and a person who does not hold off the arm,
:func:`~forehand.hrc.scenario.shift.prepare_shift`'s ``ghost``) the run has neither pauses nor
slow-downs. It still measures the reported hand-to-arm distance, so the run's separation
audit counts what such a cell would violate.
"""

from __future__ import annotations

import numpy as np

from forehand.hrc.safety.base import ModeSupervisor


class GhostSupervisor(ModeSupervisor):
    """The loop's supervisor API that never holds the arm and keeps the slider at full speed;
    ``mode`` stays the cell's, so the audit measures the run against the cell's own rules."""

    def __init__(self, workcell, config=None, stop_deceleration=None, check_period=1.0 / 30.0):
        super().__init__(workcell, config, stop_deceleration, check_period)
        self.mode = workcell.safety.mode

    def update(
        self,
        time: float,
        q: np.ndarray,
        target_workpiece: int | None,
        hands_m,
        qd: np.ndarray | None = None,
        speed_fraction: float = 1.0,
        *,
        move_qd: np.ndarray | None = None,
        true_hands: np.ndarray | None = None,
    ) -> bool:
        """Observe (the distances only) and never hold: returns False."""
        _, hands = self._report(time, hands_m, 0.0)
        self._observe_distance(np.asarray(q, dtype=np.float64), hands)
        self.speed_fraction = 1.0
        return self._hold(False)
