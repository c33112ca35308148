"""UR10e kinematics from Universal Robots' published DH parameters (:mod:`forehand.hrc.arm.dh`).

Standard (distal) DH: joint ``i`` contributes ``Rz(q_i) Tz(d_i) Tx(a_i) Rx(alpha_i)``. The base
frame is UR's ``base`` (z up along the shoulder-pan axis); the last frame is the tool flange
(z out of the flange face). Everything here accepts a single pose ``(6,)`` or a batch ``(..., 6)``.
"""

from __future__ import annotations

import math

import numpy as np

from forehand.hrc.arm.dh import UR10E_A, UR10E_ALPHA, UR10E_D
from forehand.hrc.arm.recent_poses import RecentPoses, pose_key
from forehand.hrc.cell.workcell import RobotConfig

A = np.array(UR10E_A)
D = np.array(UR10E_D)
ALPHA = np.array(UR10E_ALPHA)

JOINT_NAMES = ("shoulder_pan", "shoulder_lift", "elbow", "wrist_1", "wrist_2", "wrist_3")
# UR's ROS 2 description: +-360 deg, the elbow +-180 deg.
LOWER_LIMITS = np.array(
    [-2 * math.pi, -2 * math.pi, -math.pi, -2 * math.pi, -2 * math.pi, -2 * math.pi]
)
UPPER_LIMITS = -LOWER_LIMITS
VELOCITY_LIMITS = np.radians([120.0, 120.0, 180.0, 180.0, 180.0, 180.0])  # rad/s

# Capsule radii (m) of the links between successive frames, roughly the UR10e's tube sizes:
# shoulder, upper arm, forearm, wrist 1, wrist 2, wrist 3 to the flange.
LINK_RADII = np.array([0.075, 0.06, 0.05, 0.045, 0.045, 0.045])


def dh_transforms(q: np.ndarray) -> np.ndarray:
    """(..., 6, 4, 4): each joint's DH transform from frame i-1 to frame i."""
    q = np.asarray(q, dtype=np.float64)
    c, s = np.cos(q), np.sin(q)
    ca, sa = np.cos(ALPHA), np.sin(ALPHA)
    T = np.zeros(q.shape + (4, 4))
    T[..., 0, 0], T[..., 0, 1], T[..., 0, 2], T[..., 0, 3] = c, -s * ca, s * sa, A * c
    T[..., 1, 0], T[..., 1, 1], T[..., 1, 2], T[..., 1, 3] = s, c * ca, -c * sa, A * s
    T[..., 2, 1], T[..., 2, 2], T[..., 2, 3] = sa, ca, D
    T[..., 3, 3] = 1.0
    return T


_RECENT_FRAMES = RecentPoses(4)


def link_frames(q: np.ndarray, base: np.ndarray | None = None) -> np.ndarray:
    """(..., 7, 4, 4): the base frame then frames 1..6 (6 = flange), in the base frame or,
    with ``base`` (world <- base, see :func:`base_transform`), in the world frame. The last
    few single poses' frames are remembered (a copy of the same computation's result): within
    one loop step the robot's observation, the supervisor's tool tip and the arm's capsules
    ask for the same pose."""
    q = np.asarray(q, dtype=np.float64)
    if q.shape != (6,):
        return _link_frames(q, base)
    return _RECENT_FRAMES.get(pose_key(q, base), lambda: _link_frames(q, base)).copy()


def _link_frames(q: np.ndarray, base: np.ndarray | None) -> np.ndarray:
    steps = dh_transforms(q)
    first = np.broadcast_to(
        np.eye(4) if base is None else np.asarray(base), steps.shape[:-3] + (4, 4)
    )
    frames = [first]
    for i in range(6):
        frames.append(frames[-1] @ steps[..., i, :, :])
    return np.stack(frames, axis=-3)


def forward_kinematics(q: np.ndarray, base: np.ndarray | None = None) -> np.ndarray:
    """(..., 4, 4) flange pose in the base frame (or the world frame, given ``base``)."""
    return link_frames(q, base)[..., -1, :, :]


def base_transform(robot: RobotConfig) -> np.ndarray:
    """World <- base: translation ``robot.base_position``, rotation ``robot.base_rotation`` (a
    rotation vector) when calibrated, else ``robot.base_yaw`` about z."""
    T = np.eye(4)
    if robot.base_rotation is not None:
        T[:3, :3] = rotation_matrix(np.asarray(robot.base_rotation, dtype=np.float64))
    else:
        c, s = math.cos(robot.base_yaw), math.sin(robot.base_yaw)
        T[:2, :2] = [[c, -s], [s, c]]
    T[:3, 3] = robot.base_position
    return T


def rotation_matrix(rotation_vector: np.ndarray) -> np.ndarray:
    """(3, 3) rotation of a rotation vector (axis times angle, rad), by Rodrigues' formula."""
    r = np.asarray(rotation_vector, dtype=np.float64)
    theta = float(np.linalg.norm(r))
    K = np.array([[0.0, -r[2], r[1]], [r[2], 0.0, -r[0]], [-r[1], r[0], 0.0]])
    if theta < 1e-8:  # the coefficients by their series, exact to double precision
        a, b = 1.0 - theta * theta / 6.0, 0.5 - theta * theta / 24.0
    else:
        a, b = math.sin(theta) / theta, (1.0 - math.cos(theta)) / (theta * theta)
    return np.eye(3) + a * K + b * (K @ K)


def within_limits(q: np.ndarray, tol: float = 1e-9) -> np.ndarray:
    """Whether each pose in ``q`` (..., 6) lies inside the joint position limits."""
    q = np.asarray(q, dtype=np.float64)
    return np.all((q >= LOWER_LIMITS - tol) & (q <= UPPER_LIMITS + tol), axis=-1)
