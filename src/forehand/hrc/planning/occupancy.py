"""From a hand forecast to the sequencer's problem: busy intervals per workpiece, time windows.

Two mappings build a :class:`forehand.sequencing.dynamic.DynamicInstance` from a
:class:`forehand.forecasting.forecast.HandForecast`:

* :func:`dynamic_instance` (ours): each hand's five key points are put on the table plane (metres),
  a workpiece is *busy* while a hand is predicted within a safety radius of its footprint (the
  radius grows with the look-ahead, the interval is padded by a time margin), and each
  workpiece's time windows are the times at which the robot may *start* its service so that the
  whole service avoids every busy interval. Several windows per node where a hand comes and goes;
  travel times are the robot's joint-move times (:mod:`forehand.hrc.arm.travel`); seconds from now.
* :func:`paper_instance` (the paper's, for comparison): 4 fixed image regions, a 40 x 40 px square
  per hand point, window [5000, 20000] for an occupied region and [0, 5000] for a free one, pixel
  distances as travel costs (shared/reference/paper_system.md).

How a workpiece becomes busy (:func:`occupancy_intervals`)
---------------------------------------------------------
Per hand, the *usable* key points are those whose existence probability is at least
``probability_threshold`` and whose position is finite (NaN positions are unknown: skipped with a
warning). The hand is assumed to move along the straight segment from one usable key point to
the next usable one (skipping, i.e. bridging, unusable key points in between) at constant speed,
position and time interpolated linearly, taking at most ``max_move_seconds`` (a human reach): over
a longer gap (in practice the one before a contact seconds away) the hand waits at the earlier key
point for ``persist_seconds``, its whereabouts are then unknown, and it reaches the later point in
the last ``max_move_seconds`` before it (an unknown stretch occupies nothing). After the contact
key point (if usable) it stays at the contact point for ``hold_after_contact`` seconds, and after
the last usable key point (or the hold) for ``persist_seconds``; before the first usable key
point and after that nothing is assumed. This track is sampled at most ``sample_spacing`` metres
and ``sample_interval`` seconds apart (key points are always samples). A sample at time ``t`` is
*near* workpiece ``w`` when its distance to ``w``'s square footprint (0 inside it) is at most
``safety_radius + growth(t)``, or, robot-aware (with an
:class:`~forehand.hrc.safety.clearance.ArmClearance`), when the safety supervisor's margin with the
robot serving ``w`` would be at most ``clearance_margin + growth(t)``; ``growth(t) =
min(uncertainty_growth * (t - t0), max_growth)``. Each run of consecutive near samples, from time
``t_a`` to ``t_b``, makes ``w`` busy over ``[t_a - time_margin, t_b + time_margin]``; a single near
sample gives ``[t - time_margin, t + time_margin]``. Intervals of both hands are merged, and
clipped at ``t0 + horizon`` (beyond it nothing is known, so nothing is busy).
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Sequence
from dataclasses import dataclass, fields

import numpy as np

from forehand.forecasting.forecast import HandForecast
from forehand.sequencing.dynamic import Cycle, DynamicInstance

from forehand.hrc.cell.camera import Camera
from forehand.hrc.safety.clearance import ArmClearance
from forehand.hrc.safety.supervisor import footprint_distance
from forehand.hrc.arm.travel import service_times, travel_time_matrix
from forehand.hrc.cell.workcell import Workcell

Interval = tuple[float, float]
CONTACT_KEY = 4
NUM_KEYS = 5

# The paper's mapping (shared/reference/paper_system.md).
PAPER_FRAME_WIDTH = 320
PAPER_NUM_REGIONS = 4
PAPER_REGION_Y = (100.0, 200.0)
PAPER_HAND_SQUARE = 40.0
PAPER_DEPOT = (160.0, 80.0)
PAPER_SPLIT = 5000.0  # 0.5 scaled by 10000: free regions [0, 5000], occupied [5000, 20000]
PAPER_END = 20000.0  # 2.0 scaled by 10000


@dataclass(frozen=True)
class OccupancyConfig:
    """How a hand forecast marks workpieces busy (see the module docstring)."""

    safety_radius: float = 0.15  # m: a hand point this close to a footprint occupies it
    probability_threshold: float = 0.5  # key points with lower existence probability are ignored
    time_margin: float = 0.3  # s added before and after each busy interval
    uncertainty_growth: float = 0.02  # m per s of look-ahead added to the radius (or margin)
    max_growth: float = 0.05  # m: the growth stops here (a far contact would cover the table)
    sample_spacing: float = 0.01  # m between samples along a segment between key points
    sample_interval: float = 0.05  # s between samples along a segment (and the contact hold)
    horizon: float = 10.0  # s after t0 beyond which nothing is known
    hold_after_contact: float = 1.0  # s the hand stays at its contact point
    max_move_seconds: float = 1.5  # s: a longer gap between key points is a wait, then a move
    # With an ArmClearance (robot-aware occupancy): a hand point occupies a workpiece when the
    # supervisor's margin while the robot serves it would be below this (m), plus the growth.
    clearance_margin: float = 0.03
    # s the hand is assumed to stay at its last known key point (the forecast says nothing after)
    persist_seconds: float = 0.5

    def __post_init__(self) -> None:
        positive = ("sample_spacing", "sample_interval", "horizon", "max_move_seconds")
        for f in fields(self):
            value = getattr(self, f.name)
            if isinstance(value, bool) or not isinstance(value, (int, float)):
                raise ValueError(f"occupancy.{f.name} must be a number, got {value!r}")
            if not math.isfinite(value):
                raise ValueError(f"occupancy.{f.name} must be finite, got {value}")
            if f.name in positive and value <= 0:
                raise ValueError(f"occupancy.{f.name} must be positive, got {value}")
            if value < 0:
                raise ValueError(f"occupancy.{f.name} must be non-negative, got {value}")
        if self.probability_threshold > 1:
            raise ValueError(
                f"occupancy.probability_threshold must be in [0, 1], got {self.probability_threshold}"
            )


# --------------------------------------------------------------------------------------------
# Hands on the table


def _check_frame(forecast: HandForecast, camera: Camera) -> None:
    forecast_size = tuple(int(v) for v in forecast.frame_size)
    if forecast_size != tuple(camera.size):
        raise ValueError(
            f"forecast frame_size {forecast_size} (height, width) does not match the camera's "
            f"image size {tuple(camera.size)}"
        )


def hand_points_m(forecast: HandForecast, camera: Camera, height: float = 0.0) -> np.ndarray:
    """(2, 5, 2) table-plane points (metres, world x, y) of both hands at the five key times.

    Uses ``forecast.positions_m`` when present; otherwise back-projects ``positions_px`` through
    ``camera`` onto the plane z = ``height``, which needs the forecast's ``frame_size`` to be the
    camera's image size (ValueError naming both otherwise). Unknown points are NaN.
    """
    if forecast.positions_m is not None:
        points = np.asarray(forecast.positions_m, dtype=np.float64)
        if points.shape != (2, NUM_KEYS, 2):
            raise ValueError(f"forecast positions_m must have shape (2, 5, 2), got {points.shape}")
        return points.copy()
    _check_frame(forecast, camera)
    pixels = np.asarray(forecast.positions_px, dtype=np.float64)
    if pixels.shape != (2, NUM_KEYS, 2):
        raise ValueError(f"forecast positions_px must have shape (2, 5, 2), got {pixels.shape}")
    with np.errstate(invalid="ignore"):
        world = camera.pixel_to_plane(pixels, height)
    return world[..., :2]


def anchor_to_observed(
    forecast: HandForecast, hands_now_m: np.ndarray, camera: Camera, threshold: float = 0.5
) -> HandForecast:
    """The forecast with each hand's key points shifted so that its first key point (p3, one
    frame after the observation) lies on the hand seen now: the forecaster is kept for where
    the hand *goes*, the perception (which the safety supervisor needs anyway, and which is
    far more precise) for where it *is*. A hand not seen now (NaN row), or whose p3 is unlikely
    or unknown, is left as forecast. ``hands_now_m``: (2, 3) or (2, 2) metres."""
    points = hand_points_m(forecast, camera)  # (2, 5, 2)
    now = np.asarray(hands_now_m, dtype=np.float64).reshape(2, -1)[:, :2]
    existence = np.asarray(forecast.existence, dtype=np.float64)
    for hand in range(2):
        seen = np.isfinite(now[hand]).all()
        first = points[hand, 0]
        if seen and np.isfinite(first).all() and existence[hand, 0] >= threshold:
            points[hand] += now[hand] - first
    return forecast.with_table_positions(points)


def _checked_key_times(forecast: HandForecast) -> np.ndarray:
    offsets = np.asarray(forecast.key_offsets, dtype=np.float64)
    if offsets.shape != (NUM_KEYS,) or not np.isfinite(offsets).all():
        raise ValueError(f"forecast key_offsets must be 5 finite numbers, got {offsets}")
    if (np.diff(offsets) < 0).any():
        raise ValueError(f"forecast key_offsets must be non-decreasing, got {offsets}")
    if not math.isfinite(float(forecast.t0)):
        raise ValueError(f"forecast t0 must be finite, got {forecast.t0}")
    return float(forecast.t0) + offsets


def _usable(forecast: HandForecast, points: np.ndarray, threshold: float) -> np.ndarray:
    """(2, 5) mask of key points to use; warns about NaN points that pass the threshold."""
    existence = np.asarray(forecast.existence, dtype=np.float64)
    if existence.shape != (2, NUM_KEYS):
        raise ValueError(f"forecast existence must have shape (2, 5), got {existence.shape}")
    finite = np.isfinite(points).all(axis=-1)
    likely = np.nan_to_num(existence, nan=0.0) >= threshold
    unknown = likely & ~finite
    if unknown.any():
        names = ("left", "right")
        where = ", ".join(f"{names[h]} hand at key {k}" for h, k in np.argwhere(unknown))
        warnings.warn(
            f"hand forecast has no finite position for the {where}; skipped as unknown",
            RuntimeWarning,
            stacklevel=3,
        )
    return likely & finite


# --------------------------------------------------------------------------------------------
# Busy intervals


def _track(
    points: np.ndarray, times: np.ndarray, usable: np.ndarray, hold: bool, config: OccupancyConfig
) -> tuple[np.ndarray, np.ndarray]:
    """Samples (times (m,), points (m, 2)) of one hand's track through its usable key points."""
    keys = np.flatnonzero(usable)
    if keys.size == 0:
        return np.empty(0), np.empty((0, 2))
    knots_t = [float(times[k]) for k in keys]
    knots_p = [points[k] for k in keys]
    if hold and keys[-1] == CONTACT_KEY and config.hold_after_contact > 0:
        knots_t.append(knots_t[-1] + config.hold_after_contact)
        knots_p.append(knots_p[-1])
    if hold and config.persist_seconds > 0:
        knots_t.append(knots_t[-1] + config.persist_seconds)
        knots_p.append(knots_p[-1])
    unknown = np.full(2, np.nan)  # a break: the hand's whereabouts are not known in between
    waits_t, waits_p = [knots_t[0]], [knots_p[0]]
    for t, p in zip(knots_t[1:], knots_p[1:]):
        gap = t - waits_t[-1]
        if gap > config.max_move_seconds and np.any(p != waits_p[-1]):
            # Wait at the earlier point, then move in the last max_move_seconds; over a gap much
            # longer than a reach, the hand is known to wait only for persist_seconds.
            if gap > config.max_move_seconds + config.persist_seconds + 1e-9:
                waits_t += [waits_t[-1] + config.persist_seconds, math.nan]
                waits_p += [waits_p[-1], unknown]
            waits_t.append(t - config.max_move_seconds)
            waits_p.append(waits_p[-2] if np.isnan(waits_p[-1]).any() else waits_p[-1])
        waits_t.append(t)
        waits_p.append(p)
    knots_t, knots_p = waits_t, waits_p
    sample_t = [np.array([knots_t[0]])]
    sample_p = [knots_p[0][None, :]]
    for i in range(len(knots_t) - 1):
        if np.isnan(knots_p[i]).any() or np.isnan(knots_p[i + 1]).any():
            if np.isnan(knots_p[i + 1]).any():  # one NaN sample breaks the busy runs
                sample_t.append(np.array([knots_t[i]]))
                sample_p.append(unknown[None, :])
            else:
                sample_t.append(np.array([knots_t[i + 1]]))
                sample_p.append(knots_p[i + 1][None, :])
            continue
        length = float(np.linalg.norm(knots_p[i + 1] - knots_p[i]))
        duration = knots_t[i + 1] - knots_t[i]
        steps = max(
            1,
            math.ceil(length / config.sample_spacing),
            math.ceil(duration / config.sample_interval),
        )
        u = np.arange(1, steps + 1) / steps  # the segment's end, not its start (already sampled)
        sample_t.append(knots_t[i] + u * duration)
        sample_p.append(knots_p[i] + u[:, None] * (knots_p[i + 1] - knots_p[i]))
    return np.concatenate(sample_t), np.concatenate(sample_p)


