"""The dry-run robot: reads the real arm, never commands it, logs the exact ur_rtde calls."""

import math

import numpy as np
import pytest
from fake_rtde import controller_on_ur_port

from forehand.hrc.arm.dry_run import DRY_RUN_VARIABLES, DryRunRobot, make_dry_run_robot
from forehand.hrc.arm.fake_rtde import FakeURState
from forehand.hrc.arm.ik import inspection_joints
from forehand.hrc.arm.motion import movej
from forehand.hrc.arm.robot import Dwell, MoveJ, NotConnectedError, Pause, Resume, SetSpeed, Stop
from forehand.hrc.arm.rtde_calls import RTDECall, move_joints, set_speed_slider, stop_joints
from forehand.hrc.arm.rtde_client import RobotNotAnswering
from forehand.hrc.cell.workcell import Workcell

Q_REAL = (0.2, -2.2, 2.1, -1.5, -1.6, 0.1)


class Clock:
    """A wall clock the test moves by hand."""

    def __init__(self, now=500.0):
        self.now = now

    def __call__(self):
        return self.now


@pytest.fixture(scope="module")
def workcell():
    return Workcell()


@pytest.fixture(scope="module")
def targets(workcell):
    return inspection_joints(workcell)


def run_for(robot, clock, seconds, period=0.01):
    events = []
    for _ in range(round(seconds / period)):
        clock.now += period
        events += robot.observe().events
    return events


def test_call_text_is_the_call_it_makes():
    """Each mapped call's text, evaluated as Python, makes exactly the call apply() makes."""
    made = []

    class Recorder:
        def __getattr__(self, name):
            return lambda *args, **kwargs: made.append((name, args, kwargs))

    calls = [move_joints([0.0, -2.6, 2.6, -1.5, -1.5, 0.0], 0.8, 1.1), stop_joints(4.0),
             stop_joints(2.0, asynchronous=False), set_speed_slider(0.5)]  # fmt: skip
    for call in calls:
        call.apply(Recorder(), Recorder())
        namespace = {call.method: getattr(Recorder(), call.method)}
        eval(call.text(), namespace)
        assert made[-1] == made[-2]
    assert calls[0].text() == (
        "moveJ([0.0, -2.6, 2.6, -1.5, -1.5, 0.0], speed=0.8, acceleration=1.1, asynchronous=True)"
    )
    assert [c.text() for c in calls[1:]] == [
        "stopJ(4.0, asynchronous=True)",
        "stopJ(2.0, asynchronous=False)",
        "setSpeedSlider(0.5)",
    ]
    with pytest.raises(ValueError, match="RTDECall.interface must be 'control' or 'io'"):
        RTDECall("dashboard", "powerOn")


def test_without_a_host_commands_run_on_the_shadow_in_wall_clock_time(workcell, targets):
    """No host: the shadow starts at home, a MoveJ is logged as its moveJ call and finishes at
    the target once its trapezoid's duration has passed on the clock."""
    lines, clock = [], Clock()
    robot = DryRunRobot(None, workcell, log=lines.append, clock=clock)
    robot.connect()
    assert "nothing is sent to the robot" in lines[0]
    np.testing.assert_array_equal(robot.observe().q, workcell.robot.home_joints)
    robot.send(MoveJ(targets[0]))
    assert (
        lines[-1]
        == f"would send: moveJ({targets[0].tolist()!r}, speed=1.05, acceleration=1.4, asynchronous=True)"
    )
    duration = movej(np.asarray(workcell.robot.home_joints), targets[0], 1.05, 1.4).duration
    events = run_for(robot, clock, duration - 0.05)
    assert [e.kind for e in events] == ["start"] and robot.observe().busy
    events = run_for(robot, clock, 0.1)
    assert [e.kind for e in events] == ["finish"]
    np.testing.assert_allclose(robot.observe().q, targets[0], atol=1e-12)


