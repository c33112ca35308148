"""The hand-to-arm surface gap for many hand points at a few fixed arm poses, compiled.

:meth:`~forehand.hrc.safety.clearance.ArmClearance.serving_all` measures every sampled hand
point of a forecast (a few hundred a replan) against the arm at every inspection pose; in numpy
the (poses, points, capsules, 3) arrays cost 1.5 ms a replan, a quarter of a planning step. This
is :func:`~forehand.hrc.safety.supervisor.hand_arm_distance`'s arithmetic point by point.
"""

from __future__ import annotations

import math

import numpy as np

from forehand.jit import njit


@njit(cache=True, error_model="numpy")
def nearest_on_segment(p0, p1, p2, a0, a1, a2, b0, b1, b2):  # pragma: no cover - compiled
    """The point of segment ``a -> b`` nearest ``p``: its coordinate ``t`` in [0, 1] along the
    segment, the offset ``p`` minus that point (3 floats) and the distance (the arithmetic of
    the supervisor's ``hand_arm_distance``, one point and one capsule axis)."""
    d0, d1, d2 = b0 - a0, b1 - a1, b2 - a2
    length2 = max(d0 * d0 + d1 * d1 + d2 * d2, 1e-18)
    t = ((p0 - a0) * d0 + (p1 - a1) * d1 + (p2 - a2) * d2) / length2
    t = min(max(t, 0.0), 1.0)
    o0, o1, o2 = p0 - (a0 + t * d0), p1 - (a1 + t * d1), p2 - (a2 + t * d2)
    return t, o0, o1, o2, math.sqrt(o0 * o0 + o1 * o1 + o2 * o2)


@njit(cache=True, error_model="numpy")
def nearest_capsule_gaps(starts, ends, radii, hands, hand_radius):  # pragma: no cover - compiled
    """(n, m) surface gap (m) from hand ``hands[j]`` (m, 3) to the nearest capsule of pose ``i``
    (capsule ``s`` from ``starts[i, s]`` to ``ends[i, s]``, (n, S, 3), radius ``radii[s]``),
    less ``hand_radius``; ``inf`` for a hand with a NaN coordinate."""
    n, segments = starts.shape[0], starts.shape[1]
    m = hands.shape[0]
    gaps = np.empty((n, m))
    for i in range(n):
        for j in range(m):
            best = math.inf
            for s in range(segments):
                a, b = starts[i, s], ends[i, s]
                distance = nearest_on_segment(hands[j, 0], hands[j, 1], hands[j, 2],
                                              a[0], a[1], a[2], b[0], b[1], b[2])[4]  # fmt: skip
                gap = distance - radii[s] - hand_radius
                if gap < best:  # (a NaN gap is never less: the hand counts as none)
                    best = gap
            gaps[i, j] = best
    return gaps
