"""A fake UR controller's RTDE server, for tests and demos without a robot.

It answers the RTDE handshake (:mod:`forehand.hrc.arm.rtde_protocol`) and streams data packages
at the frequency each client asked for, from a kinematic state (:class:`FakeURState`): joints
moving at constant velocity ``qd`` from ``q`` (the last update), the TCP pose from this
project's UR10e forward kinematics (flange, base frame, UR's axis-angle), the robot, safety
and runtime modes as given, and the status bits that follow from them. Every other output of
UR's table is sent as zeros of its type, so a client asking for everything (ur_rtde's
``RTDEReceiveInterface`` without a variable list asks for dozens, with a trailing empty name)
gets a well-formed stream; an unknown name is answered ``NOT_FOUND``, as the controller does.
Inputs ('I' recipes, 'U' packages from the client) are accepted and remembered; the speed
slider (``speed_slider_mask`` bit 0, ``speed_slider_fraction``) sets ``target_speed_fraction``.

ur_rtde's interfaces block holding the interpreter lock until the first data package, so the
server must not share their process: :class:`FakeRTDEServer` runs :func:`serve` in a separate
process (multiprocessing, spawn). ur_rtde always connects to port 30004; the fake's own tests
and the status probe can use any port (0: a free one, reported back).

Choices where the guide says nothing: only protocol version 2 is accepted; a recipe with a
``NOT_FOUND`` or ``IN_USE`` field gets recipe id 0; an input field stays taken by the client
that set it up until that client disconnects.
"""

from __future__ import annotations

import dataclasses
import math
import multiprocessing
import queue
import select
import socket
import threading
import time
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from forehand.hrc.arm import rtde_protocol as rtde
from forehand.hrc.arm.rtde_protocol import RTDE_PORT, PackageType
from forehand.hrc.arm.ur10e import forward_kinematics
from forehand.hrc.arm.ur_pose import axis_angle_pose
from forehand.hrc.cell.workcell import RobotConfig

__all__ = ["RTDE_PORT", "FakeRTDEServer", "FakeURState", "output_values", "serve"]

MAX_FREQUENCY = 500.0  # Hz, the e-Series controller's real-time loop

# Safety status bits (ur_rtde's SafetyStatus; UR's RTDE guide) set by each safety mode.
_SAFETY_BITS = {
    1: (0,),  # NORMAL: is normal mode
    2: (1,),  # REDUCED
    3: (2, 10),  # PROTECTIVE_STOP (stopped due to safety)
    4: (3,),  # RECOVERY
    5: (4, 10),  # SAFEGUARD_STOP
    6: (5, 7, 10),  # SYSTEM_EMERGENCY_STOP (emergency stopped)
    7: (6, 7, 10),  # ROBOT_EMERGENCY_STOP
    8: (8, 10),  # VIOLATION
    9: (9, 10),  # FAULT
}
_POWERED_MODES = (4, 5, 6, 7)  # POWER_ON, IDLE, BACKDRIVE, RUNNING
_PLAYING = 2  # runtime_state


@dataclass(frozen=True)
class FakeURState:
    """What the fake controller reports: joints (rad) moving at ``qd`` (rad/s) from the moment
    the state was set, modes by UR's codes (robot mode 7 RUNNING, safety mode 1 NORMAL,
    runtime state 1 STOPPED), the speed scaling and slider, the controller version."""

    q: tuple[float, ...] = RobotConfig().home_joints
    qd: tuple[float, ...] = (0.0,) * 6
    robot_mode: int = 7
    safety_mode: int = 1
    runtime_state: int = 1
    speed_scaling: float = 1.0
    target_speed_fraction: float = 1.0
    controller_version: tuple[int, int, int, int] = (5, 15, 0, 0)

    def __post_init__(self) -> None:
        for name in ("q", "qd"):
            value = tuple(float(v) for v in getattr(self, name))
            if len(value) != 6 or not all(math.isfinite(v) for v in value):
                raise ValueError(f"FakeURState.{name} must be 6 finite numbers, got {value!r}")
            object.__setattr__(self, name, value)
        for name in ("robot_mode", "safety_mode", "runtime_state"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int):
                raise ValueError(f"FakeURState.{name} must be an integer code, got {value!r}")
        for name in ("speed_scaling", "target_speed_fraction"):
            if not 0.0 <= float(getattr(self, name)) <= 1.0:
                raise ValueError(f"FakeURState.{name} must be in [0, 1], got {getattr(self, name)}")
        version = tuple(int(v) for v in self.controller_version)
        if len(version) != 4 or min(version) < 0:
            raise ValueError(
                f"FakeURState.controller_version must be 4 non-negative integers (major, minor, "
                f"bugfix, build), got {self.controller_version!r}"
            )
        object.__setattr__(self, "controller_version", version)


