"""One robot interface for the simulated and the real UR10e: connect, observe, send, disconnect.

Commands are small frozen dataclasses. Motion commands (:class:`MoveJ`, :class:`Dwell`) are
queued and run one after the other; :class:`Pause`, :class:`Resume` and :class:`Stop` act at
once. :meth:`Robot.observe` reports the arm's state and the start / finish events since the
previous call, each exactly once, so a loop that calls only ``observe`` and ``send`` drives
either robot.

Stopping. A Pause or a Stop during a ``MoveJ`` does not freeze the arm: as a real UR's
``stopJ(a)`` does, the arm keeps to the same joint path while its path speed ramps down, the
leading joint decelerating at ``stop_deceleration`` (see :mod:`forehand.hrc.arm.stopping`);
``stopping`` is true until it is at rest. After a Pause the interrupted command waits; Resume
re-plans a ``movej`` from the rest pose to the interrupted target (a Resume that arrives while
the arm is still decelerating takes effect once it is at rest, from velocity 0: the simplest
behaviour that never asks a real controller to blend a stop into a move). A paused ``Dwell``
continues with the time it had left. A Stop drops the queue at once and the current command
once the arm is at rest (it never reports a finish); the robot is then idle, not paused.

:class:`SimulatedUR10e` is kinematic and exact in simulation time: a ``MoveJ`` becomes a
:func:`~forehand.hrc.arm.motion.movej` trajectory, phases are kept in absolute times, and
:meth:`SimulatedUR10e.advance_to` lands exactly on the time asked for, with event times exact
even between calls. :class:`URRTDERobot` maps the same commands onto ``ur_rtde`` (imported
lazily) on the monotonic clock; its tests drive it against a kinematic fake of ``ur_rtde``.
"""

from __future__ import annotations

import math
import time as _time
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np

from forehand.hrc.arm.motion import JointTrajectory, movej
from forehand.hrc.arm.rtde_calls import (
    RTDECall,
    move_joints,
    set_speed_slider,
    stop_joints,
    stop_script,
)
from forehand.hrc.arm.stopping import stopping_time_and_angle
from forehand.hrc.arm.ur10e import (
    base_transform,
    forward_kinematics,
    rotation_matrix,
    within_limits,
)
from forehand.hrc.cell.workcell import RobotConfig, Workcell

__all__ = [
    "Command",
    "Dwell",
    "MoveJ",
    "NotConnectedError",
    "Pause",
    "Resume",
    "Robot",
    "RobotConnectionLost",
    "RobotEvent",
    "RobotObservation",
    "SetSpeed",
    "SimulatedUR10e",
    "Stop",
    "URRTDERobot",
    "make_robot",
    "pose_from_axis_angle",
    "stopping_time_and_angle",
]


class NotConnectedError(ConnectionError):
    """A command, observation or step on a robot that is not connected."""


class RobotConnectionLost(ConnectionError):
    """A connected robot's controller stopped answering (its RTDE stream ended or went silent)."""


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
        if not self.seconds >= 0 or not math.isfinite(self.seconds):
            raise ValueError(f"Dwell.seconds must be non-negative and finite, got {self.seconds}")


@dataclass(frozen=True)
class Pause:
    """Protective hold: decelerate to rest now; queued and interrupted commands wait for
    :class:`Resume`."""


@dataclass(frozen=True)
class Resume:
    """Continue after a :class:`Pause` (the interrupted command, then the queue)."""


@dataclass(frozen=True)
class Stop:
    """Abandon the queue now and the current command once at rest; then idle, not paused."""


@dataclass(frozen=True)
class SetSpeed:
    """The speed slider: every move from now on (the current one included) runs at
    ``fraction`` of its planned speed, its path unchanged (the trajectory's time is stretched);
    dwells are not affected. Speed and separation monitoring slows the arm with it."""

    fraction: float

    def __post_init__(self) -> None:
        if isinstance(self.fraction, bool) or not 0.0 < float(self.fraction) <= 1.0:
            raise ValueError(f"SetSpeed.fraction must be in (0, 1], got {self.fraction!r}")
        object.__setattr__(self, "fraction", float(self.fraction))


