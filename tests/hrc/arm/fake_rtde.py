"""A tiny kinematic fake of ur_rtde's ``rtde_control`` / ``rtde_receive`` for the adapter tests.

One :class:`FakeArm` holds the joints and its own clock (``now``; tests move it with
:meth:`FakeArm.advance`) and records every call made on either interface in ``calls``. An
asynchronous ``moveJ`` starts after ``start_delay`` seconds (meanwhile the arm is steady and not
yet moving, as a real controller is for a few milliseconds) and follows the same trapezoidal
``movej`` as the simulation; ``stopJ(a)`` brakes every joint linearly to rest, the fastest at
``a``. The TCP pose is reported as UR does: base frame, ``[x, y, z, rx, ry, rz]`` axis-angle
(computed by scipy, independently of the adapter's conversion back).
"""

from __future__ import annotations

import types

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from forehand.hrc.arm.motion import movej
from forehand.hrc.arm.ur10e import forward_kinematics


class FakeArm:
    def __init__(self, q: np.ndarray, start_delay: float = 0.02, now: float = 1000.0) -> None:
        self.now = float(now)
        self.start_delay = start_delay
        self.calls: list[tuple] = []
        self.hosts: list[tuple[str, str]] = []
        self._rest = np.asarray(q, dtype=np.float64).copy()
        self._move = None  # (start time, JointTrajectory)
        self._brake = None  # (start time, q, qd, seconds)

    def clock(self) -> float:
        return self.now

    def advance(self, seconds: float) -> None:
        self.now += seconds

    def state(self) -> tuple[np.ndarray, np.ndarray]:
        """Joints and joint velocities now."""
        if self._brake is not None:
            since, q, qd, seconds = self._brake
            u = min(self.now - since, seconds)
            slow = 0.0 if seconds == 0 else u / seconds
            return q + qd * (u - 0.5 * slow * u), qd * (1.0 - slow)
        if self._move is not None:
            since, trajectory = self._move
            u = self.now - since
            if u >= trajectory.duration:
                return trajectory.q1.copy(), np.zeros(6)
            return trajectory.position(u), trajectory.velocity(u)
        return self._rest.copy(), np.zeros(6)

    # -- rtde_control ----------------------------------------------------------------------

    def moveJ(self, q, speed=1.05, acceleration=1.4, asynchronous=False):
        self.calls.append(("moveJ", q, speed, acceleration, asynchronous))
        start, _ = self.state()
        self._brake = None
        self._move = (self.now + self.start_delay, movej(start, np.asarray(q), speed, acceleration))
        return True

    def stopJ(self, a=2.0, asynchronous=False):
        self.calls.append(("stopJ", a, asynchronous))
        q, qd = self.state()
        self._move = None
        self._brake = (self.now, q, qd, float(np.max(np.abs(qd))) / a)

    def isSteady(self) -> bool:
        return not np.any(self.state()[1])

    def stopScript(self):
        self.calls.append(("stopScript",))

    # -- rtde_receive ----------------------------------------------------------------------

    def getActualQ(self) -> list[float]:
        return self.state()[0].tolist()

    def getActualQd(self) -> list[float]:
        return self.state()[1].tolist()

    def getActualTCPPose(self) -> list[float]:
        flange = forward_kinematics(self.state()[0])
        rotation = Rotation.from_matrix(flange[:3, :3]).as_rotvec()
        return [*flange[:3, 3], *rotation]

    def getRobotMode(self) -> int:
        return 7  # running

    def getSafetyMode(self) -> int:
        return 1  # normal


class _Control:
    def __init__(self, arm: FakeArm, host: str) -> None:
        arm.hosts.append(("control", host))
        self._arm = arm
        for name in ("moveJ", "stopJ", "isSteady", "stopScript"):
            setattr(self, name, getattr(arm, name))

    def disconnect(self) -> None:
        self._arm.calls.append(("disconnect", "control"))


class _Receive:
    def __init__(self, arm: FakeArm, host: str) -> None:
        arm.hosts.append(("receive", host))
        self._arm = arm
        for name in ("getActualQ", "getActualQd", "getActualTCPPose", "getRobotMode"):
            setattr(self, name, getattr(arm, name))
        self.getSafetyMode = arm.getSafetyMode

    def disconnect(self) -> None:
        self._arm.calls.append(("disconnect", "receive"))


class _IO:
    def __init__(self, arm: FakeArm, host: str) -> None:
        arm.hosts.append(("io", host))
        self._arm = arm

    def setSpeedSlider(self, speed: float) -> bool:
        self._arm.calls.append(("setSpeedSlider", speed))
        return True

    def disconnect(self) -> None:
        self._arm.calls.append(("disconnect", "io"))


def fake_modules(arm: FakeArm) -> tuple[types.ModuleType, types.ModuleType, types.ModuleType]:
    """``(rtde_control, rtde_receive, rtde_io)`` modules whose interfaces drive ``arm`` (the
    speed slider is recorded, not simulated)."""
    control = types.ModuleType("rtde_control")
    control.RTDEControlInterface = lambda host: _Control(arm, host)
    receive = types.ModuleType("rtde_receive")
    receive.RTDEReceiveInterface = lambda host: _Receive(arm, host)
    io = types.ModuleType("rtde_io")
    io.RTDEIOInterface = lambda host: _IO(arm, host)
    return control, receive, io


def controller_on_ur_port(state):
    """A started fake controller (``forehand.hrc.arm.fake_rtde``) on 127.0.0.1:30004, where
    ur_rtde connects; skips the test without ur_rtde or when the port is taken. The caller
    stops it."""
    from forehand.hrc.arm.fake_rtde import FakeRTDEServer

    pytest.importorskip("rtde_receive", reason="needs ur_rtde (pip install ur-rtde)")
    fake = FakeRTDEServer(state)
    try:
        fake.start()
    except OSError as error:
        pytest.skip(f"port 30004 is not free for the fake UR controller: {error}")
    return fake
