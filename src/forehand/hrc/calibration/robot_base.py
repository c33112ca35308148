"""The robot base's pose in the table frame from points its tool centre point touched.

Each point is known twice: in the table frame (a ChArUco corner of the placed board) and in the
robot's base frame (the TCP position the controller reports while the tip touches it). The rigid
transform table <- base that maps one set onto the other best in the least-squares sense is the
Kabsch solution: the SVD of the cross-covariance, with the sign of the last singular direction
flipped when the plain solution would be a reflection.

A level base. If the fitted base z axis is within ``LEVEL_TOLERANCE_DEGREES`` (0.1 degree) of the
table's z, the base is taken as level and refitted with a yaw about z only (plus translation):
that is how a UR10e is normally mounted, the workcell then keeps its plain ``base_yaw``, and the
touch noise on a board that spans only some decimetres (which alone tilts a free fit by about a
tenth of a degree) does not become a fake tilt. 0.1 degree tilts the tool by about 2 mm at the
UR10e's 1.3 m reach, the accuracy of touching a corner by hand. Otherwise the full rotation is
kept, as ``robot.base_rotation``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from forehand.hrc.arm.ur_pose import rotation_vector
from forehand.hrc.cell.workcell import RobotConfig

LEVEL_TOLERANCE_DEGREES = 0.1
MIN_SPREAD = 0.01  # metres: the points' RMS distance from their best line must exceed this


@dataclass(frozen=True, eq=False)
class BaseFit:
    """table <- base: ``table_point = R @ base_point + translation``."""

    R: np.ndarray  # 3x3
    translation: np.ndarray  # (3,) the base origin in the table frame, metres
    residuals: np.ndarray  # (n,) metres, distance of each mapped TCP point from its table point
    level: bool  # refitted as a yaw about z (the full fit tilted < LEVEL_TOLERANCE_DEGREES)
    tilt_degrees: float  # of the full fit's base z axis from the table's z
    free_rms: float  # metres, RMS residual of the full (unconstrained) fit

    @property
    def rms(self) -> float:
        return float(np.sqrt(np.mean(self.residuals**2)))

    @property
    def yaw(self) -> float:
        """rad, the heading of the base's x axis in the table plane."""
        return math.atan2(self.R[1, 0], self.R[0, 0])

    def apply(self, robot: RobotConfig) -> RobotConfig:
        """``robot`` mounted as fitted: ``base_yaw`` when level, else ``base_rotation``."""
        position = tuple(float(v) for v in self.translation)
        if self.level:
            return replace(robot, base_position=position, base_yaw=self.yaw, base_rotation=None)
        return replace(robot, base_position=position, base_rotation=tuple(float(v) for v in rotation_vector(self.R)))


def fit_base(
    table_points: np.ndarray,
    tcp_points: np.ndarray,
    level_tolerance_degrees: float = LEVEL_TOLERANCE_DEGREES,
) -> BaseFit:
    """Fit table <- base to (n, 3) table-frame points and the (n, 3) TCP positions (base frame)
    that touched them. Refuses fewer than 3 points and (nearly) collinear ones, naming why."""
    table = np.asarray(table_points, dtype=np.float64)
    tcp = np.asarray(tcp_points, dtype=np.float64)
    if table.shape != tcp.shape or table.ndim != 2 or table.shape[1] != 3:
        raise ValueError(f"need matching (n, 3) point sets, got {table.shape} and {tcp.shape}")
    if len(table) < 3:
        raise ValueError(
            f"{len(table)} point(s) given, at least 3 non-collinear points are needed to fix "
            "the base's rotation"
        )
    spread = _line_spread(table)
    if spread < MIN_SPREAD:
        raise ValueError(
            f"the points are (nearly) collinear: their RMS distance from one line is "
            f"{spread * 1000:.1f} mm (at least {MIN_SPREAD * 1000:.0f} mm is needed), so the "
            "rotation about that line is undetermined; touch corners that span a triangle"
        )
    R, t = kabsch(tcp, table)
    free_rms = _rms(tcp @ R.T + t - table)
    tilt = math.degrees(math.acos(float(np.clip(R[2, 2], -1.0, 1.0))))
    level = tilt < level_tolerance_degrees
    if level:
        R, t = yaw_fit(tcp, table)
    residuals = np.linalg.norm(tcp @ R.T + t - table, axis=-1)
    return BaseFit(R, t, residuals, level, tilt, free_rms)


def kabsch(source: np.ndarray, target: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Rotation R and translation t minimising sum |R source_i + t - target_i|^2 (proper R)."""
    cs, ct = source.mean(axis=0), target.mean(axis=0)
    H = (source - cs).T @ (target - ct)
    U, _, Vt = np.linalg.svd(H)
    d = np.sign(np.linalg.det(Vt.T @ U.T)) or 1.0  # -1: the plain solution is a reflection
    R = Vt.T @ np.diag([1.0, 1.0, d]) @ U.T
    return R, ct - R @ cs


def yaw_fit(source: np.ndarray, target: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The best rotation about z (and translation): 2-D Procrustes in x, y; z by the means."""
    cs, ct = source.mean(axis=0), target.mean(axis=0)
    a, b = (source - cs)[:, :2], (target - ct)[:, :2]
    yaw = math.atan2(float(np.sum(a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0])), float(np.sum(a * b)))
    c, s = math.cos(yaw), math.sin(yaw)
    R = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    return R, ct - R @ cs


def _line_spread(points: np.ndarray) -> float:
    """RMS distance of the points from their best-fitting line."""
    singular = np.linalg.svd(points - points.mean(axis=0), compute_uv=False)
    return float(np.sqrt(np.sum(singular[1:] ** 2) / len(points)))


def _rms(residual: np.ndarray) -> float:
    return float(np.sqrt(np.mean(np.sum(residual**2, axis=-1))))
