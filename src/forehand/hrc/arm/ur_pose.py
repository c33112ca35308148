"""UR pose vectors ``[x, y, z, rx, ry, rz]`` (metres, axis-angle rad) of 4x4 transforms.

The inverse of :func:`forehand.hrc.arm.robot.pose_from_axis_angle`. The rotation goes through
a unit quaternion (Shepperd's method: the largest of its four components is computed first),
so it stays exact near 0 and near pi, where ``arccos`` of the trace loses the axis. The angle
is in [0, pi], as a UR controller reports it.
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ["axis_angle_pose", "rotation_vector"]


def rotation_vector(R: np.ndarray) -> np.ndarray:
    """(3,) rotation vector (unit axis times angle in [0, pi]) of a (3, 3) rotation matrix."""
    R = np.asarray(R, dtype=np.float64)
    if R.shape != (3, 3) or not np.all(np.isfinite(R)):
        raise ValueError(f"a rotation matrix is 3 x 3 finite numbers, got shape {R.shape}")
    trace = R[0, 0] + R[1, 1] + R[2, 2]
    candidates = (trace, R[0, 0], R[1, 1], R[2, 2])
    k = int(np.argmax(candidates))
    if k == 0:
        w = 0.5 * math.sqrt(max(1.0 + trace, 0.0))
        x, y, z = (
            (R[2, 1] - R[1, 2]) / (4 * w),
            (R[0, 2] - R[2, 0]) / (4 * w),
            (R[1, 0] - R[0, 1]) / (4 * w),
        )
    else:
        i, j, m = k - 1, k % 3, (k + 1) % 3
        v = [0.0, 0.0, 0.0]
        v[i] = 0.5 * math.sqrt(max(1.0 + R[i, i] - R[j, j] - R[m, m], 0.0))
        v[j] = (R[j, i] + R[i, j]) / (4 * v[i])
        v[m] = (R[m, i] + R[i, m]) / (4 * v[i])
        w = (R[m, j] - R[j, m]) / (4 * v[i])
        x, y, z = v
    if w < 0:  # the same rotation with the angle in [0, pi]
        w, x, y, z = -w, -x, -y, -z
    s = math.sqrt(x * x + y * y + z * z)
    if s == 0.0:
        return np.zeros(3)
    angle = 2.0 * math.atan2(s, w)
    return np.array([x, y, z]) * (angle / s)


def axis_angle_pose(T: np.ndarray) -> np.ndarray:
    """(6,) UR pose ``[x, y, z, rx, ry, rz]`` of a (4, 4) transform."""
    T = np.asarray(T, dtype=np.float64)
    if T.shape != (4, 4):
        raise ValueError(f"a pose transform is 4 x 4, got shape {T.shape}")
    return np.concatenate([T[:3, 3], rotation_vector(T[:3, :3])])