Track = tuple[np.ndarray, np.ndarray]  # (times (m,), table-plane points (m, 2)); NaN = unknown


def hand_tracks(
    forecast: HandForecast, camera: Camera, config: OccupancyConfig | None = None,
    height: float = 0.0,
) -> list[Track]:  # fmt: skip
    """Both hands' sampled tracks (the rule in the module docstring), absolute seconds."""
    config = config or OccupancyConfig()
    key_times = _checked_key_times(forecast)
    points = hand_points_m(forecast, camera, height)
    usable = _usable(forecast, points, config.probability_threshold)
    return [_track(points[h], key_times, usable[h], True, config) for h in range(2)]


def track_at(track: Track, times: np.ndarray, max_gap: float) -> np.ndarray:
    """(len(times), 2) points of ``track`` at ``times``, linearly interpolated between samples
    at most ``max_gap`` s apart; NaN outside the track, across its breaks and wider gaps."""
    sample_t, sample_p = track
    times = np.asarray(times, dtype=np.float64)
    out = np.full((len(times), 2), np.nan)
    if len(sample_t) == 0:
        return out
    right = np.clip(np.searchsorted(sample_t, times, side="left"), 1, max(len(sample_t) - 1, 1))
    left = right - 1
    if len(sample_t) == 1:
        exact = np.isclose(times, sample_t[0])
        out[exact] = sample_p[0]
        return out
    t_a, t_b = sample_t[left], sample_t[right]
    inside = (times >= t_a - 1e-9) & (times <= t_b + 1e-9) & (t_b - t_a <= max_gap + 1e-9)
    u = np.where(t_b > t_a, (times - t_a) / np.maximum(t_b - t_a, 1e-12), 0.0)
    points = sample_p[left] + u[:, None] * (sample_p[right] - sample_p[left])
    out[inside] = points[inside]
    return out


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


