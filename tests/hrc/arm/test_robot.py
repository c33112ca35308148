"""The simulated UR10e (exact time, the stopping model), the stopping helper and make_robot."""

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
    stopping_time_and_angle,
)
from forehand.hrc.arm.ur10e import base_transform, forward_kinematics
from forehand.hrc.cell.workcell import RobotConfig, Workcell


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


@pytest.fixture(scope="module")
def trajectory(workcell, target):
    """home -> target: 1.94 s, accelerating until 0.75 s, cruising at 1.05 rad/s until 1.19 s."""
    return movej(workcell.robot.home_joints, target)


def kinds(events):
    return [(event.kind, type(event.command).__name__) for event in events]


def on_the_path(q, trajectory):
    """Whether q lies on the segment q0 -> q1 (the movej's joint path)."""
    delta = trajectory.q1 - trajectory.q0
    s = float(np.dot(q - trajectory.q0, delta) / np.dot(delta, delta))
    return 0.0 <= s <= 1.0 and np.allclose(trajectory.q0 + s * delta, q, atol=1e-12)


# -- following commands ------------------------------------------------------------------------


def test_movej_reaches_target_at_exact_duration(robot, target, trajectory):
    """A MoveJ starts at once and finishes exactly at its movej duration, at the target."""
    robot.send(MoveJ(target))
    for k in range(1, 100):
        robot.advance_to(k / 30)
    events = robot.observe().events
    assert kinds(events) == [("start", "MoveJ"), ("finish", "MoveJ")]
    assert events[0].time == 0.0
    assert events[1].time == pytest.approx(trajectory.duration, abs=1e-12)
    np.testing.assert_array_equal(robot.q, target)
    assert not robot.observe().busy and robot.observe().current == "idle"


def test_movej_follows_the_trajectory(workcell, robot, target, trajectory):
    """Mid-move q and qd are the trajectory's, the flange pose is in the world frame."""
    robot.send(MoveJ(target))
    robot.advance_to(0.5)
    observation = robot.observe()
    np.testing.assert_allclose(observation.q, trajectory.position(0.5), atol=1e-12)
    np.testing.assert_allclose(observation.qd, trajectory.velocity(0.5), atol=1e-12)
    assert np.abs(observation.qd).max() == pytest.approx(1.4 * 0.5)  # accelerating at 1.4
    assert observation.busy and observation.current == "movej"
    assert not observation.paused and not observation.stopping
    pose = forward_kinematics(observation.q, base_transform(workcell.robot))
    np.testing.assert_allclose(observation.tcp_pose, pose, atol=1e-12)
    np.testing.assert_array_equal(observation.tcp_position, observation.tcp_pose[:3, 3])


def test_advance_to_lands_exactly_on_the_time_asked(robot, target):
    """advance_to(k / 30) makes the clock exactly k / 30, with no accumulated drift."""
    robot.send(MoveJ(target))
    robot.send(Dwell(1.0))
    for k in range(1, 301):
        assert robot.advance_to(k / 30) == k / 30
        assert robot.time == k / 30
    with pytest.raises(ValueError, match="back"):
        robot.advance_to(1.0)


def test_until_idle_stops_at_the_finish_instant(robot, target, trajectory):
    """advance_to(..., until_idle=True) returns at the exact instant the queue empties."""
    robot.send(MoveJ(target))
    robot.send(Dwell(0.25))
    stopped = robot.advance_to(trajectory.duration + 1.0, until_idle=True)
    assert stopped == pytest.approx(trajectory.duration + 0.25, abs=1e-12)
    assert robot.time == stopped and not robot.busy
    assert robot.observe().events[-1].time == stopped
    assert robot.step(0.5, until_idle=True) == 0.5  # idle: nothing ends early


def test_dwell_holds_still(robot):
    """A Dwell keeps the arm where it is, velocity 0, for its seconds."""
    q0 = robot.q
    robot.send(Dwell(1.0))
    robot.step(0.6)
    observation = robot.observe()
    assert observation.busy and observation.current == "dwell"
    np.testing.assert_array_equal(observation.qd, np.zeros(6))
    robot.step(0.6)
    assert not robot.busy
    np.testing.assert_array_equal(robot.q, q0)
    finish = robot.observe().events[-1]
    assert finish.kind == "finish" and finish.time == pytest.approx(1.0, abs=1e-12)