Command = MoveJ | Dwell | Pause | Resume | Stop | SetSpeed


@dataclass(frozen=True)
class RobotEvent:
    """A command started or finished at ``time`` (the robot's clock; exact in simulation)."""

    time: float
    kind: str  # "start" or "finish"
    command: MoveJ | Dwell


@dataclass(frozen=True)
class RobotObservation:
    """What the robot reports at one instant of its clock."""

    time: float  # simulation seconds (sim) or time.monotonic() (real)
    q: np.ndarray  # (6,) joint angles, rad
    qd: np.ndarray  # (6,) joint velocities, rad/s (0 at rest)
    tcp_pose: np.ndarray  # (4, 4) flange pose in the world (table) frame
    paused: bool  # held by a Pause (also while still decelerating)
    stopping: bool  # decelerating after a Pause or Stop, not yet at rest
    busy: bool  # executing or holding a command
    current: str  # "movej", "dwell" or "idle"
    events: tuple[RobotEvent, ...]  # since the previous observe(), in order, each once
    speed_fraction: float = 1.0  # the speed slider (SetSpeed)

    @property
    def tcp_position(self) -> np.ndarray:
        """(3,) flange position in the world frame, metres."""
        return self.tcp_pose[:3, 3]


class Robot(Protocol):
    """The interface the loop drives."""

    def connect(self) -> None: ...

    def observe(self) -> RobotObservation: ...

    def send(self, command: Command) -> None: ...

    def disconnect(self) -> None: ...


def _current(command: MoveJ | Dwell | None) -> str:
    return "idle" if command is None else type(command).__name__.lower()


# -- the simulated UR10e -----------------------------------------------------------------------

_RUN, _BRAKE, _HOLD = "run", "brake", "hold"


@dataclass
class _Active:
    """The command being executed and its current phase, in absolute simulation time.

    ``run``: following its trajectory (MoveJ) or standing (Dwell) until ``since + duration``;
    ``brake``: decelerating along the trajectory's path, ``s(u) = s0 + v0 u - rate u^2 / 2``
    (``s`` the normalised path coordinate, ``u`` seconds since ``since``), at rest after
    ``duration``; ``hold``: at rest, interrupted by a Pause (``left``: a Dwell's remaining time).
    """

    command: MoveJ | Dwell
    phase: str
    since: float
    duration: float
    trajectory: JointTrajectory | None = None
    s0: float = 0.0
    v0: float = 0.0
    rate: float = 0.0
    left: float = 0.0
    dropping: bool = False  # a Stop: abandon the command once at rest
    # A running MoveJ under the speed slider: at ``since`` it was ``tau0`` seconds into its
    # trajectory, whose time runs ``scale`` times as fast as the clock from then on.
    tau0: float = 0.0
    scale: float = 1.0

    def trajectory_time(self, t: float) -> float:
        return self.tau0 + self.scale * (t - self.since)

    @property
    def end(self) -> float:
        return self.since + self.duration


def _path_state(trajectory: JointTrajectory, u: float) -> tuple[float, float]:
    """Normalised path coordinate and its rate at ``u`` seconds into ``trajectory``, read off
    the joint that moves furthest (the best-conditioned one)."""
    delta = trajectory.q1 - trajectory.q0
    k = int(np.argmax(np.abs(delta)))
    s = (float(trajectory.position(u)[k]) - trajectory.q0[k]) / delta[k]
    ds = float(trajectory.velocity(u)[k]) / delta[k]
    return min(max(s, 0.0), 1.0), max(ds, 0.0)


