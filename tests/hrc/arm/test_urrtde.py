"""URRTDERobot against a kinematic fake of ur_rtde: what it sends, when, and what it reports."""

import sys

import numpy as np
import pytest
from fake_rtde import FakeArm, fake_modules
from scipy.spatial.transform import Rotation

from forehand.hrc.arm.ik import inspection_joints
from forehand.hrc.arm.motion import movej
from forehand.hrc.arm.robot import (
    Dwell,
    MoveJ,
    NotConnectedError,
    Pause,
    Resume,
    SetSpeed,
    Stop,
    URRTDERobot,
    pose_from_axis_angle,
)
from forehand.hrc.arm.ur10e import base_transform, forward_kinematics
from forehand.hrc.cell.workcell import RobotConfig, Workcell

HOST = "192.0.2.1"


@pytest.fixture(scope="module")
def workcell():
    # A base pose unlike the default, so a base-frame pose could not pass for a world-frame one.
    return Workcell(robot=RobotConfig(base_position=(0.05, 0.6, 0.02), base_yaw=1.4))


@pytest.fixture(scope="module")
def targets(workcell):
    return inspection_joints(workcell)


@pytest.fixture
def arm(workcell):
    return FakeArm(workcell.robot.home_joints)


@pytest.fixture
def robot(workcell, arm):
    robot = URRTDERobot(HOST, workcell, clock=arm.clock, modules=fake_modules(arm))
    robot.connect()
    return robot


def moves(arm):
    return [call for call in arm.calls if call[0] == "moveJ"]


def run(arm, robot, seconds, period=0.01):
    """Observe every ``period`` for ``seconds`` of the fake's clock; all events seen."""
    events = []
    for _ in range(round(seconds / period)):
        arm.advance(period)
        events += robot.observe().events
    return events


def test_connect_opens_both_interfaces_on_the_host(arm, robot):
    """connect() opens the control and the receive interface on the host, once."""
    robot.connect()
    assert arm.hosts == [("control", HOST), ("receive", HOST), ("io", HOST)]
    assert robot.is_connected and robot.robot_mode == 7 and robot.safety_mode == 1


def test_movej_is_sent_asynchronously_with_speed_acceleration_and_joints(workcell, arm, targets):
    """A MoveJ on an idle robot is sent at once: moveJ(list of 6 floats, speed, acc, True),
    with the robot's defaults or the command's own values."""
    robot = URRTDERobot(
        HOST, workcell, speed=0.8, acceleration=1.1, clock=arm.clock, modules=fake_modules(arm)
    )
    robot.connect()
    robot.send(MoveJ(targets[0]))
    robot.send(MoveJ(targets[1], speed=0.4, acceleration=0.6))
    ((name, q, speed, acceleration, asynchronous),) = moves(arm)
    assert name == "moveJ" and asynchronous is True
    assert isinstance(q, list) and all(type(v) is float for v in q)
    assert q == targets[0].tolist() and (speed, acceleration) == (0.8, 1.1)
    run(arm, robot, movej(workcell.robot.home_joints, targets[0], 0.8, 1.1).duration + 0.1)
    assert moves(arm)[1] == ("moveJ", targets[1].tolist(), 0.4, 0.6, True)


def test_next_command_starts_only_after_steady_at_the_target(workcell, arm, robot, targets):
    """While the arm has not started (steady, away from the target) or is moving, the queue
    waits; the first poll that sees it steady at the target finishes it and starts the next."""
    duration = movej(workcell.robot.home_joints, targets[0]).duration
    robot.send(MoveJ(targets[0]))
    robot.send(MoveJ(targets[1]))
    arm.advance(arm.start_delay / 2)
    assert arm.isSteady()
    observation = robot.observe()
    assert [e.kind for e in observation.events] == ["start"] and observation.current == "movej"
    run(arm, robot, duration - 0.05)
    assert len(moves(arm)) == 1
    events = run(arm, robot, 0.1)
    assert [(e.kind, e.command.q.tolist()) for e in events] == [
        ("finish", targets[0].tolist()),
        ("start", targets[1].tolist()),
    ]
    assert events[0].time == events[1].time
    assert (
        arm.start_delay + duration <= events[0].time - 1000.0 <= arm.start_delay + duration + 0.01
    )
    assert moves(arm)[1][1] == targets[1].tolist()


