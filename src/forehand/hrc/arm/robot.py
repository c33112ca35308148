"""One robot interface for the simulated and the real UR10e: connect, observe, send, disconnect.

Commands are small frozen dataclasses. Motion commands (:class:`MoveJ`, :class:`Dwell`) are
queued and run one after the other; :class:`Pause`, :class:`Resume` and :class:`Stop` act at
once. :class:`SimulatedUR10e` is kinematic and exact in simulation time: a ``MoveJ`` becomes a
:func:`~forehand.hrc.arm.motion.movej` trajectory that :meth:`SimulatedUR10e.step` follows, and the
instants at which commands start and finish are exact even inside a step.

A pause is modelled as an *immediate* hold (the arm freezes where it is). A real UR decelerates
over a short stop distance (``stopJ`` with its deceleration); the supervisor's safety distance
must cover it. ``Resume`` re-plans a ``movej`` from the frozen pose to the interrupted target (a
restart from rest), and a paused ``Dwell`` continues with the time it had left.

:class:`URRTDERobot` maps the same commands onto ``ur_rtde`` (imported lazily; untested here).
"""

from __future__ import annotations

import time as _time
from collections import deque
from dataclasses import dataclass, field
from typing import Protocol

import numpy as np

from forehand.hrc.arm.motion import JointTrajectory, movej
from forehand.hrc.arm.ur10e import base_transform, forward_kinematics, within_limits
from forehand.hrc.cell.workcell import Workcell

_EPS = 1e-12


class NotConnectedError(ConnectionError):
    """A command, observation or step on a robot that is not connected."""


# -- commands ----------------------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class MoveJ:
    """Joint move to ``q`` (rad); speed (rad/s) and acceleration (rad/s^2) default to the
    robot's configuration."""

    q: np.ndarray
    speed: float | None = None
    acceleration: float | None = None

    def __post_init__(self) -> None:
        q = np.asarray(self.q, dtype=np.float64)
        if q.shape != (6,) or not np.all(np.isfinite(q)):
            raise ValueError(f"MoveJ.q must be 6 finite joint angles, got {self.q!r}")
        if not within_limits(q):
            raise ValueError(f"MoveJ.q is outside the UR10e's joint limits: {q}")
        for name in ("speed", "acceleration"):
            value = getattr(self, name)
            if value is not None and not value > 0:
                raise ValueError(f"MoveJ.{name} must be positive, got {value}")
        object.__setattr__(self, "q", q)


@dataclass(frozen=True)
class Dwell:
    """Stand still for ``seconds`` (a service at a workpiece)."""

    seconds: float

    def __post_init__(self) -> None:
        if not self.seconds >= 0:
            raise ValueError(f"Dwell.seconds must be non-negative, got {self.seconds}")


@dataclass(frozen=True)
class Pause:
    """Protective hold: freeze now; queued and interrupted commands wait for :class:`Resume`."""


@dataclass(frozen=True)
class Resume:
    """Continue after a :class:`Pause` (the interrupted command, then the queue)."""


@dataclass(frozen=True)
class Stop:
    """Abandon the current command and the queue; the robot stands still, not paused."""


Command = MoveJ | Dwell | Pause | Resume | Stop


@dataclass(frozen=True)
class RobotObservation:
    """What the robot reports: simulation (or wall) time, joints, flange position (world)."""

    time: float
    q: np.ndarray  # (6,) rad
    tcp_position: np.ndarray  # (3,) world metres (the flange)
    busy: bool  # executing or holding a command (also while paused mid-command)
    paused: bool
    current: str  # "movej", "dwell" or "idle"


@dataclass(frozen=True)
class RobotEvent:
    """A command started or finished at ``time`` (exact, also between steps)."""

    time: float
    kind: str  # "start" or "finish"
    command: MoveJ | Dwell


class Robot(Protocol):
    """The interface the loop drives; the simulated robot also has ``step(dt)``."""

    def connect(self) -> None: ...

    def observe(self) -> RobotObservation: ...

    def send(self, command: Command) -> None: ...

    def disconnect(self) -> None: ...


# -- the simulated UR10e -----------------------------------------------------------------------


@dataclass
class _Active:
    command: MoveJ | Dwell
    duration: float
    trajectory: JointTrajectory | None = None  # for a MoveJ
    elapsed: float = 0.0

    def position(self, q: np.ndarray) -> np.ndarray:
        if self.trajectory is None:
            return q
        if self.elapsed >= self.duration:
            return self.trajectory.q1.copy()
        return self.trajectory.position(self.elapsed)


