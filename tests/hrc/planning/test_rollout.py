import numpy as np
import pytest

from forehand.hrc.safety.clearance import ArmClearance
from forehand.hrc.arm.motion import movej
from forehand.hrc.planning.rollout import rollout
from forehand.hrc.arm.travel import robot_poses, service_times
from forehand.hrc.cell.workcell import Workcell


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
                   speed=robot.speed, acceleration=robot.acceleration, **kw)  # fmt: skip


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
    """No hands: every order finishes after its moves and services (to the 0.1 s step), no
    stops; a departure delay adds itself."""
    orders = [(0, 1, 2, 3), (3, 1, 0, 2), (2,)]
    result = run(cell, parts, orders)
    for order, finish in zip(orders, result.finish):
        assert finish - 10.0 == pytest.approx(
            nominal(cell, parts, order), abs=0.1 * (len(order) + 2)
        )
    assert (result.stops == 0).all() and (result.paused == 0).all()
    delayed = run(cell, parts, [(0, 1, 2, 3)], delays=[1.5])
    assert delayed.finish[0] == pytest.approx(result.finish[0] + 1.5, abs=0.11)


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


def test_a_hand_that_never_leaves_leaves_the_order_unfinished(cell, parts):
    """A hand parked on workpiece 1 for good: the rollout runs out of time (finish is far off)."""
    hand = np.array(cell.workpieces[1].position)

    def hands_at(times):
        points = np.full((len(times), 2, 2), np.nan)
        points[:, 1] = hand
        return points

    result = run(cell, parts, [(1,)], hands_at, max_seconds=8.0)
    assert result.finish[0] > 100.0 and result.stops[0] == 1
