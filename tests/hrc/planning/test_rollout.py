import itertools

import numpy as np
import pytest

from forehand.hrc.arm.motion import movej
from forehand.hrc.arm.travel import robot_poses, service_times, travel_time_matrix
from forehand.hrc.cell.workcell import Workcell
from forehand.hrc.planning.moves import movej_durations
from forehand.hrc.planning.rollout import rollout
from forehand.hrc.safety.clearance import ArmClearance


@pytest.fixture(scope="module")
def cell() -> Workcell:
    return Workcell()


@pytest.fixture(scope="module")
def parts(cell):
    return ArmClearance(cell), robot_poses(cell), np.asarray(service_times(cell), dtype=float)


def no_hands(times):
    return np.full((len(times), 2, 2), np.nan)


def run(cell, parts, orders, hands_at=no_hands, delays=None, **kw):
    clearance, poses, service = parts
    robot = cell.robot
    return rollout(clearance, poses, service, poses[0], 10.0, orders, hands_at, delays,
                   speed=robot.speed, acceleration=robot.acceleration, **{"horizon": 30.0, **kw})  # fmt: skip


def nominal(cell, parts, order):
    """Home -> the workpieces -> home: joint-move durations plus services, in seconds."""
    _, poses, service = parts
    robot, total, node = cell.robot, 0.0, 0
    for w in [*order, -1]:
        nxt = w + 1
        total += movej(poses[node], poses[nxt], robot.speed, robot.acceleration).duration
        total += service[nxt] if nxt else 0.0
        node = nxt
    return total


def test_without_hands_a_rollout_takes_the_nominal_time(cell, parts):
    """No hands: every order finishes after exactly its moves and services, no stops; a
    departure delay adds itself."""
    orders = [(0, 1, 2, 3), (3, 1, 0, 2), (2,)]
    result = run(cell, parts, orders)
    for order, finish in zip(orders, result.finish):
        assert finish - 10.0 == pytest.approx(nominal(cell, parts, order), rel=1e-12)
    assert (result.stops == 0).all() and (result.paused == 0).all()
    delayed = run(cell, parts, [(0, 1, 2, 3)], delays=[1.5])
    assert delayed.finish[0] == pytest.approx(result.finish[0] + 1.5, rel=1e-12)


def test_the_horizon_cut_rollout_finishes_as_the_full_one_without_hands(cell, parts):
    """Cut at a 0.5 s horizon or simulated for a minute, a rollout with no hand predicted
    finishes at now + delay + the tour's travel-matrix times (moves plus services)."""
    matrix = travel_time_matrix(cell)
    orders = [(0, 1, 2, 3), (3, 2, 1, 0), (1, 3), ()]
    delays = [0.0, 0.7, 2.0, 0.3]
    cut = run(cell, parts, orders, delays=delays, horizon=0.5)
    full = run(cell, parts, orders, delays=delays, horizon=60.0)
    for order, delay, finish in zip(orders, delays, cut.finish):
        route = (0, *(w + 1 for w in order), 0)
        travel = sum(matrix[a, b] for a, b in itertools.pairwise(route))
        assert finish == pytest.approx(10.0 + delay + travel, rel=1e-12)
    np.testing.assert_allclose(cut.finish, full.finish, rtol=1e-12)


def test_hands_after_the_horizon_are_not_seen(cell, parts):
    """A hand that reaches workpiece 0 only 2.5 s from now stops the order that serves it first
    when the rollout looks that far, and not when its horizon ends before."""
    hand = np.array(cell.workpieces[0].position)

    def hands_at(times):
        points = np.full((len(times), 2, 2), np.nan)
        points[(times > 12.5) & (times < 16.0), 0] = hand
        return points

    orders = [(0, 1, 2, 3), (3, 2, 1, 0)]
    short = run(cell, parts, orders, hands_at, horizon=2.0)
    far = run(cell, parts, orders, hands_at, horizon=30.0)
    assert (short.stops == 0).all()
    for order, finish in zip(orders, short.finish):
        assert finish - 10.0 == pytest.approx(nominal(cell, parts, order), rel=1e-12)
    assert far.stops[0] == 1 and far.finish[0] > short.finish[0] + 1.0
    assert far.stops[1] == 0 and far.finish[1] == short.finish[1]


def test_moves_are_timed_as_the_robots_movej():
    """movej_durations equals movej's duration move by move (no move: 0)."""
    rng = np.random.default_rng(1)
    q0 = rng.uniform(-3, 3, (200, 6))
    q1 = q0 + rng.normal(0, 1, (200, 6)) * rng.uniform(0, 1, (200, 1)) ** 3
    q1[:5] = q0[:5]  # no move
    q1[5:10, 1:] = q0[5:10, 1:]  # one joint only
    durations = movej_durations(q0, q1, 1.05, 1.4)
    expected = [movej(a, b, 1.05, 1.4).duration for a, b in zip(q0, q1)]
    np.testing.assert_array_equal(durations, expected)
    assert (durations[:5] == 0).all()


def test_a_hand_at_a_workpiece_stops_the_orders_that_go_there_first(cell, parts):
    """A hand on workpiece 0 for the first 4 s: starting there is predicted to be stopped and
    to finish later than serving the far end of the row first."""
    hand = np.array(cell.workpieces[0].position)

    def hands_at(times):
        points = np.full((len(times), 2, 2), np.nan)
        points[times < 14.0, 0] = hand
        return points

    result = run(cell, parts, [(0, 1, 2, 3), (3, 2, 1, 0)], hands_at)
    assert result.stops[0] >= 1 and result.paused[0] > 1.0
    assert result.stops[1] == 0
    assert result.finish[1] < result.finish[0]


def test_a_hand_that_never_leaves_holds_the_robot_to_the_horizon(cell, parts):
    """A hand parked on workpiece 1 for the whole 8 s horizon: the robot is stopped once on its
    way there and resumes 0.3 s (the supervisor's resume_after) after the horizon, then finishes
    the move, the service and the way home."""
    hand = np.array(cell.workpieces[1].position)

    def hands_at(times):
        points = np.full((len(times), 2, 2), np.nan)
        points[:, 1] = hand
        return points

    result = run(cell, parts, [(1,)], hands_at, horizon=8.0)
    resume = 10.0 + 8.0 + 0.3
    _, poses, service = parts
    robot = cell.robot
    there = movej(poses[0], poses[2], robot.speed, robot.acceleration).duration
    home = movej(poses[2], poses[0], robot.speed, robot.acceleration).duration
    assert result.stops[0] == 1
    assert 8.3 - there < result.paused[0] < 8.3  # stopped on the way, before arriving
    assert resume + service[2] + home < result.finish[0] < resume + there + service[2] + home