class SimulatedUR10e:
    """A kinematic UR10e in simulation time, starting at the workcell's home pose (or ``q``).

    ``stop_deceleration`` (rad/s^2 of the leading joint) defaults to the workcell's
    ``robot.stop_deceleration``. :attr:`events` keeps the whole history of events (for tests
    and logs); a loop reads them from :meth:`observe`, which reports each exactly once.
    """

    def __init__(
        self,
        workcell: Workcell,
        q: np.ndarray | None = None,
        stop_deceleration: float | None = None,
    ) -> None:
        robot = workcell.robot
        deceleration = robot.stop_deceleration if stop_deceleration is None else stop_deceleration
        if not deceleration > 0 or not math.isfinite(deceleration):
            raise ValueError(
                f"SimulatedUR10e.stop_deceleration must be positive and finite, got {deceleration}"
            )
        start = np.array(robot.home_joints if q is None else q, dtype=np.float64)
        if start.shape != (6,) or not np.all(np.isfinite(start)):
            raise ValueError(f"SimulatedUR10e.q must be 6 finite joint angles, got {q!r}")
        self.workcell = workcell
        self.stop_deceleration = float(deceleration)
        self.events: list[RobotEvent] = []
        self._q = start
        self._qd = np.zeros(6)
        self._time = 0.0
        self._base = base_transform(robot)
        self._queue: deque[MoveJ | Dwell] = deque()
        self._active: _Active | None = None
        self._paused = False
        self._connected = False
        self._unreported: list[RobotEvent] = []
        self._scale = 1.0  # the speed slider

    # -- state -----------------------------------------------------------------------------

    @property
    def q(self) -> np.ndarray:
        """(6,) joint angles now (a copy)."""
        return self._q.copy()

    @property
    def qd(self) -> np.ndarray:
        """(6,) joint velocities now (a copy)."""
        return self._qd.copy()

    @property
    def time(self) -> float:
        """Simulation seconds; moved only by :meth:`advance_to` and :meth:`step`."""
        return self._time

    @property
    def is_connected(self) -> bool:
        return self._connected

    @property
    def paused(self) -> bool:
        return self._paused

    @property
    def stopping(self) -> bool:
        return self._active is not None and self._active.phase == _BRAKE

    @property
    def busy(self) -> bool:
        return self._active is not None or bool(self._queue)

    # -- the Robot interface ---------------------------------------------------------------

    def connect(self) -> None:
        """Connect (idempotent)."""
        self._connected = True

    def disconnect(self) -> None:
        """Disconnect; the queue is dropped and the arm comes to rest where it is."""
        self._check("disconnect")
        self._queue.clear()
        self._active = None
        self._paused = False
        self._qd = np.zeros(6)
        self._connected = False

    def observe(self) -> RobotObservation:
        self._check("observe")
        events, self._unreported = tuple(self._unreported), []
        return RobotObservation(
            time=self._time,
            q=self._q.copy(),
            qd=self._qd.copy(),
            tcp_pose=forward_kinematics(self._q, self._base),
            paused=self._paused,
            stopping=self.stopping,
            busy=self.busy,
            current=_current(None if self._active is None else self._active.command),
            events=events,
            speed_fraction=self._scale,
        )

    def send(self, command: Command) -> None:
        """Queue a ``MoveJ`` / ``Dwell``; apply ``Pause`` / ``Resume`` / ``Stop`` at once (at
        :attr:`time`). A queued command starts at the next advance, from the current time."""
        self._check(f"send {type(command).__name__}")
        active = self._active
        if isinstance(command, MoveJ | Dwell):
            self._queue.append(command)
        elif isinstance(command, Pause):
            self._paused = True
            if active is not None and active.phase == _RUN:
                self._interrupt(active)
        elif isinstance(command, Resume):
            if self._paused:
                self._paused = False
                if active is not None and active.phase == _HOLD:
                    self._continue(active)
                # A brake in progress runs to rest first; _at_rest then re-plans.
        elif isinstance(command, SetSpeed):
            if active is not None and active.phase == _RUN and active.trajectory is not None:
                tau = min(active.trajectory_time(self._time), active.trajectory.duration)
                active.since, active.tau0, active.scale = self._time, tau, command.fraction
                active.duration = (active.trajectory.duration - tau) / command.fraction
            self._scale = command.fraction
        elif isinstance(command, Stop):
            self._queue.clear()
            self._paused = False
            if active is not None:
                if active.phase == _RUN:
                    self._interrupt(active)
                if active.phase == _BRAKE:
                    active.dropping = True
                else:  # at rest already (a Dwell, a hold, or a move caught at zero speed)
                    self._active = None
        else:
            raise TypeError(f"unknown robot command {command!r}")

    # -- simulation time -------------------------------------------------------------------

    def advance_to(self, t: float, until_idle: bool = False) -> float:
        """Advance the simulation to exactly ``t`` (seconds, not before :attr:`time`) and
        return the new time. With ``until_idle`` it stops earlier, at the exact instant the
        robot runs out of work (the last queued command finished, or the arm came to rest
        after a Stop), so the caller can send the next command without losing time."""
        self._check("advance")
        t = float(t)
        if not t >= self._time or not math.isfinite(t):
            raise ValueError(f"cannot advance from {self._time} back or on to {t}")
        while True:
            active = self._active
            if active is None:
                if self._paused or not self._queue:
                    break
                self._begin(self._queue.popleft())
                continue
            if active.phase == _HOLD or active.end > t:
                break
            self._move_to(active.end)  # a phase ends at or before t: handle it there
            if active.phase == _RUN:
                self._active = None
                self._record("finish", active.command)
            else:
                self._at_rest(active)
            if until_idle and not self.busy:
                return self._time
        self._move_to(t)
        return self._time

    def step(self, dt: float, until_idle: bool = False) -> float:
        """Advance ``dt`` seconds (see :meth:`advance_to`); returns the seconds advanced."""
        if not dt >= 0:
            raise ValueError(f"dt must be non-negative, got {dt}")
        start = self._time
        return self.advance_to(start + float(dt), until_idle) - start

    # -- phases ----------------------------------------------------------------------------

    def _begin(self, command: MoveJ | Dwell) -> None:
        if isinstance(command, Dwell):
            self._active = _Active(command, _RUN, self._time, float(command.seconds))
        else:
            trajectory = self._plan(command)
            self._active = _Active(command, _RUN, self._time, trajectory.duration / self._scale,
                                   trajectory, scale=self._scale)  # fmt: skip
        self._record("start", command)

    def _plan(self, command: MoveJ) -> JointTrajectory:
        robot = self.workcell.robot
        speed = robot.speed if command.speed is None else command.speed
        acceleration = robot.acceleration if command.acceleration is None else command.acceleration
        return movej(self._q, command.q, speed, acceleration)

    def _interrupt(self, active: _Active) -> None:
        """A running command meets a Pause or Stop now: a Dwell holds with its time left; a
        MoveJ brakes along its path (or holds at once if it is not moving)."""
        now = self._time
        if active.trajectory is None:
            active.phase, active.left, active.since = _HOLD, active.end - now, now
            active.duration = math.inf
            return
        trajectory = active.trajectory
        reach = float(np.max(np.abs(trajectory.q1 - trajectory.q0)))
        if reach > 0:
            s0, v0 = _path_state(trajectory, active.trajectory_time(now))
            v0 *= active.scale  # path speed on the clock, under the slider
        else:
            s0, v0 = 1.0, 0.0
        if not v0 > 0 or not s0 < 1.0:
            active.phase, active.since, active.duration = _HOLD, now, math.inf
            self._qd = np.zeros(6)
            return
        # Never brake more gently than the move itself would: a stop must not overshoot the
        # target (it would leave the planned path, possibly past a joint limit).
        rate = max(self.stop_deceleration / reach, v0 * v0 / (2.0 * (1.0 - s0)))
        active.phase, active.since, active.duration = _BRAKE, now, v0 / rate
        active.s0, active.v0, active.rate = s0, v0, rate

    def _at_rest(self, active: _Active) -> None:
        """A brake has ended: drop the command (Stop), hold it (Pause) or re-plan (Resume
        arrived while decelerating)."""
        self._qd = np.zeros(6)
        if active.dropping:
            self._active = None
        elif self._paused:
            active.phase, active.since, active.duration = _HOLD, self._time, math.inf
        else:
            self._continue(active)

    def _continue(self, active: _Active) -> None:
        """Resume a held command from now: a Dwell with its time left, a MoveJ re-planned from
        the rest pose to its target."""
        active.phase, active.since = _RUN, self._time
        if active.trajectory is None:
            active.duration = active.left
        else:
            active.trajectory = self._plan(active.command)
            active.tau0, active.scale = 0.0, self._scale
            active.duration = active.trajectory.duration / self._scale

    def _move_to(self, t: float) -> None:
        """Set the clock to ``t`` and the joints to the active phase's state there."""
        self._time = t
        active = self._active
        if active is None or active.trajectory is None or active.phase == _HOLD:
            self._qd = np.zeros(6)
            return
        trajectory = active.trajectory
        delta = trajectory.q1 - trajectory.q0
        if active.phase == _RUN:
            if t >= active.end:  # exactly the target, not q0 + delta * (1 - ulp)
                self._q, self._qd = trajectory.q1.copy(), np.zeros(6)
            else:
                u = active.trajectory_time(t)
                self._q = trajectory.position(u)
                self._qd = active.scale * trajectory.velocity(u)
            return
        u = min(t - active.since, active.duration)
        s = min(active.s0 + active.v0 * u - 0.5 * active.rate * u * u, 1.0)
        self._q = trajectory.q1.copy() if s >= 1.0 else trajectory.q0 + delta * s
        self._qd = delta * max(active.v0 - active.rate * u, 0.0)

    def _record(self, kind: str, command: MoveJ | Dwell) -> None:
        event = RobotEvent(self._time, kind, command)
        self.events.append(event)
        self._unreported.append(event)

    def _check(self, what: str) -> None:
        if not self._connected:
            raise NotConnectedError(f"SimulatedUR10e: cannot {what}: not connected (connect first)")


