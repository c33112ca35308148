"""A dry run on the real cell: read the real arm, never command it, log what would be sent.

:class:`DryRunRobot` is a :class:`~forehand.hrc.arm.robot.URRTDERobot` whose control and IO
interfaces are a shadow :class:`~forehand.hrc.arm.robot.SimulatedUR10e`, advanced in wall-clock
(monotonic) time, so the loop above it plans, waits and progresses as with the real arm. The
adapter's queue, stop and resume logic is the real one; every call it makes goes through the
one command -> call mapping (:mod:`forehand.hrc.arm.rtde_calls`) and is logged as the exact
ur_rtde call (``moveJ([...], speed=1.05, acceleration=1.4, asynchronous=True)``,
``stopJ(4.0, asynchronous=True)``, ``setSpeedSlider(0.5)``), then executed on the shadow.

With a host, :meth:`DryRunRobot.connect` opens ur_rtde's receive interface only (after a probe
that fails fast if the robot does not answer), logs the real arm's joints and modes, and
starts the shadow there. No control interface is ever opened, so no command reaches the robot.
:meth:`DryRunRobot.observe` reports the shadow's state, not the real arm's.
"""

from __future__ import annotations

import math
import time as _time
from collections.abc import Callable
from typing import Any

import numpy as np

from forehand.hrc.arm.robot import (
    Command,
    MoveJ,
    NotConnectedError,
    RobotConnectionLost,
    RobotObservation,
    SetSpeed,
    SimulatedUR10e,
    Stop,
    URRTDERobot,
)
from forehand.hrc.arm.rtde_calls import RTDECall
from forehand.hrc.arm.rtde_client import RTDE_PORT, read_outputs
from forehand.hrc.arm.status import ROBOT_MODES, SAFETY_MODES, mode_name
from forehand.hrc.arm.ur10e import forward_kinematics
from forehand.hrc.arm.ur_pose import axis_angle_pose
from forehand.hrc.cell.workcell import Workcell

__all__ = ["DRY_RUN_VARIABLES", "DryRunRobot", "ShadowArm", "make_dry_run_robot"]

# What the dry run reads from the real arm (an explicit list: ur_rtde's default asks for 58).
DRY_RUN_VARIABLES = ["timestamp", "actual_q", "actual_qd", "actual_TCP_pose", "robot_mode",
                     "safety_mode"]  # fmt: skip


class ShadowArm:
    """ur_rtde's control, receive and IO calls made on a :class:`SimulatedUR10e` that follows
    ``clock`` (its time 0 is the clock's reading at creation).

    ``moveJ`` starts a move (the adapter sends one only to an arm at rest), ``stopJ(a)`` brakes
    along the path at ``a`` rad/s^2 and drops the move (a blocking ``stopJ`` runs the brake to
    rest at once), ``setSpeedSlider`` is the sim's speed slider, ``isSteady`` is "not moving".
    """

    def __init__(
        self,
        workcell: Workcell,
        q: np.ndarray | None = None,
        clock: Callable[[], float] = _time.monotonic,
    ) -> None:
        self.sim = SimulatedUR10e(workcell, q=q)
        self.sim.connect()
        self._clock = clock
        self._zero = float(clock())

    def _now(self) -> SimulatedUR10e:
        t = float(self._clock()) - self._zero
        if t > self.sim.time:
            self.sim.advance_to(t)
        return self.sim

    # -- rtde_control ----------------------------------------------------------------------

    def moveJ(self, q: list[float], speed: float, acceleration: float, asynchronous: bool) -> bool:
        self._now().send(MoveJ(np.asarray(q), speed, acceleration))
        if not asynchronous:
            self.sim.advance_to(self.sim.time + 3600.0, until_idle=True)
        return True

    def stopJ(self, a: float = 2.0, asynchronous: bool = False) -> bool:
        sim = self._now()
        sim.stop_deceleration = float(a)
        sim.send(Stop())
        if not asynchronous:
            sim.advance_to(sim.time + 3600.0, until_idle=True)
        return True

    def isSteady(self) -> bool:
        return not np.any(self._now().qd)

    def stopScript(self) -> None:
        pass

    # -- rtde_io ---------------------------------------------------------------------------

    def setSpeedSlider(self, speed: float) -> bool:
        self._now().send(SetSpeed(speed))
        return True

    # -- rtde_receive ----------------------------------------------------------------------

    def getActualQ(self) -> list[float]:
        return self._now().q.tolist()

    def getActualQd(self) -> list[float]:
        return self._now().qd.tolist()

    def getActualTCPPose(self) -> list[float]:
        return axis_angle_pose(forward_kinematics(self._now().q)).tolist()

    def getRobotMode(self) -> int:
        return 7  # RUNNING

    def getSafetyMode(self) -> int:
        return 1  # NORMAL

    def disconnect(self) -> None:
        pass

    def modules(self) -> tuple[Any, Any, Any]:
        """``(rtde_control, rtde_receive, rtde_io)`` stand-ins whose interfaces are this arm."""
        return (_Module("RTDEControlInterface", self), _Module("RTDEReceiveInterface", self),
                _Module("RTDEIOInterface", self))  # fmt: skip


class _Module:
    def __init__(self, interface: str, arm: ShadowArm) -> None:
        setattr(self, interface, lambda host: arm)


