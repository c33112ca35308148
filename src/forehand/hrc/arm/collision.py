"""Does the arm stay above the table?

The arm is modelled as capsules around the segments between successive DH frame origins
(shoulder -> elbow -> wrist 1 -> wrist 2 -> wrist 3 -> flange) with UR10e-like radii
(:data:`~forehand.hrc.arm.ur10e.LINK_RADII`). Wherever a capsule is over the table's footprint
(grown by the capsule's radius) its surface must stay ``clearance`` above the table top; beyond
the table's edge it may go lower. The base and the shoulder column (frame 0 -> 1) are mounted at
table height and exempt. The check is exact for the capsule model: each segment is clipped to
the footprint in xy and, z being linear along it, its lowest point is a clipped end.
"""

from __future__ import annotations

import numpy as np

from forehand.hrc.arm.motion import JointTrajectory, Timeline
from forehand.hrc.arm.ur10e import LINK_RADII, base_transform, link_frames
from forehand.hrc.cell.workcell import Workcell

LINK_NAMES = ("upper_arm", "forearm", "wrist_1", "wrist_2", "wrist_3")
_RADII = LINK_RADII[1:]  # the capsules checked, one per LINK_NAMES entry


class CollisionError(ValueError):
    """A pose or motion that puts the arm into the table."""


def table_margins(q: np.ndarray, workcell: Workcell, clearance: float = 0.02) -> np.ndarray:
    """(..., 5) per link: lowest surface height over the table minus ``clearance`` (metres);
    ``inf`` where the link is nowhere over the table. Negative means in collision."""
    frames = link_frames(q, base_transform(workcell.robot))
    points = frames[..., 1:, :3, 3]  # (..., 6, 3): shoulder to flange
    p0, p1 = points[..., :-1, :], points[..., 1:, :]  # (..., 5, 3)
    half = np.array([workcell.table.length / 2, workcell.table.width / 2])
    lo, hi = _clip_to_box(p0[..., :2], p1[..., :2], half[None, :] + _RADII[:, None])
    over = lo <= hi
    lo, hi = np.where(over, lo, 0.0), np.where(over, hi, 0.0)
    z0, dz = p0[..., 2], p1[..., 2] - p0[..., 2]
    lowest = np.minimum(z0 + lo * dz, z0 + hi * dz) - _RADII - clearance
    return np.where(over, lowest, np.inf)


def arm_clears_table(
    q: np.ndarray, workcell: Workcell, clearance: float = 0.02
) -> bool | np.ndarray:
    """Whether the pose ``q`` (6,), or each of a batch (N, 6), keeps every link above the table."""
    clear = np.all(table_margins(q, workcell, clearance) > 0, axis=-1)
    return bool(clear) if np.ndim(clear) == 0 else clear


def check_trajectory(
    traj: JointTrajectory | Timeline, workcell: Workcell, dt: float = 0.01, clearance: float = 0.02
) -> None:
    """Sample ``traj`` (a move or a timeline: anything with ``sample(dt)``) every ``dt`` seconds
    and raise :class:`CollisionError` at the first sample where a link enters the table."""
    t, q = traj.sample(dt)
    margins = table_margins(q, workcell, clearance)  # (N, 5)
    bad = np.argwhere(margins <= 0)
    if len(bad):
        k, link = bad[0]
        raise CollisionError(
            f"t = {t[k]:.3f} s: {LINK_NAMES[link]} is {-margins[k, link] * 1000:.0f} mm too low "
            f"over the table (clearance {clearance} m)"
        )


def _clip_to_box(a: np.ndarray, b: np.ndarray, half: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Liang-Barsky: the parameter range [lo, hi] of segments a -> b (..., 2) inside the box
    |x| <= half[..., 0], |y| <= half[..., 1]; lo > hi where a segment misses it."""
    d = b - a
    with np.errstate(divide="ignore", invalid="ignore"):
        t1, t2 = (-half - a) / d, (half - a) / d
    parallel = d == 0
    inside = np.abs(a) <= half
    enter = np.where(parallel, np.where(inside, -np.inf, np.inf), np.minimum(t1, t2))
    leave = np.where(parallel, np.where(inside, np.inf, -np.inf), np.maximum(t1, t2))
    lo = np.maximum(0.0, enter.max(axis=-1))
    hi = np.minimum(1.0, leave.min(axis=-1))
    return lo, hi