def test_events_are_reported_once_with_clock_times(workcell, arm, robot, targets):
    """Each start and finish comes once, stamped with the robot's clock."""
    robot.send(Dwell(0.5))
    robot.send(MoveJ(targets[0]))
    first = robot.observe()
    assert [(e.kind, type(e.command).__name__, e.time) for e in first.events] == [
        ("start", "Dwell", 1000.0)
    ]
    assert first.time == 1000.0 and robot.observe().events == ()
    events = run(arm, robot, 3.0)
    assert [(e.kind, type(e.command).__name__) for e in events] == [
        ("finish", "Dwell"),
        ("start", "MoveJ"),
        ("finish", "MoveJ"),
    ]
    assert 1000.5 <= events[0].time <= 1000.5 + 0.01 + 1e-9  # the first poll once it is due
    assert robot.observe().events == () and not robot.observe().busy


def test_pause_sends_stopJ_and_resume_resends_the_target(workcell, arm, robot, targets):
    """Pause -> stopJ(deceleration, asynchronous); stopping until steady, then held; Resume
    -> moveJ to the same target, which then finishes once."""
    robot.send(MoveJ(targets[0]))
    run(arm, robot, 1.0)
    robot.send(Pause())
    assert arm.calls[-1] == ("stopJ", 4.0, True)
    observation = robot.observe()
    assert observation.paused and observation.stopping and observation.busy
    assert np.abs(observation.qd).max() > 0
    run(arm, robot, 0.5)
    held = robot.observe()
    assert held.paused and not held.stopping and held.busy and held.current == "movej"
    np.testing.assert_array_equal(held.qd, np.zeros(6))
    assert len(moves(arm)) == 1
    robot.send(Resume())
    assert arm.calls[-1] == ("moveJ", targets[0].tolist(), 1.05, 1.4, True)
    events = run(arm, robot, 3.0)
    assert [e.kind for e in events] == ["finish"] and not robot.observe().busy


def test_resume_while_stopping_resends_once_at_rest(arm, robot, targets):
    """A Resume during the stop re-sends the target only when the arm is seen steady."""
    robot.send(MoveJ(targets[0]))
    run(arm, robot, 1.0)
    robot.send(Pause())
    arm.advance(0.05)
    robot.send(Resume())
    assert len(moves(arm)) == 1
    observation = robot.observe()
    assert observation.stopping and not observation.paused and len(moves(arm)) == 1
    run(arm, robot, 0.5)
    assert len(moves(arm)) == 2 and moves(arm)[1][1] == targets[0].tolist()


def test_stop_sends_stopJ_and_drops_the_queue(arm, robot, targets):
    """Stop -> stopJ; once steady the robot is idle, not paused, and nothing more is sent."""
    robot.send(MoveJ(targets[0]))
    robot.send(Dwell(1.0))
    robot.send(MoveJ(targets[1]))
    run(arm, robot, 1.0)
    robot.send(Stop())
    assert arm.calls[-1] == ("stopJ", 4.0, True)
    observation = robot.observe()
    assert observation.stopping and observation.busy and not observation.paused
    events = run(arm, robot, 3.0)
    assert events == []  # no finish for the abandoned move, nothing started
    observation = robot.observe()
    assert not observation.busy and not observation.stopping and observation.current == "idle"
    assert len(moves(arm)) == 1


def test_a_resume_after_a_stop_does_not_revive_the_move(arm, robot, targets):
    """Pause and Resume while a Stop decelerates: the dropped move is never re-sent."""
    robot.send(MoveJ(targets[0]))
    run(arm, robot, 1.0)
    robot.send(Stop())
    robot.send(Pause())
    robot.send(Resume())
    run(arm, robot, 1.0)
    observation = robot.observe()
    assert not observation.busy and not observation.paused and len(moves(arm)) == 1
    assert [call[0] for call in arm.calls].count("stopJ") == 1


def test_a_dwell_runs_on_the_clock_and_a_paused_one_keeps_its_time_left(arm, robot):
    """Dwell(1.0) paused after 0.4 s finishes 0.6 s after Resume; no stopJ for a still arm."""
    robot.send(Dwell(1.0))
    arm.advance(0.4)
    robot.send(Pause())
    assert not robot.observe().stopping
    assert not [call for call in arm.calls if call[0] == "stopJ"]
    arm.advance(5.0)
    assert robot.observe().busy
    robot.send(Resume())
    events = run(arm, robot, 1.0)
    assert [e.kind for e in events] == ["finish"]
    assert 1006.0 <= events[0].time <= 1006.0 + 0.01 + 1e-9  # the first poll once it is due


def test_tcp_pose_is_in_the_world_frame(workcell, arm, robot, targets):
    """tcp_pose is the workcell's base pose times the RTDE pose: the flange by forward
    kinematics in the world; q and qd are the arm's."""
    robot.send(MoveJ(targets[2]))
    run(arm, robot, 0.8)
    observation = robot.observe()
    q, qd = arm.state()
    np.testing.assert_allclose(observation.q, q, atol=1e-15)
    np.testing.assert_allclose(observation.qd, qd, atol=1e-15)
    assert np.abs(observation.qd).max() > 0.5
    world = forward_kinematics(q, base_transform(workcell.robot))
    np.testing.assert_allclose(observation.tcp_pose, world, atol=1e-12)
    assert np.abs(observation.tcp_position - forward_kinematics(q)[:3, 3]).max() > 0.05


