"""The simulated UR10e and the ur_rtde adapter's import guard."""

import numpy as np
import pytest

from forehand.hrc.arm.ik import inspection_joints
from forehand.hrc.arm.motion import movej
from forehand.hrc.arm.robot import (
    Dwell,
    MoveJ,
    NotConnectedError,
    Pause,
    Resume,
    SimulatedUR10e,
    Stop,
    URRTDERobot,
    make_robot,
)
from forehand.hrc.arm.ur10e import base_transform, forward_kinematics
from forehand.hrc.cell.workcell import Workcell


@pytest.fixture(scope="module")
def workcell():
    return Workcell()


@pytest.fixture
def robot(workcell):
    robot = SimulatedUR10e(workcell)
    robot.connect()
    return robot


@pytest.fixture(scope="module")
def target(workcell):
    return inspection_joints(workcell)[0]


def run_until_idle(robot, dt=1 / 30, limit=2000):
    for _ in range(limit):
        if not robot.busy:
            return
        robot.step(dt)
    raise AssertionError("robot still busy")


def test_movej_reaches_target_at_exact_duration(workcell, robot, target):
    """A MoveJ finishes exactly at its movej duration, at the target, even between steps."""
    duration = movej(workcell.robot.home_joints, target).duration
    robot.send(MoveJ(target))
    run_until_idle(robot)
    finish = [e for e in robot.events if e.kind == "finish"]
    assert len(finish) == 1 and finish[0].time == pytest.approx(duration, abs=1e-12)
    np.testing.assert_array_equal(robot.q, target)


def test_movej_follows_the_trajectory(workcell, robot, target):
    """Mid-move the arm is where the movej trajectory says, and reports busy."""
    trajectory = movej(workcell.robot.home_joints, target)
    robot.send(MoveJ(target))
    robot.step(0.5)
    observation = robot.observe()
    np.testing.assert_allclose(observation.q, trajectory.position(0.5), atol=1e-12)
    assert observation.busy and observation.current == "movej" and not observation.paused
    flange = forward_kinematics(observation.q, base_transform(workcell.robot))[:3, 3]
    np.testing.assert_allclose(observation.tcp_position, flange)


def test_until_idle_stops_at_the_finish_instant(workcell, robot, target):
    """step(until_idle=True) returns at the exact instant the queue empties."""
    duration = movej(workcell.robot.home_joints, target).duration
    robot.send(MoveJ(target))
    robot.send(Dwell(0.25))
    advanced = robot.step(duration + 1.0, until_idle=True)
    assert advanced == pytest.approx(duration + 0.25, abs=1e-12)
    assert robot.time == pytest.approx(duration + 0.25, abs=1e-12) and not robot.busy


def test_dwell_holds_still(robot):
    """A Dwell keeps the arm where it is for its seconds."""
    q0 = robot.q.copy()
    robot.send(Dwell(1.0))
    robot.step(0.6)
    assert robot.busy and robot.observe().current == "dwell"
    robot.step(0.6)
    assert not robot.busy
    np.testing.assert_array_equal(robot.q, q0)


def test_pause_freezes_and_resume_finishes_at_target(workcell, robot, target):
    """Pause holds the arm in place; Resume re-plans from there and ends at the target."""
    duration = movej(workcell.robot.home_joints, target).duration
    robot.send(MoveJ(target))
    robot.step(0.5)
    robot.send(Pause())
    frozen = robot.q.copy()
    for _ in range(30):
        robot.step(1 / 30)
    np.testing.assert_array_equal(robot.q, frozen)
    assert robot.observe().paused and robot.busy
    robot.send(Resume())
    remaining = movej(frozen, target).duration
    run_until_idle(robot)
    np.testing.assert_array_equal(robot.q, target)
    finish = [e for e in robot.events if e.kind == "finish"][0]
    assert finish.time == pytest.approx(0.5 + 1.0 + remaining, abs=1e-9)
    assert finish.time > duration


def test_paused_dwell_continues_with_time_left(robot):
    """A Dwell paused half-way needs only its remaining seconds after Resume."""
    robot.send(Dwell(1.0))
    robot.step(0.4)
    robot.send(Pause())
    robot.step(2.0)
    robot.send(Resume())
    robot.step(0.6, until_idle=True)
    assert not robot.busy
    assert robot.events[-1].time == pytest.approx(3.0)


def test_stop_clears_queue(robot, target):
    """Stop drops the current command and the queue; the arm stands still, not paused."""
    robot.send(MoveJ(target))
    robot.send(Dwell(1.0))
    robot.step(0.3)
    robot.send(Pause())
    robot.send(Stop())
    here = robot.q.copy()
    robot.step(1.0)
    assert not robot.busy and not robot.paused
    np.testing.assert_array_equal(robot.q, here)


def test_commands_when_disconnected_raise(workcell, target):
    """Sending, observing and stepping need a connection."""
    robot = SimulatedUR10e(workcell)
    with pytest.raises(NotConnectedError, match="not connected"):
        robot.send(MoveJ(target))
    with pytest.raises(NotConnectedError):
        robot.observe()
    with pytest.raises(NotConnectedError):
        robot.step(0.1)
    robot.connect()
    robot.disconnect()
    with pytest.raises(NotConnectedError):
        robot.send(Pause())


def test_movej_validates_its_target():
    """MoveJ rejects a wrong shape, non-finite angles and non-positive speeds."""
    with pytest.raises(ValueError, match="6 finite"):
        MoveJ(np.zeros(5))
    with pytest.raises(ValueError, match="6 finite"):
        MoveJ(np.array([0, 0, 0, 0, 0, np.nan]))
    with pytest.raises(ValueError, match="speed"):
        MoveJ(np.zeros(6), speed=0.0)
    with pytest.raises(ValueError, match="seconds"):
        Dwell(-1.0)


def test_urrtde_missing_dependency_message():
    """Without ur_rtde installed, connecting names the pip package to install."""
    try:
        import rtde_control  # noqa: F401
    except ImportError:
        pass
    else:
        pytest.skip("ur_rtde is installed here")
    robot = URRTDERobot("192.0.2.1")
    with pytest.raises(ImportError, match="pip install ur-rtde"):
        robot.connect()
    with pytest.raises(NotConnectedError):
        robot.send(Pause())


def test_make_robot(workcell):
    """make_robot builds the simulated or the real robot by name."""
    assert isinstance(make_robot("sim", workcell), SimulatedUR10e)
    assert isinstance(make_robot("ur", host="192.0.2.1"), URRTDERobot)
    with pytest.raises(ValueError, match="unknown robot kind"):
        make_robot("kuka")