def _intervals(
    points: np.ndarray,
    key_times: np.ndarray,
    usable: np.ndarray,
    t0: float,
    workcell: Workcell,
    config: OccupancyConfig,
    hold: bool = True,
    clearance: ArmClearance | None = None,
) -> list[list[Interval]]:
    tracks = [_track(points[h], key_times, usable[h], hold, config) for h in range(2)]
    end = t0 + config.horizon
    busy: list[list[Interval]] = []
    for w, piece in enumerate(workcell.workpieces):
        footprint = piece.footprint()
        raw: list[Interval] = []
        for times, samples in tracks:
            if times.size == 0:
                continue
            growth = np.minimum(config.uncertainty_growth * np.maximum(times - t0, 0), config.max_growth)
            if clearance is None:
                near = footprint_distance(samples, footprint) <= config.safety_radius + growth
            else:
                near = clearance.serving(w, samples) <= config.clearance_margin + growth
            raw.extend(_busy_runs(times, near, config.time_margin))
        clipped = [(a, min(b, end)) for a, b in raw if a < end]
        busy.append(merge_intervals(clipped))
    return busy


def occupancy_intervals(
    forecast: HandForecast,
    workcell: Workcell,
    camera: Camera,
    config: OccupancyConfig | None = None,
    *,
    last_key: int = CONTACT_KEY,
    height: float = 0.0,
    clearance: ArmClearance | None = None,
) -> list[list[Interval]]:
    """Per workpiece (workcell order), its merged busy intervals in absolute seconds.

    Both hands, key points 0..``last_key`` only (the contact hold only with ``last_key`` = 4);
    the rule is in the module docstring. ``height``: the plane the pixels are back-projected to.
    ``clearance``: robot-aware occupancy (see :func:`dynamic_instance`).
    """
    config = config or OccupancyConfig()
    if not 0 <= last_key < NUM_KEYS:
        raise ValueError(f"last_key must be in 0..4, got {last_key}")
    key_times = _checked_key_times(forecast)
    points = hand_points_m(forecast, camera, height)
    usable = _usable(forecast, points, config.probability_threshold)
    usable[:, last_key + 1 :] = False
    return _intervals(points, key_times, usable, float(forecast.t0), workcell, config,
                      clearance=clearance)  # fmt: skip