# -- the real UR10e through ur_rtde ------------------------------------------------------------


def _import_rtde() -> tuple[Any, Any, Any]:
    try:
        import rtde_control
        import rtde_io
        import rtde_receive
    except ImportError as error:
        raise ImportError(
            "URRTDERobot needs the ur_rtde Python package (modules rtde_control, rtde_receive, "
            "rtde_io): pip install ur-rtde"
        ) from error
    return rtde_control, rtde_receive, rtde_io


def _probe_rtde(host: str, timeout: float) -> None:
    """Raise :class:`~forehand.hrc.arm.rtde_client.RobotNotAnswering` unless the robot's RTDE
    port answers a handshake and one data package within ``timeout`` s."""
    from forehand.hrc.arm.rtde_client import read_outputs

    read_outputs(host, ["robot_mode", "safety_mode"], timeout=timeout)


def pose_from_axis_angle(pose: np.ndarray) -> np.ndarray:
    """(4, 4) transform of a UR pose ``[x, y, z, rx, ry, rz]`` (metres, axis-angle rad)."""
    pose = np.asarray(pose, dtype=np.float64)
    if pose.shape != (6,) or not np.all(np.isfinite(pose)):
        raise ValueError(f"a UR pose is 6 finite numbers [x, y, z, rx, ry, rz], got {pose!r}")
    T = np.eye(4)
    T[:3, :3] = rotation_matrix(pose[3:])
    T[:3, 3] = pose[:3]
    return T


