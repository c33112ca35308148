"""How close predicted hands come to what the safety supervisor would stop the robot for.

The supervisor (:mod:`forehand.hrc.safety.supervisor`) pauses the robot while a hand is within
``distance`` of any arm link or the tool, or within ``target_distance`` of the target workpiece's
footprint on the final approach and during the service. A planner that wants the robot never to
be paused must therefore keep the *arm*, not just the target, away from where hands are going:
a hand reaching for the neighbouring workpiece, or passing under the arm's path, stops the robot
as surely as a hand on its target. :class:`ArmClearance` measures, for table-plane hand points,

* :meth:`ArmClearance.serving`: the margin left while the robot serves workpiece ``w`` (the arm at
  ``w``'s inspection pose, the target check on): negative means the supervisor would stop it;
* :meth:`ArmClearance.at_joints`: the margin left by the arm alone at joint poses ``q``,
  for the moves between workpieces.

Forecast hands are points on the table plane (the forecaster sees an image); they are lifted to
``hand_height`` above the table top, about a hand carried over the table (a hand lying lower is
further from an arm above it, so this errs on the safe side for the arm).
"""

from __future__ import annotations

import numpy as np

from forehand.hrc.arm.ik import inspection_joints
from forehand.hrc.safety.supervisor import TOOL_LENGTH, SafetyConfig, footprint_distance, hand_arm_distance
from forehand.hrc.arm.ur10e import base_transform, forward_kinematics
from forehand.hrc.cell.workcell import Workcell

# m above the table top assumed for a forecast (2D) hand point: a hand lifted mid-reach (a reach
# arcs about 6 cm above the workpiece tops), the closest a hand gets to an arm above it.
HAND_HEIGHT = 0.10


class ArmClearance:
    """The supervisor's two distance checks, evaluated ahead of time for hypothetical hands."""

    def __init__(
        self,
        workcell: Workcell,
        safety: SafetyConfig | None = None,
        hand_height: float = HAND_HEIGHT,
    ) -> None:
        self.workcell = workcell
        self.safety = safety or SafetyConfig()
        self.hand_height = float(hand_height)
        self.inspection_q = inspection_joints(workcell)  # (n, 6)
        self._footprints = [piece.footprint() for piece in workcell.workpieces]
        self._base = base_transform(workcell.robot)

    def lift(self, points_xy: np.ndarray) -> np.ndarray:
        """(..., 3) table-plane points (..., 2) at ``hand_height``."""
        points_xy = np.asarray(points_xy, dtype=np.float64)
        z = np.full(points_xy.shape[:-1] + (1,), self.hand_height)
        return np.concatenate([points_xy, z], axis=-1)

    def at_joints(self, q: np.ndarray, points_xy: np.ndarray) -> np.ndarray:
        """(m,) arm-only margin (m) of hand points (m, 2) from the arm at joints ``q``, one pose
        (6,) for all points or one pose per point (m, 6): the hand-to-arm surface distance minus
        the supervisor's ``distance``; negative = the supervisor would stop the robot."""
        hands = self.lift(points_xy)[:, None, :]  # (m, 1, 3): one hand per query
        gap = hand_arm_distance(np.asarray(q, dtype=np.float64), hands, self.workcell,
                                self.safety.hand_radius)  # fmt: skip
        return gap - self.safety.distance

    def arm_margins(self, q: np.ndarray, points_xy: np.ndarray) -> np.ndarray:
        """(...) arm-only margin (m) of the nearest of H hand points (..., H, 2) from the arm at
        joints ``q`` (..., 6), batched (e.g. candidates x times); NaN points are no hand (inf)."""
        gap = hand_arm_distance(np.asarray(q, dtype=np.float64), self.lift(points_xy),
                                self.workcell, self.safety.hand_radius)  # fmt: skip
        return gap - self.safety.distance

    def target_margins(self, workpieces: np.ndarray, points_xy: np.ndarray) -> np.ndarray:
        """(...) :meth:`target` margin of the nearest of H hand points (..., H, 2) from the
        footprints of ``workpieces`` (...) (ints), batched; NaN points are no hand (inf)."""
        corners = np.asarray(self._footprints, dtype=np.float64)[np.asarray(workpieces)]
        x0, y0, x1, y1 = (corners[..., None, i] for i in range(4))  # (..., 1) each
        points = np.asarray(points_xy, dtype=np.float64)
        dx = np.maximum(np.maximum(x0 - points[..., 0], points[..., 0] - x1), 0.0)
        dy = np.maximum(np.maximum(y0 - points[..., 1], points[..., 1] - y1), 0.0)
        gap = np.fmin.reduce(np.hypot(dx, dy), axis=-1, initial=np.inf)  # NaN points skipped
        return gap - self.safety.hand_radius - self.safety.target_distance

    def target(self, workpiece: int, points_xy: np.ndarray) -> np.ndarray:
        """(m,) the target check's margin (m): the hand's table-plane distance to ``workpiece``'s
        footprint minus the hand radius and the supervisor's ``target_distance``."""
        points_xy = np.asarray(points_xy, dtype=np.float64).reshape(-1, 2)
        gap = footprint_distance(points_xy, self._footprints[workpiece])
        return gap - self.safety.hand_radius - self.safety.target_distance

    def approaching(self, workpiece: int, q: np.ndarray) -> np.ndarray:
        """(m,) bool for joint poses ``q`` (m, 6): the tool tip is within the supervisor's
        ``approach_distance`` of its tip at ``workpiece``'s inspection pose (the target check
        applies there)."""
        tips = self._tool_tips(np.asarray(q, dtype=np.float64).reshape(-1, 6))
        goal = self._tool_tips(self.inspection_q[workpiece][None])[0]
        return np.linalg.norm(tips - goal, axis=-1) <= self.safety.approach_distance

    def _tool_tips(self, q: np.ndarray) -> np.ndarray:
        flange = forward_kinematics(q, self._base)
        return flange[..., :3, 3] + TOOL_LENGTH * flange[..., :3, 2]

    def serving(self, workpiece: int, points_xy: np.ndarray) -> np.ndarray:
        """(m,) margin (m) of hand points (m, 2) while the robot serves ``workpiece``: the lesser
        of the arm margin at its inspection pose and the target-footprint margin."""
        if not 0 <= workpiece < len(self._footprints):
            raise ValueError(
                f"workpiece {workpiece} is not one of the workcell's {len(self._footprints)}"
            )
        points_xy = np.asarray(points_xy, dtype=np.float64).reshape(-1, 2)
        arm = self.at_joints(self.inspection_q[workpiece], points_xy)
        return np.minimum(arm, self.target(workpiece, points_xy))

    def serving_all(self, points_xy: np.ndarray) -> np.ndarray:
        """(n, m) :meth:`serving` margins of points (m, 2) for every workpiece at once."""
        points_xy = np.asarray(points_xy, dtype=np.float64).reshape(-1, 2)
        hands = self.lift(points_xy)[:, None, :]  # (m, 1, 3): one hand per query
        gap = hand_arm_distance(self.inspection_q[:, None, :], hands, self.workcell,
                                self.safety.hand_radius)  # fmt: skip
        arm = gap - self.safety.distance  # (n, m)
        target = np.stack([self.target(w, points_xy) for w in range(len(self._footprints))])
        return np.minimum(arm, target)
