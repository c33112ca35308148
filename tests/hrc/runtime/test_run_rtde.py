"""The same loop code drives the real arm's adapter: run_loop over URRTDERobot and a fake ur_rtde."""

import sys
from pathlib import Path

import numpy as np
import pytest

from forehand.hrc.arm.robot import URRTDERobot
from forehand.hrc.arm.travel import travel_time_matrix
from forehand.hrc.cell.workcell import Workcell
from forehand.hrc.perception.hands import HandReport
from forehand.hrc.planning.contract import PlanDecision
from forehand.hrc.runtime.run import run_loop

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "arm"))
from fake_rtde import FakeArm, fake_modules  # noqa: E402


class InOrder:
    name = "in-order"

    def plan(self, state):
        return PlanDecision(tuple(state.remaining))


class NoHands:
    def read(self, now):
        return HandReport.unseen(now)


class HandOnFirst:
    """A hand on workpiece 0 from ``start`` to ``end`` (fake-clock seconds)."""

    def __init__(self, workcell, start, end):
        self.where = np.array([[*workcell.workpieces[0].position, 0.07], [np.nan] * 3])
        self.start, self.end = start, end

    def read(self, now):
        if self.start <= now < self.end:
            return HandReport(now, self.where, np.array([True, False]), np.array([1.0, 0.0]))
        return HandReport.unseen(now)


class FakeClock:
    """The fake arm's clock; waiting advances it (what the wall clock does for a real arm)."""

    def __init__(self, arm):
        self.arm = arm

    def now(self):
        return self.arm.clock()

    def wait_until(self, t):
        self.arm.advance(max(0.0, t - self.arm.clock()))
        return self.arm.clock()


@pytest.fixture
def workcell():
    return Workcell()


def test_run_loop_drives_the_rtde_adapter_through_every_visit(workcell):
    arm = FakeArm(workcell.robot.home_joints)
    robot = URRTDERobot("192.0.2.1", workcell, clock=arm.clock, modules=fake_modules(arm))
    robot.connect()
    log = run_loop(workcell, robot, NoHands(), FakeClock(arm), InOrder(), max_seconds=60)
    assert log.finished and [v.workpiece for v in log.visits] == [0, 1, 2, 3]
    # every move went out as an asynchronous moveJ; the makespan is the travel times plus the
    # controller's start delay and the loop's polling (one period per command at most)
    sent = [call for call in arm.calls if call[0] == "moveJ"]
    assert len(sent) == 5 and all(call[4] is True for call in sent)
    durations = travel_time_matrix(workcell)
    route = [0, 1, 2, 3, 4, 0]
    ideal = sum(durations[a, b] for a, b in zip(route, route[1:]))
    assert ideal < log.makespan < ideal + 9 * (1 / 30 + arm.start_delay) + 1e-6
    np.testing.assert_allclose(log.q[-1], workcell.robot.home_joints, atol=1e-3)


def test_a_hand_on_the_target_stops_the_real_arm_with_stopj(workcell):
    arm = FakeArm(workcell.robot.home_joints)
    start = arm.clock()
    robot = URRTDERobot("192.0.2.1", workcell, clock=arm.clock, modules=fake_modules(arm))
    robot.connect()
    hands = HandOnFirst(workcell, start + 0.5, start + 4.0)
    log = run_loop(workcell, robot, hands, FakeClock(arm), InOrder(), max_seconds=60)
    assert log.finished and log.safety_stops >= 1
    assert any(call[0] == "stopJ" for call in arm.calls)
    assert log.visits[0].workpiece == 0 and log.visits[0].service_start >= 4.0
