"""The arm along straight joint paths, tabulated: capsule chains by path coordinate.

A ``movej`` keeps the joints on the straight line from ``q0`` to ``q1`` whatever its timing (a
slowed move is the same path stretched in time, a move resumed after a pause re-plans from rest
along the rest of the same line). So where the arm is, and how fast each capsule point moves
per unit of path, depend only on the path and the path coordinate ``s`` in [0, 1]. A rollout
asks that for every candidate at every sample time; forward kinematics per ask costs more than
the rest of a rollout step. :class:`PathChains` evaluates each path's capsule chain
(:meth:`~forehand.hrc.safety.clearance.ArmClearance.chain_points`) once at ``INTERVALS + 1``
evenly spaced ``s`` and interpolates linearly between them, the points and their derivative
along the path ``dP/ds`` (central differences at the samples). The joint velocity being
``(q1 - q0) ds/dt``, a point's velocity is ``dP/ds ds/dt``. The cell's longest path turns a
joint 1.4 rad, 0.09 rad per interval: a point 1 m from the axis is off its arc by at most
1 m x 0.09^2 / 8 = 1 mm between samples.

The paths between the fixed poses (home, the inspection poses) are the same at every replan and
are tabulated once per clearance and pose set (:func:`pose_paths`); only the paths from the
robot's present joints are new each time.
"""

from __future__ import annotations

import weakref
from dataclasses import dataclass

import numpy as np

from forehand.hrc.safety.clearance import ArmClearance

INTERVALS = 16  # per path: the chain is evaluated at INTERVALS + 1 path coordinates


@dataclass(frozen=True)
class PathChains:
    """P straight joint paths ``q0[p] -> q0[p] + dq[p]``, their chains tabulated.

    ``start`` (P * INTERVALS, 8, 3): the chain at the start of each interval, ``delta`` (same
    shape): its change over the interval; ``slope`` and ``bend``: dP/ds at the interval's
    start and its change over it; ``reach`` (P,): the largest joint distance (the speed of
    the fastest joint is ``reach ds/dt``)."""

    q0: np.ndarray  # (P, 6)
    dq: np.ndarray  # (P, 6)
    start: np.ndarray
    delta: np.ndarray
    slope: np.ndarray
    bend: np.ndarray
    reach: np.ndarray

    @staticmethod
    def of(clearance: ArmClearance, q0: np.ndarray, q1: np.ndarray) -> PathChains:
        """The paths ``q0 -> q1`` ((P, 6) each)."""
        q0 = np.asarray(q0, dtype=np.float64).reshape(-1, 6)
        dq = np.asarray(q1, dtype=np.float64).reshape(-1, 6) - q0
        s = np.linspace(0.0, 1.0, INTERVALS + 1)
        chains = clearance.chain_points(q0[:, None, :] + s[None, :, None] * dq[:, None, :])
        shape = (-1, *chains.shape[2:])  # (P * INTERVALS, 8, 3)
        slopes = np.gradient(chains, s, axis=1, edge_order=2)  # dP/ds at the samples
        return PathChains(
            q0, dq, chains[:, :-1].reshape(shape), np.diff(chains, axis=1).reshape(shape),
            slopes[:, :-1].reshape(shape), np.diff(slopes, axis=1).reshape(shape),
            np.abs(dq).max(axis=-1),
        )  # fmt: skip

    @staticmethod
    def join(first: PathChains, second: PathChains) -> PathChains:
        """``first``'s paths, then ``second``'s (indices of ``second`` shift by its count)."""
        return PathChains(*(np.concatenate([getattr(first, f), getattr(second, f)])
                            for f in ("q0", "dq", "start", "delta", "slope", "bend",
                                      "reach")))  # fmt: skip

    @property
    def count(self) -> int:
        return len(self.q0)

    def at(self, path: np.ndarray, s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Chains (R, 8, 3) of paths ``path`` (R,) at path coordinates ``s`` (R,) and their
        derivative along the path, dP/ds (R, 8, 3)."""
        x = np.clip(s, 0.0, 1.0) * INTERVALS
        i = np.minimum(x.astype(np.int64), INTERVALS - 1)
        row = path * INTERVALS + i
        w = (x - i)[:, None, None]
        return self.start[row] + w * self.delta[row], self.slope[row] + w * self.bend[row]

    def joints(self, path: np.ndarray, s: np.ndarray) -> np.ndarray:
        """(R, 6) joints of paths ``path`` (R,) at ``s`` (R,)."""
        return self.q0[path] + s[:, None] * self.dq[path]


_POSE_PATHS: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()


def pose_paths(clearance: ArmClearance, poses: np.ndarray) -> PathChains:
    """The (m * m) paths between ``poses`` (m, 6), path ``i * m + j`` from pose ``i`` to pose
    ``j`` (no move for ``i == j``); remembered per ``clearance`` and pose set."""
    poses = np.asarray(poses, dtype=np.float64)
    known = _POSE_PATHS.setdefault(clearance, {})
    key = poses.tobytes()
    if key not in known:
        m = len(poses)
        q0 = np.repeat(poses, m, axis=0)
        q1 = np.tile(poses, (m, 1))
        known.clear()  # one pose set per clearance at a time (the workcell's)
        known[key] = PathChains.of(clearance, q0, q1)
    return known[key]