def output_values(state: FakeURState, elapsed: float, timestamp: float) -> dict[str, Any]:
    """The outputs the fake models, ``elapsed`` seconds after ``state`` was set, at controller
    time ``timestamp``; every other output is zero (see :func:`_value`)."""
    q = np.asarray(state.q) + np.asarray(state.qd) * elapsed
    pose = axis_angle_pose(forward_kinematics(q)).tolist()
    safety_bits = sum(1 << bit for bit in _SAFETY_BITS.get(state.safety_mode, ()))
    robot_bits = (1 if state.robot_mode in _POWERED_MODES else 0) | (
        2 if state.runtime_state == _PLAYING else 0
    )
    return {
        "timestamp": float(timestamp),
        "actual_q": q.tolist(),
        "target_q": q.tolist(),
        "actual_qd": list(state.qd),
        "target_qd": list(state.qd),
        "actual_TCP_pose": pose,
        "target_TCP_pose": pose,
        "robot_mode": state.robot_mode,
        "safety_mode": state.safety_mode,
        "safety_status": state.safety_mode,
        "runtime_state": state.runtime_state,
        "speed_scaling": float(state.speed_scaling),
        "target_speed_fraction": float(state.target_speed_fraction),
        "safety_status_bits": safety_bits,
        "robot_status_bits": robot_bits,
    }


# -- the server (runs in its own process) ------------------------------------------------------


@dataclass
class _Controller:
    """State shared by all client sessions of one server."""

    state: FakeURState
    send_data: bool = True
    since: float = field(default_factory=time.monotonic)  # when ``state`` was set
    started: float = field(default_factory=time.monotonic)  # controller boot (timestamp 0)
    lock: threading.Lock = field(default_factory=threading.Lock)
    input_owners: dict[str, int] = field(default_factory=dict)  # input field -> session id
    events: Any = None  # a multiprocessing queue to the parent, or None

    def snapshot(self, at: float | None = None) -> dict[str, Any]:
        """The outputs at monotonic time ``at`` (default: now)."""
        now = time.monotonic() if at is None else at
        with self.lock:
            return output_values(self.state, now - self.since, now - self.started)

    def replace(self, **changes: Any) -> None:
        """A new state from now on: joints continue from where they are unless given."""
        now = time.monotonic()
        with self.lock:
            if "q" not in changes:
                elapsed = now - self.since
                changes["q"] = tuple(a + b * elapsed for a, b in zip(self.state.q, self.state.qd))
            self.state = dataclasses.replace(self.state, **changes)
            self.since = now

    def report(self, *event: Any) -> None:
        if self.events is not None:
            self.events.put(event)


def _value(name: str, snapshot: Mapping[str, Any]) -> Any:
    return snapshot[name] if name in snapshot else rtde.zero_value(rtde.OUTPUT_TYPES[name])