@pytest.mark.parametrize("angle", [0.0, 1e-10, 0.3, 2.0, np.pi - 1e-6])
def test_pose_from_axis_angle_inverts_the_rotation_vector(angle):
    """UR axis-angle poses become the same transform scipy builds, small angles included."""
    axis = np.array([0.3, -0.5, 0.8]) / np.linalg.norm([0.3, -0.5, 0.8])
    pose = np.array([0.1, -0.2, 0.3, *(axis * angle)])
    T = pose_from_axis_angle(pose)
    np.testing.assert_allclose(T[:3, :3], Rotation.from_rotvec(pose[3:]).as_matrix(), atol=1e-14)
    np.testing.assert_array_equal(T[:3, 3], pose[:3])
    np.testing.assert_array_equal(T[3], [0, 0, 0, 1])
    with pytest.raises(ValueError, match="6 finite numbers"):
        pose_from_axis_angle(np.zeros(5))


def test_disconnect_stops_the_arm_first(arm, robot, targets):
    """disconnect: a blocking stopJ, stopScript, then the interfaces closed; then unusable."""
    robot.send(MoveJ(targets[0]))
    arm.calls.clear()
    robot.disconnect()
    assert arm.calls == [
        ("stopJ", 4.0, False),
        ("stopScript",),
        ("disconnect", "control"),
        ("disconnect", "receive"),
        ("disconnect", "io"),
    ]
    assert not robot.is_connected
    with pytest.raises(NotConnectedError, match=f"URRTDERobot\\({HOST}\\): cannot observe"):
        robot.observe()


def test_imports_ur_rtde_by_default(monkeypatch, workcell, targets):
    """Without modules=, connect() imports rtde_control, rtde_receive and rtde_io."""
    arm = FakeArm(workcell.robot.home_joints)
    control, receive, io = fake_modules(arm)
    monkeypatch.setitem(sys.modules, "rtde_control", control)
    monkeypatch.setitem(sys.modules, "rtde_receive", receive)
    monkeypatch.setitem(sys.modules, "rtde_io", io)
    robot = URRTDERobot(HOST, clock=arm.clock, probe=None)
    robot.connect()
    robot.send(MoveJ(targets[0]))
    assert arm.hosts == [("control", HOST), ("receive", HOST), ("io", HOST)]
    assert len(moves(arm)) == 1


def test_a_robot_that_does_not_answer_is_refused_before_ur_rtde_connects(monkeypatch, workcell):
    """The probe runs first: when the robot does not answer, no ur_rtde interface is built."""
    from forehand.hrc.arm.rtde_client import RobotNotAnswering

    arm = FakeArm(workcell.robot.home_joints)
    for name, module in zip(("rtde_control", "rtde_receive", "rtde_io"), fake_modules(arm)):
        monkeypatch.setitem(sys.modules, name, module)

    def silent(host, timeout):
        raise RobotNotAnswering(f"robot at {host}:30004 (RTDE) did not answer within {timeout} s")

    robot = URRTDERobot(HOST, clock=arm.clock, probe=silent, connect_timeout=0.5)
    with pytest.raises(RobotNotAnswering, match="did not answer within 0.5 s"):
        robot.connect()
    assert arm.hosts == [] and not robot.is_connected


def test_set_speed_is_the_speed_slider(workcell, arm, targets):
    """SetSpeed goes to RTDEIOInterface.setSpeedSlider and is reported; without rtde_io it is a
    clear error."""
    robot = URRTDERobot(HOST, workcell, clock=arm.clock, modules=fake_modules(arm))
    robot.connect()
    robot.send(SetSpeed(0.25))
    assert ("setSpeedSlider", 0.25) in arm.calls and robot.observe().speed_fraction == 0.25
    bare = URRTDERobot(HOST, workcell, clock=arm.clock, modules=fake_modules(arm)[:2])
    bare.connect()
    with pytest.raises(RuntimeError, match="SetSpeed needs the rtde_io interface"):
        bare.send(SetSpeed(0.5))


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


def test_settings_are_validated():
    """A missing host and non-positive rates are refused, naming the field."""
    with pytest.raises(ValueError, match="URRTDERobot.host"):
        URRTDERobot("  ")
    with pytest.raises(ValueError, match="URRTDERobot.deceleration"):
        URRTDERobot(HOST, deceleration=0.0)
    with pytest.raises(ValueError, match="URRTDERobot.tolerance"):
        URRTDERobot(HOST, tolerance=-1e-3)
