"""The safety supervisor under every planner: pause the robot while a hand is too close.

The arm is a chain of capsules around the segments between successive DH frame origins (base ->
shoulder -> ... -> flange, radii :data:`~forehand.hrc.arm.ur10e.LINK_RADII`) plus the tool, a
capsule of ``TOOL_LENGTH`` along the flange's z axis. A hand is a sphere of ``hand_radius``
around its palm centre. The robot must be paused while an observed hand is

* within ``distance`` of the arm or the tool (surface to surface), or
* within ``target_distance`` (in the table plane, from the hand's sphere to the square
  footprint) of the workpiece the robot is moving to or dwelling at, once the robot is on its
  *final approach* there: its tool tip within ``approach_distance`` of the tool tip's position
  in that workpiece's inspection pose (always while it dwells there),

and may resume once no hand has been too close for ``resume_after`` seconds (hysteresis, so a
hand hovering at the boundary does not make the robot stutter). Unseen hands (NaN rows) are
ignored: the supervisor acts on what the camera sees.

Why the target check is limited to the final approach: the person is protected by the arm check
everywhere; the target check keeps the robot from *arriving* where a hand works (from coming down
over a hand that the arm check would only catch at its last few centimetres). A robot that is at
home or still crossing the cell towards a busy workpiece endangers nobody there, and stopping it
far away only freezes it (and, for a planner that knows the hand will have left by the time the
robot arrives, defeats the plan). ``approach_distance = inf`` restores the check everywhere.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields

import numpy as np

from forehand.hrc.arm.ik import inspection_joints
from forehand.hrc.arm.ur10e import LINK_RADII, base_transform, forward_kinematics, link_frames
from forehand.hrc.cell.workcell import Workcell

TOOL_LENGTH = 0.06  # m, the inspection camera along the flange's z axis
TOOL_RADIUS = 0.04  # m


@dataclass(frozen=True)
class SafetyConfig:
    """Distances in metres, times in seconds (see the module docstring)."""

    distance: float = 0.20  # hand sphere to any arm link capsule or the tool
    target_distance: float = 0.10  # hand sphere to the target workpiece's footprint (xy)
    # The target check applies while the tool tip is this close to its inspection position (the
    # final approach and the dwell); inf = wherever the robot is.
    approach_distance: float = 0.30
    resume_after: float = 0.3  # hands clear for this long before the robot resumes
    hand_radius: float = 0.05

    def __post_init__(self) -> None:
        for f in fields(self):
            value = getattr(self, f.name)
            if isinstance(value, bool) or not isinstance(value, (int, float)):
                raise ValueError(f"SafetyConfig.{f.name} must be a number, got {value!r}")
            finite = math.isfinite(value) or (f.name == "approach_distance" and value > 0)
            if not (finite and value >= 0):
                raise ValueError(f"SafetyConfig.{f.name} must be finite and >= 0, got {value}")


def arm_segments(q: np.ndarray, base: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Capsules of the arm and tool at ``q`` (..., 6): starts (..., 7, 3), ends (..., 7, 3) and
    radii (7,) in the world frame."""
    frames = link_frames(q, base)  # (..., 7, 4, 4)
    origins = frames[..., :3, 3]
    flange, tool_axis = origins[..., -1, :], frames[..., -1, :3, 2]
    starts = np.concatenate([origins[..., :-1, :], flange[..., None, :]], axis=-2)
    ends = np.concatenate(
        [origins[..., 1:, :], (flange + TOOL_LENGTH * tool_axis)[..., None, :]], axis=-2
    )
    return starts, ends, np.append(LINK_RADII, TOOL_RADIUS)


def hand_arm_distance(
    q: np.ndarray, hands_m: np.ndarray, workcell: Workcell, hand_radius: float = 0.05
) -> np.ndarray:
    """Surface distance (m) from the nearest seen hand to the arm or tool: ``q`` (..., 6), hands
    (..., H, 3) with NaN rows for unseen hands; ``inf`` where no hand is seen; negative when
    they overlap."""
    starts, ends, radii = arm_segments(q, base_transform(workcell.robot))
    hands = np.asarray(hands_m, dtype=np.float64)
    p = hands[..., :, None, :]  # (..., H, 1, 3)
    a, d = starts[..., None, :, :], (ends - starts)[..., None, :, :]  # (..., 1, S, 3)
    length2 = np.maximum(np.sum(d * d, axis=-1), 1e-18)
    t = np.clip(np.sum((p - a) * d, axis=-1) / length2, 0.0, 1.0)
    gap = np.linalg.norm(p - (a + t[..., None] * d), axis=-1) - radii - hand_radius  # (..., H, S)
    gap = np.where(np.isnan(gap), np.inf, gap)
    return gap.min(axis=(-2, -1))