class _Session:
    """One client connection: handshake, recipes, the data stream."""

    def __init__(self, controller: _Controller, connection: socket.socket, number: int) -> None:
        self.controller, self.sock, self.number = controller, connection, number
        self.output: rtde.Recipe | None = None
        self.inputs: dict[int, rtde.Recipe] = {}
        self.period = 1.0 / 125.0
        self.streaming = False
        # Output and input recipes are numbered apart, each from 1 (ur_rtde's control
        # interface sets up its outputs, then assumes its input recipes are 1, 2, ...).
        self.outputs_made = 0
        self.inputs_made = 0

    def run(self) -> None:
        buffer = b""
        next_send = time.monotonic()
        try:
            while True:
                if self.streaming and self.output is not None and self.controller.send_data:
                    now = time.monotonic()
                    if now >= next_send:
                        # Like a controller, packages go out on a fixed grid of ticks and
                        # carry their tick's time: a late send never bunches the next one
                        # (a tick already past is skipped), so the stream is never faster
                        # than asked, even on a loaded machine.
                        self.sock.sendall(self.output.pack(self._outputs(next_send)))
                        missed = max(math.floor((now - next_send) / self.period), 0)
                        next_send += (missed + 1) * self.period
                    wait = max(next_send - time.monotonic(), 0.0)
                else:
                    wait = 0.2
                readable, _, _ = select.select([self.sock], [], [], wait)
                if not readable:
                    continue
                data = self.sock.recv(65536)
                if not data:
                    return
                packages, buffer = rtde.split_packages(buffer + data)
                for kind, payload in packages:
                    was_streaming = self.streaming
                    self._handle(kind, payload)
                    if self.streaming and not was_streaming:
                        next_send = time.monotonic()  # the first package right after start
        except (ConnectionError, OSError, rtde.ProtocolError):
            return
        finally:
            with self.controller.lock:
                for name in [
                    n for n, s in self.controller.input_owners.items() if s == self.number
                ]:
                    del self.controller.input_owners[name]
            self.sock.close()

    def _outputs(self, at: float) -> dict[str, Any]:
        snapshot = self.controller.snapshot(at)
        return {name: _value(name, snapshot) for name in self.output.names}  # type: ignore[union-attr]

    def _handle(self, kind: int, payload: bytes) -> None:
        reply = None
        if kind == PackageType.REQUEST_PROTOCOL_VERSION:
            version = rtde.decode_protocol_version_request(payload)
            reply = rtde.encode_accepted(kind, version == rtde.PROTOCOL_VERSION)
        elif kind == PackageType.GET_URCONTROL_VERSION:
            reply = rtde.encode_controller_version(*self.controller.state.controller_version)
        elif kind == PackageType.CONTROL_PACKAGE_SETUP_OUTPUTS:
            reply = self._setup_outputs(payload)
        elif kind == PackageType.CONTROL_PACKAGE_SETUP_INPUTS:
            reply = self._setup_inputs(payload)
        elif kind == PackageType.CONTROL_PACKAGE_START:
            self.streaming = True
            reply = rtde.encode_accepted(kind, True)
        elif kind == PackageType.CONTROL_PACKAGE_PAUSE:
            self.streaming = False
            reply = rtde.encode_accepted(kind, True)
        elif kind == PackageType.DATA_PACKAGE and payload and payload[0] in self.inputs:
            self._write_inputs(self.inputs[payload[0]].unpack(payload))
        if reply is not None:
            self.sock.sendall(reply)

    def _setup_outputs(self, payload: bytes) -> bytes:
        frequency, names = rtde.decode_setup_request(
            PackageType.CONTROL_PACKAGE_SETUP_OUTPUTS, payload
        )
        while names and names[-1] == "":  # ur_rtde ends its list with a comma
            names.pop()
        self.controller.report("outputs", self.number, frequency, tuple(names))
        types = [rtde.OUTPUT_TYPES.get(name, "NOT_FOUND") for name in names]
        self.period = 1.0 / min(max(float(frequency or 0.0), 1e-3), MAX_FREQUENCY)
        recipe_id = 0
        if "NOT_FOUND" not in types:
            self.outputs_made += 1
            recipe_id = self.outputs_made
            self.output = rtde.Recipe(recipe_id, tuple(names), tuple(types))
        return rtde.encode_setup_reply(PackageType.CONTROL_PACKAGE_SETUP_OUTPUTS, recipe_id, types)

    def _setup_inputs(self, payload: bytes) -> bytes:
        _, names = rtde.decode_setup_request(PackageType.CONTROL_PACKAGE_SETUP_INPUTS, payload)
        while names and names[-1] == "":
            names.pop()
        self.controller.report("inputs", self.number, None, tuple(names))
        owners = self.controller.input_owners
        with self.controller.lock:
            types = [
                "NOT_FOUND" if n not in rtde.INPUT_TYPES
                else "IN_USE" if owners.get(n, self.number) != self.number
                else rtde.INPUT_TYPES[n]
                for n in names
            ]  # fmt: skip
            recipe_id = 0
            if all(t in rtde.TYPE_FORMATS for t in types):
                for name in names:
                    owners[name] = self.number
                self.inputs_made += 1
                recipe_id = self.inputs_made
                self.inputs[recipe_id] = rtde.Recipe(recipe_id, tuple(names), tuple(types))
        return rtde.encode_setup_reply(PackageType.CONTROL_PACKAGE_SETUP_INPUTS, recipe_id, types)

    def _write_inputs(self, values: dict[str, Any]) -> None:
        if int(values.get("speed_slider_mask", 0)) & 1 and "speed_slider_fraction" in values:
            fraction = min(max(float(values["speed_slider_fraction"]), 0.0), 1.0)
            self.controller.replace(target_speed_fraction=fraction)