# --------------------------------------------------------------------------------------------
# Time windows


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


def _relative(busy: Sequence[Interval], now: float) -> list[Interval]:
    return [(a - now, b - now) for a, b in busy if b - now >= 0]


def dynamic_instance(
    forecast: HandForecast,
    workcell: Workcell,
    camera: Camera,
    robot_time_now: float,
    config: OccupancyConfig | None = None,
    visited: Sequence[int] = (),
    robot_node: int = 0,
    *,
    durations: np.ndarray | None = None,
    height: float = 0.0,
    clearance: ArmClearance | None = None,
) -> DynamicInstance:
    """Our mapping: a 5-cycle D-TSPTW whose windows keep the robot off predicted hands.

    Node ids: 0 is the robot's current position, node ``i`` (1..n) workpiece ``i - 1``.
    ``robot_node`` says where the robot is, in the travel matrix's ids (0 home, i at workpiece
    i - 1, its service there finished): leaving node 0 costs the bare joint move from there,
    returning to node 0 means returning *home* (``durations[i, 0]`` = move i -> home + service of
    i). ``durations`` (optional) is :func:`forehand.hrc.arm.travel.travel_time_matrix` of the
    workcell, passed in to avoid recomputing it every replan. ``visited`` (node ids 1..n) and the
    workpiece the robot is at are absent from every cycle.

    Times are seconds from ``robot_time_now`` (the forecast's clock). Cycle k's windows are the
    free windows (:func:`free_windows`, with each workpiece's service time) of the busy
    intervals from key points 0..k (:func:`occupancy_intervals` with ``last_key=k``): every cycle
    knows everything the previous one knew plus one more key time, so windows only shrink from
    cycle to cycle and the last cycle holds the whole forecast (the one whose plan is safe to
    execute). Every window list ends open to +inf (beyond the horizon nothing is known), so a
    workpiece busy for the whole horizon keeps a window after it and each cycle stays feasible.
    The depot's window is [0, inf).

    ``clearance`` makes the occupancy robot-aware: a hand point then occupies a workpiece when
    the safety supervisor would stop the robot serving it (the arm at its inspection pose within
    the supervisor's ``distance`` of the hand, or the hand within ``target_distance`` of the
    footprint; :class:`~forehand.hrc.safety.clearance.ArmClearance`) with less than
    ``config.clearance_margin`` to spare, instead of within ``config.safety_radius`` of the
    footprint. A hand at the neighbouring workpiece then blocks the service whose arm reaches
    over it, which the footprint rule misses.
    """
    config = config or OccupancyConfig()
    n = len(workcell.workpieces)
    if not 0 <= robot_node <= n:
        raise ValueError(
            f"robot_node must be in 0..{n} (0 home, i workpiece i-1), got {robot_node}"
        )
    visited_set = {int(v) for v in visited}
    bad = sorted(v for v in visited_set if not 1 <= v <= n)
    if bad:
        raise ValueError(f"visited node ids {bad} outside 1..{n} (node i is workpiece i-1)")
    if not math.isfinite(robot_time_now):
        raise ValueError(f"robot_time_now must be finite, got {robot_time_now}")
    full = travel_time_matrix(workcell) if durations is None else np.asarray(durations, float)
    if full.shape != (n + 1, n + 1):
        raise ValueError(
            f"durations must be {n + 1} x {n + 1} (home + workpieces), got {full.shape}"
        )
    service = service_times(workcell)
    matrix = full.copy()
    if robot_node != 0:
        bare_row = full[robot_node] - service[robot_node]  # the service there is finished
        matrix[0, 1:] = bare_row[1:]
        matrix[0, robot_node] = 0.0  # unused: the node is absent
        visited_set.add(robot_node)
    present = [i for i in range(1, n + 1) if i not in visited_set]

    key_times = _checked_key_times(forecast)
    points = hand_points_m(forecast, camera, height)
    usable = _usable(forecast, points, config.probability_threshold)
    t0 = float(forecast.t0)
    horizon_end = max(0.0, t0 + config.horizon - robot_time_now)
    cycles = []
    for k in range(NUM_KEYS):
        mask = usable.copy()
        mask[:, k + 1 :] = False
        busy = _intervals(points, key_times, mask, t0, workcell, config, clearance=clearance)
        windows = [((0.0, math.inf),)]
        for i in present:
            rel = _relative(busy[i - 1], robot_time_now)
            windows.append(tuple(free_windows(rel, 0.0, horizon_end, float(service[i]))))
        cycles.append(Cycle((0, *present), tuple(windows)))
    return DynamicInstance(matrix, tuple(cycles), name=f"occupancy@{robot_time_now:.3f}")


