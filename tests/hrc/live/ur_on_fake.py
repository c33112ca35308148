"""A UR arm on the fake controller, for live runs with faults: ``forehand run --robot ur://...``.

The fake controller (``forehand.hrc.arm.fake_rtde``) speaks RTDE: its data stream is what
ur_rtde's real ``RTDEReceiveInterface`` reads, so the adapter's observations (joints, speeds,
the TCP, the connection) come over a real socket from another process. It does not run
ur_rtde's control script, so :class:`ControllerArm` stands in for the control and IO interfaces:
each ``moveJ`` / ``stopJ`` / ``setSpeedSlider`` becomes a new controller state (joints moving at
constant speed toward the target, stopped on arrival by a timer; at rest after a stop), so the
stream the loop reads is the arm doing what it was told. :meth:`ControllerArm.kill` ends the
controller's process: the stream stops as a dead controller's does.
"""

from __future__ import annotations

import contextlib
import threading
import time
import types

import numpy as np
import pytest

from forehand.hrc.arm.fake_rtde import FakeRTDEServer, FakeURState


class ControllerArm:
    """ur_rtde's control and IO calls made on a :class:`FakeRTDEServer`'s state (module
    docstring). ``calls``: every call, in order; ``moves``: (monotonic time, target) of each
    ``moveJ``."""

    def __init__(self, fake: FakeRTDEServer) -> None:
        self.fake = fake
        self.calls: list[tuple] = []
        self.moves: list[tuple[float, np.ndarray]] = []
        self._lock = threading.RLock()
        self._q0 = np.asarray(fake.state.q, dtype=np.float64)
        self._qd = np.zeros(6)
        self._t0 = time.monotonic()
        self._target: np.ndarray | None = None
        self._fraction = 1.0
        self._speed = 1.0
        self._timer: threading.Timer | None = None
        self.killed_at: float | None = None

    # -- the arm's kinematics, pushed to the controller ----------------------------------------

    def _q(self, now: float) -> np.ndarray:
        return self._q0 + self._qd * (now - self._t0)

    def _set(self, q: np.ndarray, qd: np.ndarray) -> None:
        if self.killed_at is not None:
            raise ConnectionError("the fake UR controller is gone (killed)")
        self.fake.update(q=tuple(map(float, q)), qd=tuple(map(float, qd)), timeout=5.0)
        self._q0, self._qd = np.asarray(q, dtype=np.float64), np.asarray(qd, dtype=np.float64)
        self._t0 = time.monotonic()

    def _head(self, target: np.ndarray) -> None:
        """From where the arm is, toward ``target`` at the speed times the slider."""
        if self._timer is not None:
            self._timer.cancel()
        start = self._q(time.monotonic())
        delta = target - start
        lead = float(np.max(np.abs(delta)))
        if lead < 1e-9:
            self._set(target, np.zeros(6))
            self._target = None
            return
        seconds = lead / (self._speed * self._fraction)
        self._set(start, delta / seconds)
        self._target = target
        self._timer = threading.Timer(seconds, self._arrive, args=(target,))
        self._timer.daemon = True
        self._timer.start()

    def _arrive(self, target: np.ndarray) -> None:
        with self._lock:
            if self._target is not target:
                return  # a later call replaced this move
            with contextlib.suppress(Exception):  # a killed controller: the arm is gone anyway
                self._set(target, np.zeros(6))
            self._target = None

    def kill(self) -> None:
        """End the controller's process mid-whatever (its RTDE stream stops)."""
        with self._lock:
            if self._timer is not None:
                self._timer.cancel()
            self.killed_at = time.monotonic()
            self.fake.stop()

    @property
    def moving(self) -> bool:
        with self._lock:
            return self._target is not None

    # -- rtde_control ----------------------------------------------------------------------

    def moveJ(self, q, speed=1.05, acceleration=1.4, asynchronous=False) -> bool:
        with self._lock:
            self.calls.append(("moveJ", tuple(q), speed))
            self.moves.append((time.monotonic(), np.asarray(q, dtype=np.float64)))
            self._speed = float(speed)
            self._head(np.asarray(q, dtype=np.float64))
            return True

    def stopJ(self, a=2.0, asynchronous=False) -> bool:
        with self._lock:
            self.calls.append(("stopJ", a, asynchronous))
            if self._timer is not None:
                self._timer.cancel()
            self._target = None
            self._set(self._q(time.monotonic()), np.zeros(6))  # (at once: no braking modelled)
            return True

    def isSteady(self) -> bool:
        with self._lock:
            return self._target is None

    def stopScript(self) -> None:
        with self._lock:
            self.calls.append(("stopScript",))
            if self.killed_at is not None:
                raise ConnectionError("the fake UR controller is gone (killed)")

    def disconnect(self) -> None:
        with self._lock:
            if self._timer is not None:
                self._timer.cancel()

    # -- rtde_io ---------------------------------------------------------------------------

    def setSpeedSlider(self, fraction: float) -> bool:
        with self._lock:
            self.calls.append(("setSpeedSlider", fraction))
            self._fraction = float(fraction)
            if self._target is not None:
                self._head(self._target)  # the move goes on at the new speed
            return True


def modules(arm: ControllerArm) -> tuple:
    """``(rtde_control, rtde_receive, rtde_io)``: the stand-ins for control and IO, ur_rtde's
    real receive interface."""
    import rtde_receive

    control = types.ModuleType("rtde_control")
    control.RTDEControlInterface = lambda host: arm
    io = types.ModuleType("rtde_io")
    io.RTDEIOInterface = lambda host: arm
    return control, rtde_receive, io


@contextlib.contextmanager
def ur_on_fake(monkeypatch, state: FakeURState | None = None):
    """A fake controller on 127.0.0.1:30004 (where ur_rtde connects; the test is skipped
    without ur_rtde or when the port is taken) and ``forehand run --robot ur://127.0.0.1``
    driving it through :class:`ControllerArm`; yields the arm."""
    pytest.importorskip("rtde_receive", reason="needs ur_rtde (pip install ur-rtde)")
    fake = FakeRTDEServer(state or FakeURState())
    try:
        fake.start()
    except OSError as error:
        pytest.skip(f"port 30004 is not free for the fake UR controller: {error}")
    arm = ControllerArm(fake)
    import forehand.hrc.arm.robot as robot_module

    monkeypatch.setattr(robot_module, "_import_rtde", lambda: modules(arm))
    try:
        yield arm
    finally:
        fake.stop()
