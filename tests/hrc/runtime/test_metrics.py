import math
from dataclasses import dataclass

import numpy as np
import pytest

from forehand.hrc.cell.workcell import Workcell
from forehand.hrc.runtime.metrics import (
    EpisodeMetrics,
    aggregate,
    format_table,
    interferences,
    interfering_visits,
    person_wait_seconds,
)
from forehand.hrc.sim.people import HandEpisode

FPS = 10.0  # frame f at f / 10 s


@pytest.fixture(scope="module")
def cell() -> Workcell:
    """The default cell: 8 cm squares at (-0.36, -0.22), (-0.12, -0.18), (0.12, -0.18),
    (0.36, -0.22), in front of the person at the -y edge (y = -0.4), shoulders at y = -0.52."""
    return Workcell()


@pytest.fixture(scope="module")
def episode(cell) -> HandEpisode:
    """5 s at 10 fps: the left hand hangs by the person's left shoulder, off the table and more
    than 0.3 m from every footprint, except on workpiece 1 in frames 20..29 (2.0..2.9 s); the
    right hand sits on workpiece 2 all the time but is absent (out of view)."""
    frames = 50
    positions = np.zeros((frames, 2, 3))
    # Below the left shoulder (-0.18, -0.52), 0.2 m off the table: 0.38 m from workpiece 1's
    # footprint, 0.37 m from workpiece 0's, farther from the others: near none even at 0.3 m.
    # (The person's own edge is 0.15-0.26 m from the pieces in their reach: near at 0.3 m.)
    positions[:, 0] = (-0.18, -0.6, 0.03)
    positions[20:30, 0] = (*cell.workpieces[1].position, 0.03)
    positions[:, 1] = (*cell.workpieces[2].position, 0.03)
    present = np.ones((frames, 2), dtype=bool)
    present[:, 1] = False
    occupancy = np.zeros((frames, 4), dtype=bool)
    occupancy[20:30, 1] = True
    return HandEpisode(positions, present, np.zeros((frames, 2)), (), occupancy, fps=FPS)


@dataclass
class Visit:
    workpiece: int
    arrival: float
    start: float
    end: float


def test_interference_is_service_overlapping_ground_truth_occupancy(episode):
    """Service windows that meet frames 20..29 of workpiece 1 interfere, others do not."""
    visits = [
        (1, 1.0, 1.5, 1.9),  # frames 15..19: ends before the hand arrives -> no
        (1, 2.5, 2.5, 3.5),  # frames 25..35: the hand is there at 25..29 -> yes
        Visit(2, 0.0, 2.0, 2.9),  # workpiece 2 is never occupied -> no
        Visit(1, 2.9, 2.9, 4.0),  # frame 29 is the last occupied one -> yes (closed interval)
        (1, 0.0, 3.0, 4.0),  # waits at the pose during the hand's stay, serves after -> no
    ]
    assert interferences(visits, episode) == 2
    assert [v[2] for v in interfering_visits(visits, episode)] == [2.5, 2.9]


def test_person_wait_counts_near_present_hands_while_the_robot_is_there(episode, cell):
    """The hand near workpiece 1 while the robot is there counts; an absent hand does not."""
    visits = [
        Visit(1, 1.5, 2.2, 3.0),  # frames 15..30 at workpiece 1; the hand is near in 20..29:
        # 10 frames = 1.0 s (the arrival-to-start wait counts too)
        (2, 0.0, 0.0, 1.0),  # the right hand lies on workpiece 2 but is absent: 0 s
        (0, 2.0, 2.0, 3.0),  # workpiece 0's footprint is 0.20 m from the hand: 0 s
    ]
    assert person_wait_seconds(visits, episode, cell) == pytest.approx(1.0)
    # A radius of 0.3 m also reaches workpiece 0 (0.20 m): frames 20..29 again, +1.0 s.
    assert person_wait_seconds(visits, episode, cell, safety_radius=0.3) == pytest.approx(2.0)


def test_bad_visits_are_rejected(episode):
    """A visit that ends before it starts, or to an unknown workpiece, is a clear error."""
    with pytest.raises(ValueError, match="arrival <= start <= end"):
        interferences([(1, 2.0, 1.0, 3.0)], episode)
    with pytest.raises(ValueError, match="workpiece 9"):
        interferences([(9, 0.0, 0.0, 1.0)], episode)


def metrics(makespan, stops, distance, replan_ms=1.0, violations=0):
    return EpisodeMetrics(makespan, 1.0, stops, distance, violations, 0, 1, 0.5, 10, replan_ms)


def test_aggregate_means_medians_sums_and_the_minimum_distance():
    """Means and medians per metric, counts summed, NaN replan times ignored."""
    summary = aggregate(
        [metrics(10.0, 1, 0.4), metrics(20.0, 0, 0.3, violations=2),
         metrics(60.0, 2, math.inf, math.nan)]
    )  # fmt: skip
    assert summary["episodes"] == 3
    assert summary["makespan_mean"] == pytest.approx(30.0)  # (10 + 20 + 60) / 3
    assert summary["makespan_median"] == pytest.approx(20.0)
    assert summary["safety_stops_sum"] == 3
    assert summary["interferences_sum"] == 3
    assert summary["separation_violations_sum"] == 2
    assert summary["min_hand_robot_distance_min"] == pytest.approx(0.3)
    assert summary["median_replan_ms_median"] == pytest.approx(1.0)  # the NaN is left out
    with pytest.raises(ValueError, match="at least one"):
        aggregate([])


def test_format_table_has_one_row_per_planner():
    """The table is Markdown with a header, a rule and one row per planner."""
    table = format_table(
        {
            "proactive": aggregate([metrics(10.0, 0, 0.4)]),
            "static": aggregate([metrics(12, 3, 0.1)]),
        }
    )
    lines = table.splitlines()
    assert len(lines) == 4 and lines[0].startswith("| planner | episodes | makespan (s)")
    assert lines[2].startswith("| proactive | 1 | 10.00") and "| static |" in lines[3]


def test_paired_difference_interval_and_range():
    from forehand.hrc.runtime.metrics import paired_difference

    a = [10.0, 12.0, 9.0, 15.0, math.nan]
    b = [11.0, 11.0, 11.0, 11.0, 3.0]
    d = paired_difference(a, b)
    assert d.episodes == 4 and d.mean == pytest.approx((-1 + 1 - 2 + 4) / 4)
    assert d.best == -2.0 and d.worst == 4.0 and d.low < d.mean < d.high
    assert d.low >= -2.0 and d.high <= 4.0  # a mean of resampled episodes stays in their range
    same = paired_difference([1.0, 2.0], [1.0, 2.0])
    assert same.mean == same.low == same.high == 0.0
    with pytest.raises(ValueError, match="equal-length"):
        paired_difference([1.0], [1.0, 2.0])