def test_events_are_reported_once_and_in_order(robot, target):
    """observe() reports each event once; the history stays in .events."""
    robot.send(Dwell(0.1))
    robot.send(MoveJ(target))
    robot.advance_to(0.05)
    first = robot.observe().events
    assert kinds(first) == [("start", "Dwell")]
    assert robot.observe().events == ()
    robot.advance_to(0.2)
    second = robot.observe().events
    assert kinds(second) == [("finish", "Dwell"), ("start", "MoveJ")]
    assert second[0].time == second[1].time == pytest.approx(0.1, abs=1e-15)
    assert robot.observe().events == ()
    assert robot.events == [*first, *second]


# -- stopping ----------------------------------------------------------------------------------


def test_stopping_time_and_angle_matches_the_issue_example():
    """stopJ at 2 rad/s^2 from 1.05 rad/s: 0.525 s, 0.2756 rad; the fastest joint leads."""
    seconds, angle = stopping_time_and_angle(np.array([0.3, -1.05, 0.0, 0.7, 0.0, 0.1]), 2.0)
    assert seconds == pytest.approx(0.525, abs=1e-15)
    assert angle == pytest.approx(0.275625, abs=1e-15)
    assert stopping_time_and_angle(np.zeros(6), 4.0) == (0.0, 0.0)
    with pytest.raises(ValueError, match="deceleration"):
        stopping_time_and_angle(np.ones(6), 0.0)
    with pytest.raises(ValueError, match="qd"):
        stopping_time_and_angle(np.array([np.nan] * 6), 2.0)


def test_pause_decelerates_along_the_path_then_holds(workcell, target, trajectory):
    """Paused while cruising at 1.05 rad/s with stopJ's 2 rad/s^2: the leading joint slows at
    exactly 2 rad/s^2, the arm stays on the movej's path, rests after 0.525 s having turned
    0.2756 rad, and holds there, paused."""
    robot = SimulatedUR10e(workcell, stop_deceleration=2.0)
    robot.connect()
    robot.send(MoveJ(target))
    robot.advance_to(1.0)
    before = robot.observe()
    assert np.abs(before.qd).max() == pytest.approx(1.05, abs=1e-12)
    robot.send(Pause())
    seconds, angle = stopping_time_and_angle(before.qd, 2.0)
    speeds = []
    for t in (1.1, 1.2, 1.3):
        robot.advance_to(t)
        observation = robot.observe()
        assert observation.paused and observation.stopping and observation.busy
        assert on_the_path(observation.q, trajectory)
        speeds.append(np.abs(observation.qd).max())
    np.testing.assert_allclose(np.diff(speeds), [-0.2, -0.2], atol=1e-12)
    robot.advance_to(1.0 + seconds - 1e-9)
    assert robot.stopping
    robot.advance_to(3.0)
    rest = robot.observe()
    assert rest.paused and not rest.stopping and rest.busy and rest.current == "movej"
    np.testing.assert_array_equal(rest.qd, np.zeros(6))
    assert np.abs(rest.q - before.q).max() == pytest.approx(angle, abs=1e-12)
    assert angle == pytest.approx(0.2756, abs=1e-4)
    robot.advance_to(4.0)
    np.testing.assert_array_equal(robot.q, rest.q)  # held
    assert all(event.kind == "start" for event in robot.events)


def test_resume_replans_from_the_rest_pose(robot, target):
    """After the stop, Resume moves from the rest pose to the interrupted target; the one
    MoveJ finishes once, at resume time + movej(rest, target)."""
    robot.send(MoveJ(target))
    robot.advance_to(1.0)
    robot.send(Pause())
    robot.advance_to(2.0)
    rest = robot.q
    robot.send(Resume())
    assert not robot.paused
    finished = robot.advance_to(10.0, until_idle=True)
    assert finished == pytest.approx(2.0 + movej(rest, target).duration, abs=1e-12)
    np.testing.assert_array_equal(robot.q, target)
    assert kinds(robot.observe().events) == [("start", "MoveJ"), ("finish", "MoveJ")]


def test_resume_while_decelerating_waits_for_rest(robot, target):
    """A Resume during the stop lets the arm come to rest first, then re-plans from there."""
    robot.send(MoveJ(target))
    robot.advance_to(1.0)
    seconds, _ = stopping_time_and_angle(robot.qd, robot.stop_deceleration)
    robot.send(Pause())
    robot.advance_to(1.1)
    robot.send(Resume())
    observation = robot.observe()
    assert not observation.paused and observation.stopping
    robot.advance_to(1.0 + seconds)
    rest = robot.observe()
    assert not rest.stopping
    np.testing.assert_allclose(rest.qd, np.zeros(6), atol=1e-12)
    finished = robot.advance_to(10.0, until_idle=True)
    assert finished == pytest.approx(1.0 + seconds + movej(rest.q, target).duration, abs=1e-9)
    np.testing.assert_array_equal(robot.q, target)