def serve(
    host: str,
    port: int,
    state: FakeURState,
    events: Any = None,
    updates: Any = None,
    send_data: bool = True,
) -> None:
    """Serve RTDE on ``host:port`` until the process ends (blocking; a thread per client).

    ``events`` (a queue, optional) receives ``("ready", port)`` once listening (or
    ``("error", message)``), ``("outputs" | "inputs", session, frequency, names)`` for each
    recipe set-up and ``("ack", n)`` for each update applied; ``updates`` (a queue, optional)
    brings ``(n, changes)``: new :class:`FakeURState` fields. ``send_data=False``: a controller
    that completes the handshake but never streams (for timeout tests).
    """
    controller = _Controller(state, send_data=send_data, events=events)
    try:
        listener = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
        listener.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        listener.bind((host, port))
        listener.listen(8)
    except OSError as error:
        message = f"cannot listen on {host}:{port}: {error}"
        if events is None:  # run by hand: nobody reads the events
            raise OSError(message) from None
        controller.report("error", message)
        return
    controller.report("ready", listener.getsockname()[1])
    if updates is not None:
        threading.Thread(target=_apply_updates, args=(controller, updates), daemon=True).start()
    number = 0
    while True:
        connection, _ = listener.accept()
        connection.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
        number += 1
        session = _Session(controller, connection, number)
        threading.Thread(target=session.run, daemon=True).start()


def _apply_updates(controller: _Controller, updates: Any) -> None:
    while True:
        n, changes = updates.get()
        try:
            controller.replace(**changes)
            controller.report("ack", n, None)
        except (TypeError, ValueError) as error:
            controller.report("ack", n, f"{type(error).__name__}: {error}")


# -- the parent's handle -----------------------------------------------------------------------