def footprint_distance(
    points_xy: np.ndarray, footprint: tuple[float, float, float, float]
) -> np.ndarray:
    """(m,) table-plane distance of points (m, 2) to a square footprint ``(x0, y0, x1, y1)``;
    0 inside it, NaN for NaN points."""
    x0, y0, x1, y1 = footprint
    dx = np.maximum(np.maximum(x0 - points_xy[:, 0], points_xy[:, 0] - x1), 0.0)
    dy = np.maximum(np.maximum(y0 - points_xy[:, 1], points_xy[:, 1] - y1), 0.0)
    return np.hypot(dx, dy)


def hand_footprint_distance(
    hands_m: np.ndarray, footprint: tuple[float, float, float, float], hand_radius: float = 0.05
) -> float:
    """Table-plane distance (m) from the nearest seen hand's sphere to a square footprint
    ``(x0, y0, x1, y1)``; ``inf`` when no hand is seen."""
    hands = np.asarray(hands_m, dtype=np.float64).reshape(-1, 3)
    gap = footprint_distance(hands[:, :2], footprint) - hand_radius
    gap = gap[np.isfinite(gap)]
    return float(gap.min()) if len(gap) else math.inf


class SafetySupervisor:
    """Decides every step whether the robot must be paused, and keeps the run's counters:
    ``safety_stops`` (pause onsets), ``paused_seconds`` and ``min_distance`` (hand to arm)."""

    def __init__(self, workcell: Workcell, config: SafetyConfig | None = None) -> None:
        self.workcell = workcell
        self.config = config or SafetyConfig()
        self._footprints = [piece.footprint() for piece in workcell.workpieces]
        self._base = base_transform(workcell.robot)
        self._inspection_tips = np.array(
            [self.tool_tip(q) for q in inspection_joints(workcell)]
        ).reshape(-1, 3)
        self.paused = False
        self.safety_stops = 0
        self.paused_seconds = 0.0
        self.min_distance = math.inf
        self.last_distance = math.inf  # hand to arm at the latest update
        self.last_target_distance = math.inf
        self.last_approach_distance = math.inf  # tool tip to the target's inspection tip
        self._last_time: float | None = None
        self._last_danger = -math.inf

    def tool_tip(self, q: np.ndarray) -> np.ndarray:
        """(3,) world position of the tool's tip at joint pose ``q``."""
        flange = forward_kinematics(np.asarray(q, dtype=np.float64), self._base)
        return flange[:3, 3] + TOOL_LENGTH * flange[:3, 2]

    def danger(self, q: np.ndarray, target_workpiece: int | None, hands_m: np.ndarray) -> bool:
        """Whether the hands are too close now (no hysteresis; updates ``last_*`` distances).

        ``last_target_distance`` is the hand-to-target distance while the target check applies
        (on the final approach, module docstring), else inf."""
        c = self.config
        hands = np.asarray(hands_m, dtype=np.float64).reshape(-1, 3)
        self.last_distance = float(hand_arm_distance(q, hands, self.workcell, c.hand_radius))
        self.last_target_distance = math.inf
        self.last_approach_distance = math.inf
        if target_workpiece is not None:
            if not 0 <= target_workpiece < len(self._footprints):
                raise ValueError(
                    f"target_workpiece {target_workpiece} is not one of the workcell's "
                    f"{len(self._footprints)} workpieces"
                )
            tip = self._inspection_tips[target_workpiece]
            self.last_approach_distance = float(np.linalg.norm(self.tool_tip(q) - tip))
            if self.last_approach_distance <= c.approach_distance:
                footprint = self._footprints[target_workpiece]
                self.last_target_distance = hand_footprint_distance(hands, footprint, c.hand_radius)
        return self.last_distance < c.distance or self.last_target_distance < c.target_distance

    def update(
        self, time: float, q: np.ndarray, target_workpiece: int | None, hands_m: np.ndarray
    ) -> bool:
        """Observe the hands at ``time`` (s); returns True while the robot must be paused."""
        if self._last_time is not None:
            if time < self._last_time:
                raise ValueError(f"time went backwards: {time} after {self._last_time}")
            if self.paused:
                self.paused_seconds += time - self._last_time
        self._last_time = time
        too_close = self.danger(q, target_workpiece, hands_m)
        self.min_distance = min(self.min_distance, self.last_distance)
        if too_close:
            self._last_danger = time
            if not self.paused:
                self.paused = True
                self.safety_stops += 1
        elif self.paused and time - self._last_danger >= self.config.resume_after - 1e-9:
            self.paused = False
        return self.paused