def test_pause_resume_stop_and_slider_are_logged_as_the_adapter_sends_them(workcell, targets):
    """Pause mid-move -> stopJ(4.0, asynchronous=True); Resume -> moveJ to the same target once
    at rest; SetSpeed -> setSpeedSlider; a Dwell sends nothing; disconnect -> a blocking stopJ
    and stopScript."""
    lines, clock = [], Clock()
    robot = DryRunRobot(None, workcell, log=lines.append, clock=clock)
    robot.connect()
    robot.send(MoveJ(targets[1]))
    run_for(robot, clock, 0.5)
    robot.send(Pause())
    run_for(robot, clock, 1.0)
    assert robot.observe().paused and not robot.observe().stopping
    robot.send(SetSpeed(0.5))
    robot.send(Resume())
    robot.send(Dwell(0.2))
    run_for(robot, clock, 0.05)
    robot.send(Stop())
    robot.disconnect()
    move = f"moveJ({targets[1].tolist()!r}, speed=1.05, acceleration=1.4, asynchronous=True)"
    assert [
        line.removeprefix("would send: ") for line in lines if line.startswith("would send")
    ] == [
        move,
        "stopJ(4.0, asynchronous=True)",
        "setSpeedSlider(0.5)",
        move,
        "stopJ(4.0, asynchronous=True)",
        "stopJ(4.0, asynchronous=False)",
        "stopScript()",
    ]
    assert [c.method for c in robot.calls] == [
        "moveJ",
        "stopJ",
        "setSpeedSlider",
        "moveJ",
        "stopJ",
        "stopJ",
        "stopScript",
    ]


def test_probe_failure_is_fast_and_ur_rtde_is_never_called(workcell):
    """A robot that does not answer the probe: ConnectionError from connect(), before ur_rtde's
    receive interface (which would wait forever) is constructed."""
    made = []

    class Receive:
        def RTDEReceiveInterface(self, *args):
            made.append(args)

    def probe(host, timeout):
        raise RobotNotAnswering(f"robot at {host}:30004 (RTDE) did not answer: connect: refused")

    robot = DryRunRobot(
        "192.0.2.7", workcell, log=lambda line: None, receive_module=Receive(), probe=probe
    )
    with pytest.raises(ConnectionError, match="192.0.2.7:30004"):
        robot.connect()
    assert made == [] and not robot.is_connected
    with pytest.raises(NotConnectedError, match="DryRunRobot: cannot observe: not connected"):
        robot.observe()


def test_bad_arguments_are_refused(workcell):
    """An empty host or a non-positive timeout is a ValueError naming the field."""
    with pytest.raises(ValueError, match="DryRunRobot.host must name the robot"):
        DryRunRobot("  ", workcell)
    with pytest.raises(ValueError, match="DryRunRobot.timeout must be positive"):
        DryRunRobot("10.0.0.2", workcell, timeout=0.0)


@pytest.fixture(scope="module")
def server():
    """The real arm: a fake controller on 127.0.0.1:30004 (where ur_rtde connects)."""
    fake = controller_on_ur_port(FakeURState(q=Q_REAL, safety_mode=1))
    yield fake
    fake.stop()


def test_with_a_host_reads_the_real_arm_and_never_writes_to_it(server, workcell, targets):
    """With the real ur_rtde receive interface: connect logs the real joints (rad and deg), the
    shadow starts there, a MoveJ is only logged; the controller saw one output recipe (the
    dry run's few variables) and no input recipe, so nothing could be written to it."""
    lines = []
    robot = make_dry_run_robot("127.0.0.1", workcell, log=lines.append)
    robot.connect()
    try:
        assert lines[0].startswith("dry run: connected to ur://127.0.0.1 (receive only): joints ")
        assert "[0.20000, -2.20000, 2.10000, -1.50000, -1.60000, 0.10000] rad" in lines[0]
        assert f"{math.degrees(-2.2):.2f}" in lines[0] and "safety mode NORMAL" in lines[0]
        assert robot.observe().q.tolist() == list(Q_REAL)
        robot.send(MoveJ(targets[0]))
        assert lines[-1].startswith("would send: moveJ(")
        assert robot.real_joints().tolist() == list(Q_REAL)  # the real arm did not move
    finally:
        robot.disconnect()
    setups = server.setups()
    assert [kind for kind, *_ in setups] == ["outputs", "outputs"]  # the probe, then ur_rtde
    assert setups[-1][3] == tuple(DRY_RUN_VARIABLES)
