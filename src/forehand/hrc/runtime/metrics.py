"""Per-episode metrics of a planner run and their aggregation over a seeded scenario suite.

Visits are ``(workpiece, arrival, start, end)`` in simulation seconds (frame ``f`` of the
episode is at ``f / fps``): the robot reaches the inspection pose at ``arrival``, serves from
``start`` to ``end``. Tuples or objects with those attributes are accepted.

* **interference**: a visit during whose service ``[start, end]`` the ground-truth occupancy
  (:attr:`forehand.hrc.sim.people.HandEpisode.occupancy`) of its workpiece is true at some frame:
  the robot worked where a hand reached.
* **person wait**: the time during which a present hand is within ``safety_radius`` of the
  footprint (table plane) of the workpiece the robot is at, from the robot's arrival to the end
  of its service: the person wants to work there but the robot is in the way. Frames are
  counted once however many hands are near; the wait is ``frames / fps``.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import asdict, dataclass, fields
from typing import Any

import numpy as np

from forehand.hrc.cell.workcell import Workcell
from forehand.hrc.planning.occupancy import OccupancyConfig
from forehand.hrc.safety.supervisor import footprint_distance
from forehand.hrc.sim.people import HandEpisode

Visit = tuple[int, float, float, float]


@dataclass(frozen=True)
class EpisodeMetrics:
    """One planner on one episode; seconds and metres."""

    makespan: float  # time the last inspection ended (or the robot got home), s
    paused_seconds: float  # robot time paused by the safety supervisor
    safety_stops: int  # times the supervisor stopped the robot
    min_hand_robot_distance: float  # m, true hands to the arm (inf if no hand was ever there)
    separation_violations: int  # the arm moving closer than it could stop (safety.audit)
    fast_hand_violations: int  # the same while a hand moved faster than the assumed 1.6 m/s
    interferences: int  # visits served while a hand occupied the workpiece
    person_wait_seconds: float  # see the module docstring
    replans: int  # planner calls
    median_replan_ms: float  # median planner call time (NaN without calls)

    def as_dict(self) -> dict[str, float]:
        return asdict(self)


def as_visit(visit: Any) -> Visit:
    """``(workpiece, arrival, start, end)`` from a tuple or an object with those attributes.

    The executor's :class:`~forehand.hrc.runtime.run.Visit` calls the start ``service_start``.
    """
    if hasattr(visit, "workpiece"):
        start = visit.service_start if hasattr(visit, "service_start") else visit.start
        values = (visit.workpiece, visit.arrival, start, visit.end)
    else:
        values = tuple(visit)
        if len(values) != 4:
            raise ValueError(f"a visit is (workpiece, arrival, start, end), got {visit!r}")
    workpiece, arrival, start, end = values
    arrival, start, end = float(arrival), float(start), float(end)
    if not arrival <= start <= end:
        raise ValueError(f"visit {visit!r}: needs arrival <= start <= end")
    return int(workpiece), arrival, start, end


def _frames(episode: HandEpisode, begin: float, end: float) -> slice:
    """The frames whose times lie in [begin, end], clipped to the episode."""
    first = max(0, math.ceil(begin * episode.fps - 1e-9))
    last = min(episode.num_frames - 1, math.floor(end * episode.fps + 1e-9))
    return slice(first, max(first, last + 1))


def _check_workpiece(workpiece: int, episode: HandEpisode) -> None:
    if not 0 <= workpiece < episode.num_workpieces:
        raise ValueError(
            f"visit to workpiece {workpiece}; the episode has {episode.num_workpieces} workpieces"
        )


def interfering_visits(visits: Iterable[Any], episode: HandEpisode) -> list[Visit]:
    """The visits whose service overlaps a frame where their workpiece is occupied."""
    found = []
    for visit in map(as_visit, visits):
        w, _, start, end = visit
        _check_workpiece(w, episode)
        if episode.occupancy[_frames(episode, start, end), w].any():
            found.append(visit)
    return found


def interferences(visits: Iterable[Any], episode: HandEpisode) -> int:
    """How many visits interfere (module docstring)."""
    return len(interfering_visits(visits, episode))


def person_wait_seconds(
    visits: Iterable[Any],
    episode: HandEpisode,
    workcell: Workcell,
    safety_radius: float = OccupancyConfig().safety_radius,
) -> float:
    """Seconds a present hand is near the workpiece the robot is at (module docstring)."""
    if len(workcell.workpieces) != episode.num_workpieces:
        raise ValueError(
            f"workcell has {len(workcell.workpieces)} workpieces, the episode "
            f"{episode.num_workpieces}"
        )
    frames = 0
    for w, arrival, _, end in map(as_visit, visits):
        _check_workpiece(w, episode)
        window = _frames(episode, arrival, end)
        palms = episode.positions[window, :, :2]  # (m, 2 hands, xy)
        present = episode.present[window]  # (m, 2)
        m = palms.shape[0]
        if m == 0:
            continue
        distance = footprint_distance(palms.reshape(-1, 2), workcell.workpieces[w].footprint())
        near = (distance.reshape(m, 2) <= safety_radius) & present
        frames += int(near.any(axis=1).sum())
    return frames / episode.fps


# --------------------------------------------------------------------------------------------
# Aggregation

SUMMED = (
    "safety_stops",
    "separation_violations",
    "fast_hand_violations",
    "interferences",
    "replans",
)


def aggregate(results: Sequence[EpisodeMetrics]) -> dict[str, float]:
    """Mean and median of every metric over episodes (NaN ignored), plus sums of the counts
    (``safety_stops``, ``interferences``, ``replans``), the smallest hand-robot distance and
    ``episodes``. Keys: ``<metric>_mean``, ``<metric>_median``, ``<metric>_sum``,
    ``min_hand_robot_distance_min``."""
    if not results:
        raise ValueError("aggregate needs at least one episode's metrics")
    summary: dict[str, float] = {"episodes": len(results)}
    for f in fields(EpisodeMetrics):
        values = np.array([getattr(r, f.name) for r in results], dtype=np.float64)
        known = values[~np.isnan(values)]
        summary[f"{f.name}_mean"] = float(known.mean()) if known.size else math.nan
        summary[f"{f.name}_median"] = float(np.median(known)) if known.size else math.nan
        if f.name in SUMMED:
            summary[f"{f.name}_sum"] = float(known.sum())
    distances = np.array([r.min_hand_robot_distance for r in results], dtype=np.float64)
    summary["min_hand_robot_distance_min"] = float(np.nanmin(distances, initial=math.inf))
    return summary


COLUMNS = (
    ("makespan (s)", "makespan_mean", "{:.2f}"),
    ("paused (s)", "paused_seconds_mean", "{:.2f}"),
    ("stops", "safety_stops_sum", "{:.0f}"),
    ("min dist (m)", "min_hand_robot_distance_min", "{:.3f}"),
    ("violations", "separation_violations_sum", "{:.0f}"),
    ("violations, hand > 1.6 m/s", "fast_hand_violations_sum", "{:.0f}"),
    ("interferences", "interferences_sum", "{:.0f}"),
    ("person wait (s)", "person_wait_seconds_mean", "{:.2f}"),
    ("replan (ms, median)", "median_replan_ms_median", "{:.2f}"),
)


def format_table(results: Mapping[str, Mapping[str, float]]) -> str:
    """A Markdown table, one row per planner, from ``{planner: aggregate(...)}``.

    Means per episode for times, sums for counts, the minimum for the distance."""
    header = ["planner", "episodes", *(title for title, _, _ in COLUMNS)]
    rows = [header, ["---"] * len(header)]
    for planner, summary in results.items():
        row = [planner, f"{summary.get('episodes', 0):.0f}"]
        for _, key, fmt in COLUMNS:
            value = summary.get(key, math.nan)
            row.append(fmt.format(value) if math.isfinite(value) else str(value))
        rows.append(row)
    return "\n".join("| " + " | ".join(row) + " |" for row in rows)


@dataclass(frozen=True)
class PairedDifference:
    """``a - b`` over paired episodes: the mean with a bootstrap 95 % interval, and the best
    (lowest) and worst (highest) single episode."""

    mean: float
    low: float
    high: float
    best: float
    worst: float
    episodes: int


def paired_difference(
    a: Sequence[float], b: Sequence[float], resamples: int = 10_000, seed: int = 0
) -> PairedDifference:
    """Per-episode differences ``a[i] - b[i]`` (NaN pairs dropped), bootstrapped over episodes."""
    a, b = np.asarray(a, dtype=np.float64), np.asarray(b, dtype=np.float64)
    if a.shape != b.shape or a.ndim != 1:
        raise ValueError(
            f"paired values must be two equal-length lists, got {a.shape} and {b.shape}"
        )
    d = (a - b)[np.isfinite(a) & np.isfinite(b)]
    if not len(d):
        return PairedDifference(math.nan, math.nan, math.nan, math.nan, math.nan, 0)
    rng = np.random.default_rng(seed)
    means = d[rng.integers(0, len(d), size=(resamples, len(d)))].mean(axis=1)
    low, high = np.percentile(means, [2.5, 97.5])
    return PairedDifference(float(d.mean()), float(low), float(high), float(d.min()),
                            float(d.max()), len(d))  # fmt: skip