class FakeRTDEServer:
    """:func:`serve` in a separate (spawned) process; a context manager.

    ``port=0`` picks a free port (:attr:`port` after :meth:`start`). :meth:`update` changes the
    state and returns once the server applied it; :meth:`setups` lists the recipes clients set
    up, as ``(kind, session, frequency, names)``.
    """

    def __init__(
        self,
        state: FakeURState | None = None,
        host: str = "127.0.0.1",
        port: int = RTDE_PORT,
        send_data: bool = True,
        start_timeout: float = 20.0,
    ) -> None:
        self.state = FakeURState() if state is None else state
        self.host, self.port, self.send_data = host, int(port), send_data
        self.start_timeout = float(start_timeout)
        self._context = multiprocessing.get_context("spawn")
        self._process: Any = None
        self._events: Any = None
        self._updates: Any = None
        self._setups: list[tuple[str, int, float | None, tuple[str, ...]]] = []
        self._acks: dict[int, str | None] = {}
        self._sent = 0

    def start(self) -> FakeRTDEServer:
        """Start the server process and wait until it listens; OSError if it cannot."""
        if self._process is not None:
            return self
        self._events, self._updates = self._context.Queue(), self._context.Queue()
        self._process = self._context.Process(
            target=serve,
            args=(self.host, self.port, self.state, self._events, self._updates, self.send_data),
            daemon=True,
            name="fake-rtde",
        )
        self._process.start()
        deadline = time.monotonic() + self.start_timeout
        event = None
        while event is None and time.monotonic() < deadline and self._process.is_alive():
            event = self._next_event(min(0.1, deadline - time.monotonic()))
        if event is None or event[0] != "ready":
            code = self._process.exitcode
            self.stop()
            reason = (
                event[1] if event is not None
                else f"its process exited with code {code}" if code is not None
                else f"it did not listen within {self.start_timeout} s"
            )  # fmt: skip
            raise OSError(f"fake RTDE server on {self.host}:{self.port}: {reason}")
        self.port = int(event[1])
        return self

    def update(self, timeout: float = 10.0, **changes: Any) -> None:
        """Change fields of the state (joints continue from where they are unless ``q`` is
        given); returns once the server uses the new state. ValueError for a bad field."""
        self._require("update")
        self._sent += 1
        self._updates.put((self._sent, changes))
        deadline = time.monotonic() + timeout
        while self._sent not in self._acks:
            if self._next_event(deadline - time.monotonic()) is None:
                raise TimeoutError(f"fake RTDE server did not apply {changes} in {timeout} s")
        error = self._acks.pop(self._sent)
        if error is not None:
            raise ValueError(f"fake RTDE server refused {changes}: {error}")
        self.state = dataclasses.replace(self.state, **changes)

    def setups(self) -> list[tuple[str, int, float | None, tuple[str, ...]]]:
        """Every recipe set-up so far: ``(kind, session, frequency, names)``."""
        self._require("read set-ups")
        while self._next_event(0.0) is not None:
            pass
        return list(self._setups)

    def stop(self) -> None:
        """End the server process (idempotent)."""
        if self._process is None:
            return
        self._process.terminate()
        self._process.join(5.0)
        if self._process.is_alive():
            self._process.kill()
            self._process.join(5.0)
        for q in (self._events, self._updates):
            q.close()
            q.join_thread()
        self._process = self._events = self._updates = None

    def __enter__(self) -> FakeRTDEServer:
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.stop()

    def _next_event(self, timeout: float) -> tuple | None:
        try:
            event = (
                self._events.get(timeout=max(timeout, 0.0))
                if timeout > 0
                else self._events.get_nowait()
            )
        except queue.Empty:
            return None
        if event[0] in ("outputs", "inputs"):
            self._setups.append(event)
        elif event[0] == "ack":
            self._acks[event[1]] = event[2]
        return event

    def _require(self, what: str) -> None:
        if self._process is None:
            raise RuntimeError(f"FakeRTDEServer: cannot {what}: not started")


def _main(argv: list[str] | None = None) -> None:
    """``python -m forehand.hrc.arm.fake_rtde``: a fake controller to try clients against."""
    import argparse

    parser = argparse.ArgumentParser(prog="python -m forehand.hrc.arm.fake_rtde")
    parser.add_argument("--host", default="127.0.0.1")
    parser.add_argument("--port", type=int, default=RTDE_PORT)
    parser.add_argument("--q", type=float, nargs=6, default=None, metavar="RAD", help="joints")
    parser.add_argument("--robot-mode", type=int, default=7)
    parser.add_argument("--safety-mode", type=int, default=1)
    args = parser.parse_args(argv)
    q = FakeURState().q if args.q is None else tuple(args.q)
    state = FakeURState(q=q, robot_mode=args.robot_mode, safety_mode=args.safety_mode)
    print(f"fake UR controller (RTDE) on {args.host}:{args.port}; Ctrl-C ends it", flush=True)
    try:
        serve(args.host, args.port, state)
    except KeyboardInterrupt:
        pass
    except OSError as error:
        parser.exit(2, f"error: {error}\n")


if __name__ == "__main__":
    _main()