# --------------------------------------------------------------------------------------------
# The paper's mapping


def paper_regions(frame_width: int = PAPER_FRAME_WIDTH) -> np.ndarray:
    """(4, 4) inspection regions (x0, y0, x1, y1) in pixels: 4 side by side, y 100..200."""
    width = frame_width / PAPER_NUM_REGIONS
    y0, y1 = PAPER_REGION_Y
    return np.array([[i * width, y0, (i + 1) * width, y1] for i in range(PAPER_NUM_REGIONS)])


def paper_occupied(
    forecast: HandForecast,
    frame_width: int = PAPER_FRAME_WIDTH,
    probability_threshold: float | None = None,
) -> np.ndarray:
    """(5, 4) bool: region r is occupied at keyframe k (a hand square overlaps it).

    A hand point (x, y) other than (0, 0) (the paper's "no hand") and not NaN becomes the square
    [x - 20, x + 20] x [y - 20, y + 20] (centred on the point: our reading); it occupies a
    region when the two overlap with positive area (touching edges do not count). The paper
    ignores existence probabilities; ``probability_threshold`` optionally also skips points
    below it.
    """
    forecast_width = int(forecast.frame_size[1])
    if forecast_width != int(frame_width):
        raise ValueError(
            f"forecast frame width {forecast_width} px does not match the paper mapping's "
            f"frame width {frame_width} px"
        )
    regions = paper_regions(frame_width)
    pixels = np.asarray(forecast.positions_px, dtype=np.float64)
    if pixels.shape != (2, NUM_KEYS, 2):
        raise ValueError(f"forecast positions_px must have shape (2, 5, 2), got {pixels.shape}")
    half = PAPER_HAND_SQUARE / 2
    occupied = np.zeros((NUM_KEYS, PAPER_NUM_REGIONS), dtype=bool)
    existence = np.asarray(forecast.existence, dtype=np.float64)
    for h in range(2):
        for k in range(NUM_KEYS):
            x, y = pixels[h, k]
            if not (math.isfinite(x) and math.isfinite(y)) or (x == 0 and y == 0):
                continue
            if probability_threshold is not None and not existence[h, k] >= probability_threshold:
                continue
            occupied[k] |= (
                (x - half < regions[:, 2])
                & (x + half > regions[:, 0])
                & (y - half < regions[:, 3])
                & (y + half > regions[:, 1])
            )
    return occupied


