"""Busy intervals of workpieces along hand tracks, and the free service windows between them.

A track sample at time ``t`` is *near* workpiece ``w`` when its distance to ``w``'s square
footprint (0 inside it) is at most ``safety_radius + growth(t)``, or, robot-aware (with an
:class:`~forehand.hrc.safety.clearance.ArmClearance`), when the safety supervisor's margin with
the robot serving ``w`` would be at most ``clearance_margin + growth(t)``; ``growth(t) =
min(uncertainty_growth * (t - t0), max_growth)``. Each run of consecutive near samples, from time
``t_a`` to ``t_b``, makes ``w`` busy over ``[t_a - time_margin, t_b + time_margin]``; a single near
sample gives ``[t - time_margin, t + time_margin]``. Intervals of both hands are merged, and
clipped at ``t0 + horizon`` (beyond it nothing is known, so nothing is busy).

:func:`free_windows` turns a workpiece's busy intervals into the windows in which the robot may
*start* its service so that the whole service avoids them.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from forehand.hrc.cell.workcell import Workcell
from forehand.hrc.planning.occupancy_config import OccupancyConfig
from forehand.hrc.planning.tracks import Track, track_samples
from forehand.hrc.safety.clearance import ArmClearance
from forehand.hrc.safety.supervisor import footprint_distance

Interval = tuple[float, float]


def merge_intervals(intervals: Sequence[Interval]) -> list[Interval]:
    """Sorted union of closed intervals (touching ones merge)."""
    merged: list[list[float]] = []
    for a, b in sorted((float(a), float(b)) for a, b in intervals):
        if merged and a <= merged[-1][1]:
            merged[-1][1] = max(merged[-1][1], b)
        else:
            merged.append([a, b])
    return [(a, b) for a, b in merged]


def _busy_runs(times: np.ndarray, near: np.ndarray, margin: float) -> list[Interval]:
    """[t_a - margin, t_b + margin] for each run of consecutive True in ``near``."""
    if not near.any():
        return []
    padded = np.concatenate([[False], near, [False]]).astype(np.int8)
    edges = np.diff(padded)
    starts, ends = np.flatnonzero(edges == 1), np.flatnonzero(edges == -1) - 1
    return [(float(times[a]) - margin, float(times[b]) + margin) for a, b in zip(starts, ends)]


def near_workpieces(
    samples: np.ndarray,
    times: np.ndarray,
    t0: float,
    workcell: Workcell,
    config: OccupancyConfig,
    clearance: ArmClearance | None = None,
) -> np.ndarray:
    """(n, m) bool: track sample ``j`` (points (m, 2) at ``times`` (m,)) is near workpiece ``i``
    (the rule in the module docstring); NaN samples are near nothing."""
    growth = np.minimum(config.uncertainty_growth * np.maximum(times - t0, 0), config.max_growth)
    if clearance is None:
        distance = np.stack(
            [footprint_distance(samples, p.footprint()) for p in workcell.workpieces]
        )
        return distance <= config.safety_radius + growth
    return clearance.serving_all(samples) <= config.clearance_margin + growth


def track_intervals(
    groups: Sequence[Sequence[Track]],
    t0: float,
    workcell: Workcell,
    config: OccupancyConfig,
    clearance: ArmClearance | None = None,
) -> list[list[list[Interval]]]:
    """Per group of sampled hand tracks (e.g. both hands, one group per planning cycle), per
    workpiece, the merged busy intervals (absolute s). The samples of all groups are measured
    against all workpieces in one batch (the clearance is the costly part)."""
    end = t0 + config.horizon
    flat = [track for group in groups for track in group]
    sizes = [len(times) for times, _ in flat]
    near_all = np.zeros((len(workcell.workpieces), 0), dtype=bool)
    if sum(sizes):
        times = np.concatenate([times for times, _ in flat])
        samples = np.concatenate([samples.reshape(-1, 2) for _, samples in flat])
        near_all = near_workpieces(samples, times, t0, workcell, config, clearance)
    bounds = np.cumsum([0, *sizes])
    result = []
    for g, group in enumerate(groups):
        raw: list[list[Interval]] = [[] for _ in workcell.workpieces]
        first = sum(len(other) for other in groups[:g])
        for i, (times, _) in enumerate(group):
            near = near_all[:, bounds[first + i] : bounds[first + i + 1]]
            for w in range(len(raw)):
                raw[w].extend(_busy_runs(times, near[w], config.time_margin))
        result.append(
            [merge_intervals([(a, min(b, end)) for a, b in busy if a < end]) for busy in raw]
        )
    return result


def busy_intervals(
    points: np.ndarray,
    key_times: np.ndarray,
    usable: np.ndarray,
    t0: float,
    workcell: Workcell,
    config: OccupancyConfig,
    hold: bool = True,
    clearance: ArmClearance | None = None,
) -> list[list[Interval]]:
    """Per workpiece, the merged busy intervals (absolute s) of both hands' key points
    ``points`` (2, K, 2) at ``key_times`` (K,), the ``usable`` (2, K) ones only, as tracks
    (:func:`forehand.hrc.planning.tracks.track_samples`, ``hold``: contact hold and persistence)."""
    tracks = [track_samples(points[h], key_times, usable[h], hold, config) for h in range(2)]
    return track_intervals([tracks], t0, workcell, config, clearance)[0]


def free_windows(
    busy: Sequence[Interval],
    horizon_start: float,
    horizon_end: float,
    service_time: float = 0.0,
) -> list[Interval]:
    """Start-of-service windows in ``[horizon_start, inf)`` that avoid every busy interval.

    A visit of ``service_time`` s starting at t is allowed only if [t, t + s] meets no busy
    interval. Busy intervals are clipped to ``[horizon_start, horizon_end]`` (nothing is known
    after ``horizon_end``, so it is free); each free gap (a, b) between them becomes the start
    window [a, b - s], dropped if b - s < a; the gap after the last busy interval is [a, inf).
    Windows that would touch (a zero-length busy interval with s = 0) are merged, so the result
    is sorted and disjoint, as :class:`~forehand.sequencing.problem.ProblemData` requires.
    """
    if not (math.isfinite(horizon_start) and horizon_end >= horizon_start):
        raise ValueError(
            f"free_windows needs a finite horizon_start <= horizon_end, "
            f"got [{horizon_start}, {horizon_end}]"
        )
    if not (math.isfinite(service_time) and service_time >= 0):
        raise ValueError(f"service_time must be finite and non-negative, got {service_time}")
    for a, b in busy:
        if not (math.isfinite(a) and math.isfinite(b)) or a > b:
            raise ValueError(f"busy interval ({a}, {b}) must be finite with start <= end")
    clipped = [
        (max(a, horizon_start), min(b, horizon_end))
        for a, b in busy
        if b >= horizon_start and a <= horizon_end
    ]
    windows: list[Interval] = []
    free_from = horizon_start
    for a, b in merge_intervals(clipped):
        # Gap [free_from, a]: the service must end by a.
        if a > free_from and a - service_time >= free_from:
            windows.append((free_from, a - service_time))
        free_from = max(free_from, b)
    windows.append((free_from, math.inf))
    result: list[Interval] = []
    for a, b in windows:
        if result and a <= result[-1][1]:
            result[-1] = (result[-1][0], max(result[-1][1], b))
        else:
            result.append((a, b))
    return result


def relative_intervals(busy: Sequence[Interval], now: float) -> list[Interval]:
    """``busy`` in seconds from ``now``, those already over dropped."""
    return [(a - now, b - now) for a, b in busy if b - now >= 0]
