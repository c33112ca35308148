"""The UR adapter notices a controller that is gone: its stream closed or silent."""

import sys
from pathlib import Path

import numpy as np
import pytest

from forehand.hrc.arm.robot import MoveJ, RobotConnectionLost, URRTDERobot
from forehand.hrc.arm.travel import robot_poses
from forehand.hrc.cell.workcell import Workcell

sys.path.insert(0, str(Path(__file__).resolve().parent))
from fake_rtde import FakeArm, fake_modules  # noqa: E402


class _Stream:
    """ur_rtde's receive calls on a FakeArm, with the connection and timestamp it reports."""

    def __init__(self, arm: FakeArm) -> None:
        self.arm, self.connected, self.frozen = arm, True, None

    def isConnected(self) -> bool:  # noqa: N802 (ur_rtde's name)
        return self.connected

    def getTimestamp(self) -> float:  # noqa: N802
        return self.frozen if self.frozen is not None else self.arm.now

    def disconnect(self) -> None:
        self.arm.calls.append(("disconnect", "receive"))

    def __getattr__(self, name):
        return getattr(self.arm, name)


def _robot(workcell):
    arm = FakeArm(workcell.robot.home_joints)
    control, receive, io = fake_modules(arm)
    stream = _Stream(arm)
    receive.RTDEReceiveInterface = lambda host: stream
    robot = URRTDERobot("192.0.2.7", workcell, clock=arm.clock, modules=(control, receive, io))
    robot.connect()
    return robot, arm, stream


@pytest.mark.parametrize("how", ["closed", "silent"])
def test_a_lost_controller_is_raised_once_noticed_and_disconnect_still_closes(how):
    """A closed stream is lost at the next observation; a silent one after data_timeout; the
    message names the robot and the move; disconnect then closes without raising."""
    workcell = Workcell()
    robot, arm, stream = _robot(workcell)
    robot.send(MoveJ(robot_poses(workcell)[1]))
    arm.advance(0.2)
    robot.observe()
    if how == "closed":
        stream.connected = False
    else:
        stream.frozen = arm.now
        arm.advance(0.9)
        robot.observe()  # 0.9 s without a package: not yet
        arm.advance(0.2)
    with pytest.raises(RobotConnectionLost) as caught:
        robot.observe()
    problem = ("its RTDE connection closed" if how == "closed" else "no data from it for 1.1 s")
    assert str(caught.value) == f"ur://192.0.2.7: lost the robot controller ({problem}, mid-move)"
    assert robot.lost
    def refuse(*args, **kwargs):
        raise RuntimeError("RTDE is not connected")

    robot._control.stopJ = refuse
    robot.disconnect()  # the stop fails: not raised, the interfaces closed
    assert not robot.is_connected
    assert [c for c in arm.calls if c[0] == "disconnect"] == [("disconnect", "control"),
                                                              ("disconnect", "receive"),
                                                              ("disconnect", "io")]  # fmt: skip


def test_a_healthy_stream_is_never_lost():
    """A stream whose timestamp moves on is fine however long the run."""
    workcell = Workcell()
    robot, arm, _ = _robot(workcell)
    for _ in range(50):
        arm.advance(0.5)
        robot.observe()
    assert not robot.lost
    np.testing.assert_allclose(robot.observe().q, workcell.robot.home_joints)