def paper_durations(frame_width: int = PAPER_FRAME_WIDTH) -> np.ndarray:
    """(5, 5) travel costs: floored Euclidean pixel distances between depot and region centres.

    Floored as the paper's optimiser scores routes (sum of floored Euclidean distances); distances
    are not scaled (only the windows are: 0.5 and 2.0 times 10000), service time 0.
    """
    regions = paper_regions(frame_width)
    centres = np.column_stack(
        [(regions[:, 0] + regions[:, 2]) / 2, (regions[:, 1] + regions[:, 3]) / 2]
    )
    depot = np.array([frame_width / 2, PAPER_DEPOT[1]])  # (160, 80) in a 320 px frame
    nodes = np.vstack([depot, centres])
    return np.floor(np.linalg.norm(nodes[:, None, :] - nodes[None, :, :], axis=-1))


def paper_instance(
    forecast: HandForecast,
    frame_width: int = PAPER_FRAME_WIDTH,
    visited: Sequence[int] = (),
    probability_threshold: float | None = None,
) -> DynamicInstance:
    """The paper's mapping: one 4-region TSPTW per keyframe, as a 5-cycle D-TSPTW.

    Node 0 the depot at (160, 80) with window [0, 20000]; node r + 1 region r (centre
    (80 r + 40, 150)), window [5000, 20000] if occupied at that keyframe, else [0, 5000];
    durations from :func:`paper_durations`. ``visited`` (region node ids 1..4) are removed from
    every cycle (the paper's variant); the forecast's contact delay is not used, as in the paper.
    """
    bad = sorted(int(v) for v in visited if not 1 <= int(v) <= PAPER_NUM_REGIONS)
    if bad:
        raise ValueError(f"visited region ids {bad} outside 1..{PAPER_NUM_REGIONS}")
    occupied = paper_occupied(forecast, frame_width, probability_threshold)
    present = [r + 1 for r in range(PAPER_NUM_REGIONS) if r + 1 not in set(visited)]
    cycles = []
    for k in range(NUM_KEYS):
        windows = [((0.0, PAPER_END),)]
        for node in present:
            busy = occupied[k, node - 1]
            windows.append(((PAPER_SPLIT, PAPER_END),) if busy else ((0.0, PAPER_SPLIT),))
        cycles.append(Cycle((0, *present), tuple(windows)))
    return DynamicInstance(paper_durations(frame_width), tuple(cycles), name="paper-occupancy")