class URRTDERobot:
    """A real UR through ``ur_rtde``, with the simulated robot's queue and stopping semantics.

    ``MoveJ`` -> ``moveJ(q, speed, acceleration, asynchronous=True)``; it is done once
    ``isSteady()`` and the arm is within ``tolerance`` rad of the target on every joint (a
    steady arm away from the target has not started yet). ``Dwell`` runs on ``clock``.
    ``Pause`` -> ``stopJ(deceleration, asynchronous=True)`` (stopping until steady); ``Resume``
    -> ``moveJ`` to the interrupted target again, once at rest; ``Stop`` -> ``stopJ`` and the
    queue dropped. Every :meth:`observe` polls: it finishes the current command when done and
    starts the next, so a loop that observes every frame drives it. Observations are in the
    world frame of ``workcell`` (its robot's base pose times the RTDE TCP pose; the default
    :class:`RobotConfig` mounting without a workcell).

    ``SetSpeed`` -> the speed slider, ``RTDEIOInterface.setSpeedSlider(fraction)``.

    ``modules`` injects ``(rtde_control, rtde_receive[, rtde_io])`` (tests use a fake); by
    default they are imported on :meth:`connect`. Every call on the control and IO interfaces
    is an :class:`~forehand.hrc.arm.rtde_calls.RTDECall` (the one command -> call mapping, shared
    with the dry run), passed to ``on_call`` (if given) just before it is made.
    """

    def __init__(
        self,
        host: str,
        workcell: Workcell | None = None,
        speed: float = 1.05,
        acceleration: float = 1.4,
        deceleration: float = 4.0,
        tolerance: float = 1e-3,
        clock: Callable[[], float] = _time.monotonic,
        modules: tuple[Any, Any] | None = None,
        on_call: Callable[[RTDECall], None] | None = None,
        connect_timeout: float = 3.0,
        probe: Callable[[str, float], None] | None | str = "default",
        data_timeout: float = 1.0,
    ) -> None:
        if not isinstance(host, str) or not host.strip():
            raise ValueError(f"URRTDERobot.host must name the robot (an IP address), got {host!r}")
        for name, value in (
            ("speed", speed),
            ("acceleration", acceleration),
            ("deceleration", deceleration),
            ("tolerance", tolerance),
            ("data_timeout", data_timeout),
        ):
            if not value > 0 or not math.isfinite(value):
                raise ValueError(f"URRTDERobot.{name} must be positive and finite, got {value}")
        self.host = host.strip()
        self.connect_timeout = float(connect_timeout)  # s, for the robot's RTDE port to answer
        # s without a new data package (the controller's timestamp unchanged) after which the
        # controller counts as lost: a real one streams at 500 Hz
        self.data_timeout = float(data_timeout)
        # before connecting: a check that the robot answers (default: its RTDE port, unless
        # ``modules`` are injected); None: none
        if probe == "default":
            probe = _probe_rtde if modules is None else None
        self._probe = probe
        self.speed, self.acceleration = float(speed), float(acceleration)
        self.deceleration, self.tolerance = float(deceleration), float(tolerance)
        self._clock = clock
        self._modules = modules
        self._on_call = on_call
        self._base = base_transform(RobotConfig() if workcell is None else workcell.robot)
        self._control: Any = None
        self._receive: Any = None
        self._io: Any = None
        self._speed_fraction = 1.0
        self._lost = False
        self._reset()

    def _reset(self) -> None:
        self._queue: deque[MoveJ | Dwell] = deque()
        self._active: MoveJ | Dwell | None = None
        self._dwell_since = 0.0
        self._dwell_left = 0.0
        self._paused = False
        self._stopping = False  # a stopJ was sent and the arm was not yet seen steady
        self._dropping = False  # a Stop: abandon the active command once steady
        self._resend = False  # a Resume that waits for the stop to complete
        self._unreported: list[RobotEvent] = []
        self._stamp: tuple[float, float] | None = None  # (controller timestamp, when it changed)

    @property
    def is_connected(self) -> bool:
        return self._control is not None

    @property
    def lost(self) -> bool:
        """The controller stopped answering (:class:`RobotConnectionLost` was raised)."""
        return self._lost

    @property
    def robot_mode(self) -> int:
        """The controller's robot mode (7: running)."""
        self._check("read the robot mode")
        return int(self._receive.getRobotMode())

    @property
    def safety_mode(self) -> int:
        """The controller's safety mode (1: normal; 3: protective stop)."""
        self._check("read the safety mode")
        return int(self._receive.getSafetyMode())

    def connect(self) -> None:
        """Open the control and receive interfaces (idempotent)."""
        if self._control is not None:
            return
        modules = self._modules or _import_rtde()
        if self._probe is not None:
            # ur_rtde's constructors wait for ever (holding the interpreter lock) on a robot
            # that does not answer: ask its RTDE port first, under a timeout
            self._probe(self.host, self.connect_timeout)
        rtde_control, rtde_receive = modules[:2]
        control = rtde_control.RTDEControlInterface(self.host)
        self._receive = rtde_receive.RTDEReceiveInterface(self.host)
        self._io = modules[2].RTDEIOInterface(self.host) if len(modules) > 2 else None
        self._control = control
        self._lost = False
        self._reset()

    def disconnect(self) -> None:
        """Stop the arm (blocking until at rest), stop the control script and disconnect. After
        the controller was lost the stop is still tried (the control interface may still be
        up), but its failure is not raised: the loss was, and the interfaces are closed."""
        self._check("disconnect")
        try:
            try:
                self._call(stop_joints(self.deceleration, asynchronous=False))
                self._call(stop_script())
            except Exception:
                if not self._lost:
                    raise
        finally:
            for interface in (self._control, self._receive, self._io):
                if interface is None:
                    continue
                try:
                    interface.disconnect()
                except Exception:
                    if not self._lost:
                        raise
            self._control = self._receive = self._io = None
            self._reset()

    def observe(self) -> RobotObservation:
        self._check("observe")
        now = float(self._clock())
        self._check_stream(now)
        q = np.asarray(self._receive.getActualQ(), dtype=np.float64)
        qd = np.asarray(self._receive.getActualQd(), dtype=np.float64)
        pose = pose_from_axis_angle(np.asarray(self._receive.getActualTCPPose()))
        self._poll(now, q, bool(self._control.isSteady()))
        events, self._unreported = tuple(self._unreported), []
        return RobotObservation(
            time=now,
            q=q,
            qd=qd,
            tcp_pose=self._base @ pose,
            paused=self._paused,
            stopping=self._stopping,
            busy=self._active is not None or bool(self._queue),
            current=_current(self._active),
            events=events,
            speed_fraction=self._speed_fraction,
        )

    def send(self, command: Command) -> None:
        """Queue a ``MoveJ`` / ``Dwell`` (started at once when the robot is free); apply
        ``Pause`` / ``Resume`` / ``Stop`` at once."""
        self._check(f"send {type(command).__name__}")
        now = float(self._clock())
        active = self._active
        if isinstance(command, MoveJ | Dwell):
            self._queue.append(command)
            self._start_next(now)
        elif isinstance(command, Pause):
            if not self._paused and isinstance(active, Dwell):
                self._dwell_left -= now - self._dwell_since
            self._paused = True
            self._resend = False
            if isinstance(active, MoveJ) and not self._stopping:
                self._stop_arm()
        elif isinstance(command, Resume):
            if not self._paused:
                return
            self._paused = False
            if isinstance(active, MoveJ) and not self._dropping:
                if self._stopping:
                    self._resend = True  # the poll re-sends it once the arm is steady
                else:
                    self._move(active)
            elif isinstance(active, Dwell):
                self._dwell_since = now
            self._start_next(now)
        elif isinstance(command, SetSpeed):
            if self._io is None:
                raise RuntimeError(
                    f"URRTDERobot({self.host}): SetSpeed needs the rtde_io interface (the speed "
                    "slider); it was not given"
                )
            self._call(set_speed_slider(command.fraction))
            self._speed_fraction = command.fraction
        elif isinstance(command, Stop):
            self._queue.clear()
            self._paused = self._resend = False
            if isinstance(active, MoveJ):
                self._dropping = True
                if not self._stopping:
                    self._stop_arm()
            else:
                self._active = None
        else:
            raise TypeError(f"unknown robot command {command!r}")

    def _check_stream(self, now: float) -> None:
        """Raise :class:`RobotConnectionLost` once the controller's stream ended (ur_rtde's
        receive interface then keeps returning the last values, and ``isConnected()`` turns
        false) or brought no new package for ``data_timeout`` s (a hung controller or network).
        Interfaces without these calls (the dry run's shadow, test fakes) are not checked."""
        receive = self._receive
        connected = getattr(receive, "isConnected", None)
        problem = ""
        if connected is not None and not connected():
            problem = "its RTDE connection closed"
        timestamp = getattr(receive, "getTimestamp", None)
        if not problem and timestamp is not None:
            stamp = float(timestamp())
            if self._stamp is None or stamp != self._stamp[0]:
                self._stamp = (stamp, now)
            elif now - self._stamp[1] > self.data_timeout:
                problem = f"no data from it for {now - self._stamp[1]:.1f} s"
        if problem:
            self._lost = True
            doing = ", mid-move" if isinstance(self._active, MoveJ) else ""
            raise RobotConnectionLost(f"ur://{self.host}: lost the robot controller ({problem}"
                                      f"{doing})")  # fmt: skip

    def _poll(self, now: float, q: np.ndarray, steady: bool) -> None:
        """Finish what is done and start what is next, from one reading of the arm."""
        if self._stopping:
            if not steady:
                return
            self._stopping = False
            if self._dropping:
                self._active, self._dropping = None, False
            elif self._resend:
                self._resend = False
                self._move(self._active)
                return  # the reading predates the move
        while not self._paused:
            active = self._active
            if isinstance(active, MoveJ):
                if not (steady and np.max(np.abs(q - active.q)) <= self.tolerance):
                    return
            elif isinstance(active, Dwell):
                if now - self._dwell_since < self._dwell_left:
                    return
            if active is not None:
                self._active = None
                self._unreported.append(RobotEvent(now, "finish", active))
            if not self._start_next(now) or isinstance(self._active, MoveJ):
                return  # nothing to start, or a move the reading predates

    def _start_next(self, now: float) -> bool:
        if self._active is not None or self._paused or self._stopping or not self._queue:
            return False
        command = self._queue.popleft()
        self._active = command
        self._unreported.append(RobotEvent(now, "start", command))
        if isinstance(command, MoveJ):
            self._move(command)
        else:
            self._dwell_since, self._dwell_left = now, float(command.seconds)
        return True

    def _move(self, command: MoveJ) -> None:
        speed = self.speed if command.speed is None else command.speed
        acceleration = self.acceleration if command.acceleration is None else command.acceleration
        self._call(move_joints(command.q, speed, acceleration))

    def _stop_arm(self) -> None:
        self._call(stop_joints(self.deceleration))
        self._stopping = True

    def _call(self, call: RTDECall) -> Any:
        if self._on_call is not None:
            self._on_call(call)
        return call.apply(self._control, self._io)

    def _check(self, what: str) -> None:
        if self._control is None:
            raise NotConnectedError(f"URRTDERobot({self.host}): cannot {what}: not connected")


