"""What the PFL and SSM supervisors share: the loop's API, the counters, the functional rule.

The loop (:func:`~forehand.hrc.runtime.run.run_loop`) calls ``update(time, q, target, hands, qd,
speed_fraction, move_qd=..., true_hands=...)`` every check and reads ``speed_fraction``,
``last_cause`` (:mod:`forehand.hrc.safety.causes`), ``last_distance``, ``last_required``,
``last_target_distance``; the counters are ``safety_stops`` (pause onsets), ``paused_seconds``,
``min_distance`` (reported hand to arm) and ``contacts``.

The *functional rule* (every mode): no inspection approach or dwell while a seen hand is within
``functional_distance`` (``[safety]``) of the target workpiece's footprint, once the tool is on
its final approach (within ``SafetyConfig.approach_distance`` of the inspection pose's tool
tip; see :mod:`forehand.hrc.safety.supervisor`). :func:`functional_violated` is the rule as a
pure function.
"""

from __future__ import annotations

import math

import numpy as np

from forehand.hrc.arm.ik import inspection_joints
from forehand.hrc.arm.ur10e import base_transform, forward_kinematics
from forehand.hrc.cell.workcell import Workcell
from forehand.hrc.perception.hands import HandReport
from forehand.hrc.safety.causes import NONE
from forehand.hrc.safety.supervisor import (
    TOOL_LENGTH,
    SafetyConfig,
    SupervisorClock,
    hand_arm_distance,
    hand_footprint_distance,
)


def tool_tips(q: np.ndarray, base: np.ndarray) -> np.ndarray:
    """(..., 3) world positions of the tool's tip at joint poses ``q`` (..., 6)."""
    flange = forward_kinematics(np.asarray(q, dtype=np.float64), base)
    return flange[..., :3, 3] + TOOL_LENGTH * flange[..., :3, 2]


def functional_violated(
    tip: np.ndarray,
    target_tip: np.ndarray,
    hands: np.ndarray,
    footprint: tuple[float, float, float, float],
    functional_distance: float,
    approach_distance: float,
    hand_radius: float,
) -> tuple[bool, float, float]:
    """(violated, hand-to-footprint distance or inf off the final approach, tool tip to the
    target's inspection tip): the functional rule for a tool tip ``tip``."""
    approach = float(np.linalg.norm(np.asarray(tip) - np.asarray(target_tip)))
    if approach > approach_distance:
        return False, math.inf, approach
    gap = hand_footprint_distance(hands, footprint, hand_radius)
    return gap < functional_distance, gap, approach


class ModeSupervisor(SupervisorClock):
    """The loop's supervisor API and bookkeeping (module docstring); subclasses decide."""

    mode = ""

    def __init__(
        self,
        workcell: Workcell,
        config: SafetyConfig | None = None,
        stop_deceleration: float | None = None,
        check_period: float = 1.0 / 30.0,
    ) -> None:
        if not (math.isfinite(check_period) and check_period > 0):
            raise ValueError(f"check_period must be a positive number, got {check_period!r}")
        self.workcell = workcell
        self.settings = workcell.safety
        self.config = config or SafetyConfig()
        self.stop_deceleration = float(stop_deceleration or workcell.robot.stop_deceleration)
        self.check_period = float(check_period)
        self._base = base_transform(workcell.robot)
        self._footprints = [piece.footprint() for piece in workcell.workpieces]
        self._inspection_tips = tool_tips(np.array(inspection_joints(workcell)), self._base)
        self._inspection_tips = self._inspection_tips.reshape(-1, 3)
        self.paused = False
        self.safety_stops = 0
        self.paused_seconds = 0.0
        self.min_distance = math.inf
        self.last_distance = math.inf
        self.last_required = 0.0
        self.last_target_distance = math.inf
        self.last_approach_distance = math.inf
        self.last_cause = NONE
        self.contacts = 0
        self.speed_fraction = 1.0
        self.allowed_fraction = 1.0
        self._last_time: float | None = None
        self._last_functional = -math.inf

    def tool_tip(self, q: np.ndarray) -> np.ndarray:
        """(3,) world position of the tool's tip at joint pose ``q``."""
        return tool_tips(q, self._base)

    def motion_changed(self) -> None:
        """The held arm's interrupted move was dropped (the loop re-targets)."""


    @staticmethod
    def _report(time: float, hands_m, default_age: float) -> tuple[float, np.ndarray]:
        """(age s, (H, 3) positions) of a HandReport (its measured age) or plain positions
        (``default_age``)."""
        if isinstance(hands_m, HandReport):
            return max(0.0, time - hands_m.time), hands_m.positions_m
        return default_age, np.asarray(hands_m, dtype=np.float64).reshape(-1, 3)

    def _functional(self, time: float, q: np.ndarray, target: int | None, hands) -> bool:
        """The functional rule with the resume hysteresis (``SafetyConfig.resume_after``)."""
        self.last_target_distance = math.inf
        self.last_approach_distance = math.inf
        violated = False
        if target is not None:
            if not 0 <= target < len(self._footprints):
                raise ValueError(
                    f"target_workpiece {target} is not one of the workcell's "
                    f"{len(self._footprints)} workpieces"
                )
            violated, self.last_target_distance, self.last_approach_distance = (
                functional_violated(
                    self.tool_tip(q), self._inspection_tips[target], hands,
                    self._footprints[target], self.settings.functional_distance,
                    self.config.approach_distance, self.config.hand_radius,
                )
            )  # fmt: skip
        if violated:
            self._last_functional = time
        return time - self._last_functional < self.config.resume_after - 1e-9

    def _observe_distance(self, q: np.ndarray, hands: np.ndarray) -> None:
        self.last_distance = float(
            hand_arm_distance(q, hands, self.workcell, self.config.hand_radius)
        )
        self.min_distance = min(self.min_distance, self.last_distance)

    def _hold(self, hold: bool) -> bool:
        if hold and not self.paused:
            self.safety_stops += 1
        self.paused = hold
        return hold
