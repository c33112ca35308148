"""Closed-form inverse kinematics for the UR10e and the workcell's inspection poses.

``ur_analytic_ik`` gives all (up to 8) closed-form solutions in UR's base frame with the same DH
convention as :mod:`forehand.hrc.arm.ur10e` (its forward kinematics agrees with ours; the tests
check it), so targets only need the world -> base change. Among the solutions, and among the
2 pi shifts of each joint that the +-360 deg limits allow, :func:`solve_ik` keeps those inside
the joint limits that hold the arm above the table, and returns the one closest to a reference
pose in max joint distance (ties by the sum), which is what sets a movej's duration.

``ur_analytic_ik`` (the ``sim`` extra) is imported only when a pose is solved, so the planning
and safety code that imports this module loads without it.
"""

from __future__ import annotations

import math

import numpy as np

from forehand.hrc.arm.collision import arm_clears_table
from forehand.hrc.arm.ur10e import LOWER_LIMITS, UPPER_LIMITS, base_transform, forward_kinematics
from forehand.hrc.cell.workcell import RobotConfig, Workcell, Workpiece

_SHIFTS = 2 * math.pi * np.arange(-2, 3)  # candidate 2 pi multiples per joint


class UnreachableError(ValueError):
    """No joint-limited, table-clearing IK solution exists for a target."""


def tool_down_rotation(yaw: float) -> np.ndarray:
    """3x3 world rotation with the tool z axis along -z and its x axis at ``yaw`` about z."""
    c, s = math.cos(yaw), math.sin(yaw)
    return np.array([[c, s, 0.0], [s, -c, 0.0], [0.0, 0.0, -1.0]])


def home_tool_yaw(robot: RobotConfig) -> float:
    """Heading (rad, world) of the flange x axis at the home pose, projected on the table."""
    home = forward_kinematics(np.asarray(robot.home_joints), base_transform(robot))
    x = home[:3, 0]
    return math.atan2(x[1], x[0]) if math.hypot(x[0], x[1]) > 1e-6 else 0.0


def inspection_pose(workpiece: Workpiece, robot: RobotConfig) -> np.ndarray:
    """4x4 world pose of the flange at ``workpiece.inspection_point``, tool z pointing down and
    tool x at the home pose's heading (so the camera on the flange keeps the home orientation)."""
    T = np.eye(4)
    T[:3, :3] = tool_down_rotation(home_tool_yaw(robot))
    T[:3, 3] = workpiece.inspection_point
    return T


def ik_solutions(target_world: np.ndarray, robot: RobotConfig) -> np.ndarray:
    """(k, 6) all closed-form solutions (k <= 8, angles in (-pi, pi]) for a world flange pose."""
    try:
        from ur_analytic_ik import ur10e as analytic  # lazy: a compiled extra, see the module doc
    except ImportError as error:
        raise ImportError(
            f"solving the UR10e's inverse kinematics needs ur_analytic_ik ({error}); "
            "install forehand's sim extra: pip install 'forehand[sim]'"
        ) from None

    target_base = np.linalg.solve(base_transform(robot), np.asarray(target_world, dtype=float))
    solutions = analytic.inverse_kinematics(np.ascontiguousarray(target_base))
    solutions = np.array(solutions, dtype=np.float64).reshape(-1, 6)
    return solutions[np.all(np.isfinite(solutions), axis=1)]


def wrap_near(q: np.ndarray, reference: np.ndarray) -> np.ndarray:
    """Each joint of ``q`` (..., 6) shifted by the multiple of 2 pi that keeps it inside the
    limits and closest to ``reference``; NaN where no shift fits the limits."""
    candidates = np.asarray(q)[..., None] + _SHIFTS  # (..., 6, 5)
    inside = (candidates >= LOWER_LIMITS[:, None]) & (candidates <= UPPER_LIMITS[:, None])
    distance = np.where(inside, np.abs(candidates - np.asarray(reference)[:, None]), np.inf)
    best = np.take_along_axis(candidates, distance.argmin(axis=-1)[..., None], axis=-1)[..., 0]
    return np.where(np.isfinite(distance.min(axis=-1)), best, np.nan)


def solve_ik(
    target_world: np.ndarray,
    robot: RobotConfig,
    reference_q: np.ndarray | tuple[float, ...],
    workcell: Workcell | None = None,
    clearance: float = 0.02,
    name: str = "target",
) -> np.ndarray:
    """(6,) the valid solution for ``target_world`` (4x4, world) closest to ``reference_q``.

    Valid: inside the joint limits and, given ``workcell``, with the arm above its table
    (:func:`~forehand.hrc.arm.collision.arm_clears_table`). Raises :class:`UnreachableError`
    naming ``name`` when there is none.
    """
    reference = np.asarray(reference_q, dtype=np.float64)
    if reference.shape != (6,):
        raise ValueError(f"reference_q must have 6 angles, got shape {reference.shape}")
    solutions = ik_solutions(target_world, robot)
    if len(solutions) == 0:
        raise UnreachableError(f"{name}: outside the UR10e's workspace (no IK solution)")
    solutions = wrap_near(solutions, reference)
    solutions = solutions[np.all(np.isfinite(solutions), axis=1)]
    if workcell is not None and len(solutions):
        solutions = solutions[arm_clears_table(solutions, workcell, clearance)]
    if len(solutions) == 0:
        why = "the joint limits" if workcell is None else "the joint limits and the table"
        raise UnreachableError(f"{name}: no IK solution respects {why}")
    delta = np.abs(solutions - reference)
    order = np.lexsort((delta.sum(axis=1), delta.max(axis=1)))
    return solutions[order[0]]


def inspection_joints(workcell: Workcell, clearance: float = 0.02) -> np.ndarray:
    """(n, 6) the inspection pose of every workpiece, in the workcell's order.

    A workpiece's explicit ``inspection_joints`` are used as given. The others are solved
    independently, each closest to the home pose (the same reference for all, so the branch does
    not depend on the order the sequencer later picks). Then the 2 pi copy of each joint is
    chosen jointly: around the circular mean of the cell's solutions, itself taken nearest to
    home. Otherwise a row of pieces behind the robot straddles +-pi and neighbours land on
    opposite copies of the shoulder pan (a ~2 pi branch flip that inflates travel times).
    """
    robot = workcell.robot
    home = np.asarray(robot.home_joints, dtype=np.float64)
    solved = [piece.inspection_joints is None for piece in workcell.workpieces]
    poses = np.array(
        [
            solve_ik(inspection_pose(piece, robot), robot, home, workcell, clearance, piece.name)
            if free
            else np.asarray(piece.inspection_joints, dtype=np.float64)
            for piece, free in zip(workcell.workpieces, solved)
        ]
    ).reshape(-1, 6)
    free = np.array(solved)
    if free.any():
        centre = _circular_centre(poses[free], home)
        poses[free] = wrap_near(poses[free], centre)
    return poses


def _circular_centre(q: np.ndarray, home: np.ndarray) -> np.ndarray:
    """Per joint, the circular mean of ``q`` (n, 6) shifted by 2 pi to lie nearest ``home``
    (``home`` itself where the angles spread around the circle and have no mean)."""
    resultant = np.exp(1j * q).mean(axis=0)
    mean = np.where(np.abs(resultant) > 1e-3, np.angle(resultant), home)
    return mean + 2 * math.pi * np.round((home - mean) / (2 * math.pi))