class DryRunRobot:
    """The real cell's robot in a dry run: see the module docstring. ``host`` None: no real
    arm at all (the shadow starts at the workcell's home pose).

    ``log`` gets one line per event: the real arm's state on connect and every ur_rtde call
    that would be sent (``"would send: moveJ(...)"``). ``receive_module`` injects ur_rtde's
    ``rtde_receive`` (default: imported on connect); ``probe`` (default: a pure-Python RTDE
    read with ``timeout``) must return the real arm's joints or raise ConnectionError, and runs
    first, because ur_rtde's constructor waits for the robot without a timeout.
    """

    def __init__(
        self,
        host: str | None,
        workcell: Workcell,
        log: Callable[[str], None] = print,
        timeout: float = 3.0,
        clock: Callable[[], float] = _time.monotonic,
        receive_module: Any = None,
        probe: Callable[[str, float], np.ndarray] | None = None,
    ) -> None:
        if host is not None and (not isinstance(host, str) or not host.strip()):
            raise ValueError(f"DryRunRobot.host must name the robot or be None, got {host!r}")
        if not timeout > 0 or not math.isfinite(timeout):
            raise ValueError(f"DryRunRobot.timeout must be positive and finite, got {timeout}")
        self.host = None if host is None else host.strip()
        self.workcell, self.timeout = workcell, float(timeout)
        self.calls: list[RTDECall] = []  # every call that would have been sent, in order
        self._log, self._clock = log, clock
        self._receive_module = receive_module
        self._probe = probe or _probe_joints
        self._receive: Any = None
        self._inner: URRTDERobot | None = None
        self.shadow: ShadowArm | None = None

    @property
    def is_connected(self) -> bool:
        return self._inner is not None

    def connect(self) -> None:
        """Read the real arm (receive only) and start the shadow there (idempotent)."""
        if self._inner is not None:
            return
        start = None
        if self.host is not None:
            start = self._connect_receive()
        self.shadow = ShadowArm(self.workcell, q=start, clock=self._clock)
        config = self.workcell.robot
        inner = URRTDERobot(
            self.host or "dry-run",
            self.workcell,
            speed=config.speed,
            acceleration=config.acceleration,
            deceleration=config.stop_deceleration,
            clock=self._clock,
            modules=self.shadow.modules(),
            on_call=self._would_send,
        )
        inner.connect()
        self._inner = inner
        where = "the real arm's joints" if start is not None else "the workcell's home pose"
        self._log(f"dry run: commands go to a simulated shadow arm starting at {where}; "
                  "nothing is sent to the robot")  # fmt: skip

    def _connect_receive(self) -> np.ndarray:
        host = self.host
        assert host is not None
        self._probe(host, self.timeout)  # fails fast: ur_rtde's constructor would wait forever
        module = self._receive_module
        if module is None:
            try:
                import rtde_receive as module
            except ImportError as error:
                raise ImportError(
                    "the dry run reads the robot with ur_rtde (rtde_receive): pip install ur-rtde"
                ) from error
        self._receive = module.RTDEReceiveInterface(host, -1.0, list(DRY_RUN_VARIABLES))
        q = np.asarray(self._receive.getActualQ(), dtype=np.float64)
        robot_mode, safety_mode = (
            int(self._receive.getRobotMode()),
            int(self._receive.getSafetyMode()),
        )
        self._log(
            f"dry run: connected to ur://{host} (receive only): joints "
            f"[{', '.join(f'{v:.5f}' for v in q)}] rad "
            f"([{', '.join(f'{math.degrees(v):.2f}' for v in q)}] deg), robot mode "
            f"{mode_name(ROBOT_MODES, robot_mode)}, safety mode {mode_name(SAFETY_MODES, safety_mode)}"
        )
        return q

    def observe(self) -> RobotObservation:
        """The shadow arm's state (not the real arm's), events as the real adapter reports;
        :class:`~forehand.hrc.arm.robot.RobotConnectionLost` once the real controller's stream
        ended (a dry run against a controller that went away is no dry run of that cell)."""
        inner = self._require("observe")
        connected = getattr(self._receive, "isConnected", None)
        if connected is not None and not connected():
            raise RobotConnectionLost(f"ur://{self.host}: lost the robot controller (its RTDE "
                                      "connection closed; dry run: only the shadow arm moved)")  # fmt: skip
        return inner.observe()

    def send(self, command: Command) -> None:
        """Run ``command`` on the shadow, logging each ur_rtde call it would make."""
        self._require(f"send {type(command).__name__}").send(command)

    def disconnect(self) -> None:
        inner = self._require("disconnect")
        try:
            inner.disconnect()
        finally:
            self._inner = None
            if self._receive is not None:
                self._receive.disconnect()
                self._receive = None

    def real_joints(self) -> np.ndarray:
        """(6,) the real arm's joints now (rad), read through the receive interface."""
        if self._receive is None:
            raise NotConnectedError("DryRunRobot: no real arm (no host, or not connected)")
        return np.asarray(self._receive.getActualQ(), dtype=np.float64)

    def _would_send(self, call: RTDECall) -> None:
        self.calls.append(call)
        self._log(f"would send: {call.text()}")

    def _require(self, what: str) -> URRTDERobot:
        if self._inner is None:
            raise NotConnectedError(f"DryRunRobot: cannot {what}: not connected")
        return self._inner


def _probe_joints(host: str, timeout: float) -> np.ndarray:
    _, values = read_outputs(host, ["actual_q"], port=RTDE_PORT, timeout=timeout)
    return np.asarray(values["actual_q"], dtype=np.float64)


def make_dry_run_robot(
    host: str | None,
    workcell: Workcell,
    log: Callable[[str], None] = print,
    timeout: float = 3.0,
    clock: Callable[[], float] = _time.monotonic,
) -> DryRunRobot:
    """The robot for ``forehand run --robot ur://HOST --dry-run`` (``host`` as in ur://HOST),
    or with ``host`` None a dry run with no robot at all (the shadow from the home pose);
    ``clock``: the loop's clock, which its observations and events are stamped on."""
    return DryRunRobot(host, workcell, log=log, timeout=timeout, clock=clock)