@dataclass
class SimulatedUR10e:
    """A kinematic UR10e in simulation time, starting at the workcell's home pose (or ``q``)."""

    workcell: Workcell
    q: np.ndarray | None = None
    time: float = 0.0
    events: list[RobotEvent] = field(default_factory=list)

    def __post_init__(self) -> None:
        robot = self.workcell.robot
        start = robot.home_joints if self.q is None else self.q
        self.q = np.array(start, dtype=np.float64).reshape(6)
        self._base = base_transform(robot)
        self._queue: deque[MoveJ | Dwell] = deque()
        self._active: _Active | None = None
        self._paused = False
        self._connected = False

    @property
    def is_connected(self) -> bool:
        return self._connected

    @property
    def paused(self) -> bool:
        return self._paused

    @property
    def busy(self) -> bool:
        return self._active is not None or bool(self._queue)

    def connect(self) -> None:
        """Connect (idempotent)."""
        self._connected = True

    def disconnect(self) -> None:
        """Disconnect; the queue is dropped and the arm stays where it is."""
        self._check("disconnect")
        self._queue.clear()
        self._active = None
        self._paused = False
        self._connected = False

    def observe(self) -> RobotObservation:
        self._check("observe")
        current = "idle" if self._active is None else type(self._active.command).__name__.lower()
        return RobotObservation(
            time=self.time,
            q=self.q.copy(),
            tcp_position=forward_kinematics(self.q, self._base)[:3, 3].copy(),
            busy=self.busy,
            paused=self._paused,
            current=current,
        )

    def send(self, command: Command) -> None:
        """Queue a ``MoveJ`` / ``Dwell``; apply ``Pause`` / ``Resume`` / ``Stop`` at once."""
        self._check(f"send {type(command).__name__}")
        if isinstance(command, (MoveJ, Dwell)):
            self._queue.append(command)
        elif isinstance(command, Pause):
            self._paused = True
        elif isinstance(command, Resume):
            if self._paused and self._active is not None and self._active.trajectory is not None:
                self._active = self._start(self._active.command)  # re-plan from the frozen q
            self._paused = False
        elif isinstance(command, Stop):
            self._queue.clear()
            self._active = None
            self._paused = False
        else:
            raise TypeError(f"unknown robot command {command!r}")

    def step(self, dt: float, until_idle: bool = False) -> float:
        """Advance ``dt`` seconds; returns the seconds advanced. With ``until_idle`` it stops at
        the exact instant the last queued command finishes (if that happens within ``dt``), so
        the caller can send the next one without losing time."""
        self._check("step")
        if not dt >= 0:
            raise ValueError(f"dt must be non-negative, got {dt}")
        start, dt = self.time, float(dt)
        left = dt
        while not self._paused:
            if self._active is None:
                if not self._queue:
                    break
                self._active = self._start(self._queue.popleft())
                self.events.append(RobotEvent(start + dt - left, "start", self._active.command))
            active = self._active
            use = min(active.duration - active.elapsed, left)
            active.elapsed += use
            left -= use
            self.q = active.position(self.q)
            if active.elapsed >= active.duration - _EPS:
                self._active = None
                self.events.append(RobotEvent(start + dt - left, "finish", active.command))
                if until_idle and not self._queue:
                    self.time = start + (dt - left)
                    return dt - left
            elif left <= 0:
                break
        self.time = start + dt
        return dt

    def _start(self, command: MoveJ | Dwell) -> _Active:
        if isinstance(command, Dwell):
            return _Active(command, float(command.seconds))
        robot = self.workcell.robot
        speed = robot.speed if command.speed is None else command.speed
        acceleration = robot.acceleration if command.acceleration is None else command.acceleration
        trajectory = movej(self.q, command.q, speed, acceleration)
        return _Active(command, trajectory.duration, trajectory)

    def _check(self, what: str) -> None:
        if not self._connected:
            raise NotConnectedError(f"SimulatedUR10e: cannot {what}: not connected (connect first)")


# -- the real UR10e through ur_rtde ------------------------------------------------------------


def _import_rtde():
    try:
        import rtde_control
        import rtde_receive
    except ImportError as error:
        raise ImportError(
            "URRTDERobot needs the ur_rtde Python package (modules rtde_control, rtde_receive): "
            "pip install ur-rtde"
        ) from error
    return rtde_control, rtde_receive


