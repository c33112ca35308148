"""From a hand forecast to the sequencer's problem: busy intervals per workpiece, time windows.

:func:`dynamic_instance` builds a :class:`forehand.sequencing.dynamic.DynamicInstance` from a
:class:`forehand.forecasting.forecast.HandForecast`: each hand's five key points are put on the
table plane (metres) and followed as a sampled track (:mod:`forehand.hrc.planning.tracks`); a
workpiece is *busy* while a hand is predicted within a safety radius of its footprint, or,
robot-aware, where the safety supervisor would stop the robot serving it (the radius or margin
grows with the look-ahead, the interval is padded by a time margin:
:mod:`forehand.hrc.planning.intervals`); and each workpiece's time windows are the times at which
the robot may *start* its service so that the whole service avoids every busy interval. Several
windows per node where a hand comes and goes; travel times are the robot's joint-move times
(:mod:`forehand.hrc.arm.travel`); seconds from now. The settings are
:class:`~forehand.hrc.planning.occupancy_config.OccupancyConfig`.

The paper's own mapping (4 fixed image regions, pixel distances) is
:mod:`forehand.hrc.planning.paper_mapping`.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from forehand.forecasting.forecast import HandForecast
from forehand.hrc.arm.travel import service_times, travel_time_matrix
from forehand.hrc.cell.camera import Camera
from forehand.hrc.cell.workcell import Workcell
from forehand.hrc.planning.intervals import (
    Interval,
    busy_intervals,
    free_windows,
    relative_intervals,
    track_intervals,
)
from forehand.hrc.planning.occupancy_config import OccupancyConfig
from forehand.hrc.planning.tracks import (
    CONTACT_KEY,
    NUM_KEYS,
    hand_points_m,
    key_times,
    track_samples,
    usable_keys,
)
from forehand.hrc.safety.clearance import ArmClearance
from forehand.sequencing.dynamic import Cycle, DynamicInstance

__all__ = ["OccupancyConfig", "dynamic_instance", "occupancy_intervals"]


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
    the rule is in :mod:`~forehand.hrc.planning.tracks` and :mod:`~forehand.hrc.planning.intervals`.
    ``height``: the plane the pixels are back-projected to. ``clearance``: robot-aware occupancy
    (see :func:`dynamic_instance`).
    """
    config = config or OccupancyConfig()
    if not 0 <= last_key < NUM_KEYS:
        raise ValueError(f"last_key must be in 0..4, got {last_key}")
    times = key_times(forecast)
    points = hand_points_m(forecast, camera, height)
    usable = usable_keys(forecast, points, config.probability_threshold)
    usable[:, last_key + 1 :] = False
    return busy_intervals(points, times, usable, float(forecast.t0), workcell, config,
                          clearance=clearance)  # fmt: skip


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
    free windows (:func:`~forehand.hrc.planning.intervals.free_windows`, with each workpiece's
    service time) of the busy intervals from key points 0..k (:func:`occupancy_intervals` with
    ``last_key=k``): every cycle knows everything the previous one knew plus one more key time,
    so windows only shrink from cycle to cycle and the last cycle holds the whole forecast (the
    one whose plan is safe to execute). Every window list ends open to +inf (beyond the horizon
    nothing is known), so a workpiece busy for the whole horizon keeps a window after it and each
    cycle stays feasible. The depot's window is [0, inf).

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

    times = key_times(forecast)
    points = hand_points_m(forecast, camera, height)
    usable = usable_keys(forecast, points, config.probability_threshold)
    t0 = float(forecast.t0)
    horizon_end = max(0.0, t0 + config.horizon - robot_time_now)
    groups = []  # cycle k: both hands' tracks through key points 0..k
    for k in range(NUM_KEYS):
        mask = usable.copy()
        mask[:, k + 1 :] = False
        groups.append([track_samples(points[h], times, mask[h], True, config) for h in range(2)])
    cycles = []
    for busy in track_intervals(groups, t0, workcell, config, clearance):
        windows = [((0.0, math.inf),)]
        for i in present:
            rel = relative_intervals(busy[i - 1], robot_time_now)
            windows.append(tuple(free_windows(rel, 0.0, horizon_end, float(service[i]))))
        cycles.append(Cycle((0, *present), tuple(windows)))
    return DynamicInstance(matrix, tuple(cycles), name=f"occupancy@{robot_time_now:.3f}")