def test_a_gentle_stop_never_overshoots_the_target(workcell, target, trajectory):
    """Paused while the move is already braking harder than stop_deceleration, the arm keeps
    the move's own braking and rests on the target, never past it."""
    robot = SimulatedUR10e(workcell, stop_deceleration=0.5)
    robot.connect()
    robot.send(MoveJ(target))
    robot.advance_to(trajectory.duration - 0.3)
    robot.send(Pause())
    for k in range(1, 40):
        robot.advance_to(trajectory.duration - 0.3 + k * 0.01)
        assert on_the_path(robot.q, trajectory)
    assert not robot.stopping and robot.paused
    np.testing.assert_allclose(robot.q, target, atol=1e-9)
    robot.send(Resume())
    robot.advance_to(robot.time)  # the re-planned move is (almost) empty
    assert not robot.busy


def test_paused_dwell_continues_with_time_left(robot):
    """A Dwell paused after 0.4 s needs only its remaining 0.6 s after Resume."""
    robot.send(Dwell(1.0))
    robot.advance_to(0.4)
    robot.send(Pause())
    observation = robot.observe()
    assert observation.paused and not observation.stopping  # nothing to decelerate
    robot.advance_to(2.4)
    assert robot.busy
    robot.send(Resume())
    robot.advance_to(5.0, until_idle=True)
    assert not robot.busy
    assert robot.observe().events[-1].time == pytest.approx(3.0, abs=1e-12)


def test_pause_holds_the_queue(robot, target):
    """Commands queued while paused wait; after Resume the first starts at once."""
    robot.send(Pause())
    robot.send(MoveJ(target))
    robot.advance_to(1.0)
    observation = robot.observe()
    assert observation.paused and observation.busy and observation.current == "idle"
    assert observation.events == ()
    robot.send(Resume())
    robot.advance_to(1.5)
    start = robot.observe().events[0]
    assert start.kind == "start" and start.time == 1.0


def test_stop_decelerates_then_drops_the_command_and_the_queue(robot, target, trajectory):
    """Stop empties the queue at once; the arm brakes along its path, and at rest the robot is
    idle, not paused, without a finish event; until_idle ends at that instant."""
    robot.send(MoveJ(target))
    robot.send(Dwell(1.0))
    robot.advance_to(1.0)
    seconds, angle = stopping_time_and_angle(robot.qd, robot.stop_deceleration)
    here = robot.q
    robot.send(Stop())
    observation = robot.observe()
    assert observation.stopping and observation.busy and not observation.paused
    rest = robot.advance_to(10.0, until_idle=True)
    assert rest == pytest.approx(1.0 + seconds, abs=1e-12)
    observation = robot.observe()
    assert not observation.busy and not observation.paused and not observation.stopping
    assert observation.current == "idle"
    assert observation.events == ()  # the start was reported before the Stop; no finish
    assert kinds(robot.events) == [("start", "MoveJ")]
    assert np.abs(robot.q - here).max() == pytest.approx(angle, abs=1e-12)
    assert on_the_path(robot.q, trajectory)


def test_a_resume_after_a_stop_does_not_revive_the_move(robot, target):
    """Pause and Resume while a Stop decelerates: at rest the move is dropped all the same."""
    robot.send(MoveJ(target))
    robot.advance_to(1.0)
    robot.send(Stop())
    robot.send(Pause())
    robot.send(Resume())
    robot.advance_to(3.0)
    assert not robot.busy and not robot.paused
    assert kinds(robot.events) == [("start", "MoveJ")]


def test_stop_while_paused_at_rest_is_idle_at_once(robot, target):
    """Pause, wait for rest, then Stop: idle and not paused immediately, the arm still."""
    robot.send(MoveJ(target))
    robot.send(Dwell(1.0))
    robot.advance_to(0.3)
    robot.send(Pause())
    robot.advance_to(1.0)
    here = robot.q
    robot.send(Stop())
    assert not robot.busy and not robot.paused
    robot.advance_to(2.0)
    np.testing.assert_array_equal(robot.q, here)
    assert robot.observe().current == "idle"


# -- construction and errors -------------------------------------------------------------------