class URRTDERobot:
    """A real UR through ``ur_rtde``: ``MoveJ`` -> ``moveJ(q, speed, accel, asynchronous=True)``,
    ``Pause`` / ``Stop`` -> ``stopJ``, observations from ``getActualQ`` / ``getActualTCPPose``.

    Commands are queued as in the simulation; :meth:`step` (call it every control period)
    starts the next one once the arm is steady. Wall-clock time. Untested without a robot.
    """

    def __init__(
        self,
        host: str,
        speed: float = 1.05,
        acceleration: float = 1.4,
        deceleration: float = 2.0,
    ) -> None:
        self.host, self.speed, self.acceleration = host, speed, acceleration
        self.deceleration = deceleration
        self._control = self._receive = None
        self._queue: deque[MoveJ | Dwell] = deque()
        self._active: MoveJ | Dwell | None = None
        self._dwell_left = 0.0
        self._paused = False
        self._last_step = 0.0

    def connect(self) -> None:
        rtde_control, rtde_receive = _import_rtde()
        self._control = rtde_control.RTDEControlInterface(self.host)
        self._receive = rtde_receive.RTDEReceiveInterface(self.host)
        self._last_step = _time.monotonic()

    def disconnect(self) -> None:
        self._check("disconnect")
        self._control.stopJ(self.deceleration)
        self._control.stopScript()
        self._control.disconnect()
        self._receive.disconnect()
        self._control = self._receive = None

    def observe(self) -> RobotObservation:
        self._check("observe")
        pose = np.asarray(self._receive.getActualTCPPose(), dtype=np.float64)
        current = "idle" if self._active is None else type(self._active).__name__.lower()
        return RobotObservation(
            time=_time.monotonic(),
            q=np.asarray(self._receive.getActualQ(), dtype=np.float64),
            tcp_position=pose[:3],  # in the robot's base frame
            busy=self._active is not None or bool(self._queue),
            paused=self._paused,
            current=current,
        )

    def send(self, command: Command) -> None:
        self._check(f"send {type(command).__name__}")
        if isinstance(command, (MoveJ, Dwell)):
            self._queue.append(command)
        elif isinstance(command, Pause):
            self._paused = True
            self._control.stopJ(self.deceleration)
        elif isinstance(command, Resume):
            self._paused = False
            if isinstance(self._active, MoveJ):
                self._move(self._active)
        elif isinstance(command, Stop):
            self._queue.clear()
            self._active = None
            self._paused = False
            self._control.stopJ(self.deceleration)
        else:
            raise TypeError(f"unknown robot command {command!r}")

    def step(self, dt: float | None = None) -> float:
        """Start the next queued command when the current one is done; returns seconds since
        the previous call."""
        self._check("step")
        now = _time.monotonic()
        elapsed, self._last_step = now - self._last_step, now
        if self._paused:
            return elapsed
        if isinstance(self._active, Dwell):
            self._dwell_left -= elapsed
            if self._dwell_left <= 0:
                self._active = None
        elif isinstance(self._active, MoveJ) and self._control.isSteady():
            self._active = None
        if self._active is None and self._queue:
            self._active = self._queue.popleft()
            if isinstance(self._active, MoveJ):
                self._move(self._active)
            else:
                self._dwell_left = self._active.seconds
        return elapsed

    def _move(self, command: MoveJ) -> None:
        speed = self.speed if command.speed is None else command.speed
        acceleration = self.acceleration if command.acceleration is None else command.acceleration
        self._control.moveJ(list(map(float, command.q)), speed, acceleration, True)

    def _check(self, what: str) -> None:
        if self._control is None:
            raise NotConnectedError(f"URRTDERobot({self.host}): cannot {what}: not connected")


def make_robot(kind: str, workcell: Workcell | None = None, host: str = "") -> Robot:
    """``"sim"`` -> :class:`SimulatedUR10e` (needs ``workcell``), ``"ur"`` -> :class:`URRTDERobot`."""
    if kind == "sim":
        if workcell is None:
            raise ValueError("make_robot('sim') needs a workcell")
        return SimulatedUR10e(workcell)
    if kind == "ur":
        if not host:
            raise ValueError("make_robot('ur') needs the robot's host (IP address)")
        return URRTDERobot(host)
    raise ValueError(f"unknown robot kind {kind!r}: expected 'sim' or 'ur'")