# -- choosing one ------------------------------------------------------------------------------

_KINDS = "'sim', 'rtde' (or 'ur') with a host, or 'ur://HOST'"


def make_robot(kind: str, workcell: Workcell | None = None, host: str = "",
               clock: Callable[[], float] = _time.monotonic) -> Robot:  # fmt: skip
    """``"sim"`` -> :class:`SimulatedUR10e` (needs ``workcell``); ``"rtde"`` or ``"ur"`` with
    ``host``, or ``"ur://HOST"`` -> :class:`URRTDERobot`, with the speed, acceleration and
    stop deceleration of ``workcell``'s robot when given, stamping on ``clock``."""
    if not isinstance(kind, str):
        raise TypeError(f"robot kind must be a string ({_KINDS}), got {kind!r}")
    if kind.startswith("ur://"):
        address = kind[len("ur://") :].rstrip("/")
        if not address or "/" in address or any(c.isspace() for c in address):
            raise ValueError(f"robot URL {kind!r} must be ur://HOST, e.g. ur://10.0.0.2")
        if host and host != address:
            raise ValueError(f"robot URL {kind!r} names host {address!r} but host={host!r}")
        kind, host = "rtde", address
    if kind == "sim":
        if workcell is None:
            raise ValueError("make_robot('sim') needs a workcell")
        return SimulatedUR10e(workcell)
    if kind in ("rtde", "ur"):
        if not host:
            raise ValueError(f"make_robot({kind!r}) needs the robot's host (IP address)")
        if workcell is None:
            return URRTDERobot(host, clock=clock)
        config = workcell.robot
        return URRTDERobot(
            host,
            workcell,
            speed=config.speed,
            acceleration=config.acceleration,
            deceleration=config.stop_deceleration,
            clock=clock,
        )
    raise ValueError(f"unknown robot kind {kind!r}: expected {_KINDS}")