def test_stop_deceleration_comes_from_the_workcell(workcell, tmp_path):
    """The default is the workcell's robot.stop_deceleration (4 rad/s^2), which TOML sets."""
    assert RobotConfig().stop_deceleration == 4.0
    assert SimulatedUR10e(workcell).stop_deceleration == 4.0
    assert SimulatedUR10e(workcell, stop_deceleration=2.0).stop_deceleration == 2.0
    path = tmp_path / "cell.toml"
    path.write_text("[robot]\nstop_deceleration = 2.5\n")
    cell = Workcell.from_toml(path)
    assert cell.robot.stop_deceleration == 2.5
    assert SimulatedUR10e(cell).stop_deceleration == 2.5
    assert Workcell.from_toml(path).to_toml().count("stop_deceleration = 2.5") == 1
    path.write_text("[robot]\nstop_deceleration = -1.0\n")
    with pytest.raises(ValueError, match=r"cell.toml.*robot.stop_deceleration must be positive"):
        Workcell.from_toml(path)
    with pytest.raises(ValueError, match="SimulatedUR10e.stop_deceleration"):
        SimulatedUR10e(workcell, stop_deceleration=0.0)


def test_commands_when_disconnected_raise(workcell, target):
    """Sending, observing and advancing need a connection."""
    robot = SimulatedUR10e(workcell)
    with pytest.raises(NotConnectedError, match="not connected"):
        robot.send(MoveJ(target))
    with pytest.raises(NotConnectedError):
        robot.observe()
    with pytest.raises(NotConnectedError):
        robot.step(0.1)
    with pytest.raises(NotConnectedError):
        robot.advance_to(0.1)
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


def test_make_robot(workcell):
    """make_robot builds the simulated or the real robot by name or by ur:// URL."""
    assert isinstance(make_robot("sim", workcell), SimulatedUR10e)
    for kind in ("rtde", "ur"):
        robot = make_robot(kind, host="192.0.2.1")
        assert isinstance(robot, URRTDERobot) and robot.host == "192.0.2.1"
    cell = Workcell(robot=RobotConfig(speed=0.5, acceleration=0.9, stop_deceleration=3.0))
    robot = make_robot("ur://10.0.0.2", cell)
    assert isinstance(robot, URRTDERobot) and robot.host == "10.0.0.2"
    assert (robot.speed, robot.acceleration, robot.deceleration) == (0.5, 0.9, 3.0)
    assert make_robot("ur://10.0.0.2/", host="10.0.0.2").host == "10.0.0.2"


@pytest.mark.parametrize(
    ("kind", "kwargs", "message"),
    [
        ("kuka", {}, "unknown robot kind 'kuka': expected 'sim', 'rtde'"),
        ("sim", {}, r"make_robot\('sim'\) needs a workcell"),
        ("rtde", {}, r"make_robot\('rtde'\) needs the robot's host"),
        ("ur", {}, r"make_robot\('ur'\) needs the robot's host"),
        ("ur://", {}, "must be ur://HOST"),
        ("ur://10.0.0.2/x", {}, "must be ur://HOST"),
        ("ur://10.0.0.2", {"host": "10.0.0.3"}, "names host '10.0.0.2' but host='10.0.0.3'"),
    ],
)
def test_make_robot_errors(kind, kwargs, message):
    """Unknown kinds, missing workcell or host and malformed URLs are named."""
    with pytest.raises(ValueError, match=message):
        make_robot(kind, **kwargs)


def test_the_speed_slider_stretches_a_move_in_time_not_in_space():
    """At half speed a move takes twice as long, passes through the same joints (the path is
    the trajectory's), and reports half the joint speed; changed mid-move the arm continues
    from where it is; a dwell is not slowed."""
    from forehand.hrc.arm.robot import SetSpeed

    workcell = Workcell()
    target = inspection_joints(workcell)[0]
    full = SimulatedUR10e(workcell)
    full.connect()
    full.send(MoveJ(target))
    full.advance_to(0.4)
    q_full, qd_full = full.q, full.qd
    half = SimulatedUR10e(workcell)
    half.connect()
    half.send(SetSpeed(0.5))
    half.send(MoveJ(target))
    half.advance_to(0.8)
    np.testing.assert_allclose(half.q, q_full, atol=1e-12)
    np.testing.assert_allclose(half.qd, 0.5 * qd_full, atol=1e-12)
    duration = movej(workcell.robot.home_joints, target, workcell.robot.speed,
                     workcell.robot.acceleration).duration  # fmt: skip
    half.send(SetSpeed(1.0))  # back to full speed at 0.8 s: 0.4 s of trajectory done
    assert half.advance_to(10.0, until_idle=True) == pytest.approx(0.8 + duration - 0.4)
    np.testing.assert_allclose(half.q, target, atol=1e-12)
    half.send(SetSpeed(0.1))
    half.send(Dwell(1.0))
    start = half.time
    assert half.advance_to(start + 5.0, until_idle=True) == pytest.approx(start + 1.0)
    with pytest.raises(ValueError, match=r"SetSpeed.fraction must be in \(0, 1\]"):
        SetSpeed(0.0)
