"""A minimal RTDE client in pure Python, with a deadline on every step.

ur_rtde's interfaces block (holding the interpreter lock) until the controller answers, with
no timeout; this client reads a robot's state, or checks that one answers, and gives up after
``timeout`` seconds with a :class:`RobotNotAnswering` that says which step failed. It is what
``forehand robot status`` uses, and the probe the dry-run robot runs before it hands the host
to ur_rtde.
"""

from __future__ import annotations

import socket
import time
from collections.abc import Sequence
from typing import Any

from forehand.hrc.arm import rtde_protocol as rtde
from forehand.hrc.arm.rtde_protocol import RTDE_PORT, PackageType

__all__ = ["RTDE_PORT", "RTDEClient", "RobotNotAnswering", "read_outputs"]


class RobotNotAnswering(ConnectionError):
    """Nothing on the RTDE port, or no (valid) answer within the timeout."""


class RTDEClient:
    """One RTDE connection; every call shares the deadline set at :meth:`connect`."""

    def __init__(self, host: str, port: int = RTDE_PORT, timeout: float = 3.0) -> None:
        if not isinstance(host, str) or not host.strip():
            raise ValueError(f"RTDEClient.host must name the robot, got {host!r}")
        if not timeout > 0:
            raise ValueError(f"RTDEClient.timeout must be positive, got {timeout}")
        self.host, self.port, self.timeout = host.strip(), int(port), float(timeout)
        self.messages: list[rtde.TextMessage] = []  # 'M' packages seen on the way
        self._sock: socket.socket | None = None
        self._buffer = b""
        self._deadline = 0.0
        self._step = "connect"

    @property
    def address(self) -> str:
        return f"{self.host}:{self.port}"

    def connect(self) -> None:
        self._deadline = time.monotonic() + self.timeout
        self._step = "connect"
        try:
            self._sock = socket.create_connection((self.host, self.port), self._left())
        except OSError as error:
            raise RobotNotAnswering(self._failure(f"cannot connect ({error})")) from None
        self._sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)

    def negotiate_protocol(self, version: int = rtde.PROTOCOL_VERSION) -> None:
        self._step = "protocol version"
        self._send(rtde.encode_protocol_version_request(version))
        if not rtde.decode_accepted(self._expect(PackageType.REQUEST_PROTOCOL_VERSION)):
            raise RobotNotAnswering(self._failure(f"the controller refused protocol {version}"))

    def controller_version(self) -> tuple[int, int, int, int]:
        self._step = "controller version"
        self._send(rtde.encode_package(PackageType.GET_URCONTROL_VERSION))
        return rtde.decode_controller_version(self._expect(PackageType.GET_URCONTROL_VERSION))

    def setup_outputs(self, names: Sequence[str], frequency: float) -> rtde.Recipe:
        """Set up the output recipe; ValueError naming the fields the controller lacks."""
        self._step = "output setup"
        kind = PackageType.CONTROL_PACKAGE_SETUP_OUTPUTS
        self._send(rtde.encode_setup_outputs(frequency, names))
        recipe_id, types = rtde.decode_setup_reply(self._expect(kind))
        missing = [n for n, t in zip(names, types, strict=False) if t == "NOT_FOUND"]
        if missing or len(types) != len(names):
            raise ValueError(f"RTDE at {self.address} has no output field(s) {missing or names}")
        return rtde.Recipe(recipe_id, tuple(names), tuple(types))

    def start(self) -> None:
        self._step = "start"
        self._send(rtde.encode_package(PackageType.CONTROL_PACKAGE_START))
        if not rtde.decode_accepted(self._expect(PackageType.CONTROL_PACKAGE_START)):
            raise RobotNotAnswering(self._failure("the controller refused to start the stream"))

    def receive(self, recipe: rtde.Recipe) -> dict[str, Any]:
        """The next data package of ``recipe``, by field name."""
        self._step = "first data package"
        return recipe.unpack(self._expect(PackageType.DATA_PACKAGE))

    def close(self) -> None:
        if self._sock is not None:
            self._sock.close()
            self._sock = None

    def __enter__(self) -> RTDEClient:
        self.connect()
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # -- transport -------------------------------------------------------------------------

    def _left(self) -> float:
        left = self._deadline - time.monotonic()
        if left <= 0:
            raise RobotNotAnswering(self._failure(f"no answer within {self.timeout:g} s"))
        return left

    def _failure(self, reason: str) -> str:
        return f"robot at {self.address} (RTDE) did not answer: {self._step}: {reason}"

    def _send(self, package: bytes) -> None:
        assert self._sock is not None, "connect first"
        try:
            self._sock.settimeout(self._left())
            self._sock.sendall(package)
        except OSError as error:
            raise RobotNotAnswering(self._failure(f"send failed ({error})")) from None

    def _expect(self, kind: int) -> bytes:
        """The payload of the next package of ``kind``, keeping text messages aside."""
        while True:
            got, payload = self._next_package()
            if got == kind:
                return payload
            if got == PackageType.TEXT_MESSAGE:
                self.messages.append(rtde.decode_text_message(payload))
            elif got != PackageType.DATA_PACKAGE:  # a stream still running is no answer
                raise RobotNotAnswering(
                    self._failure(f"expected a {chr(kind)!r} package, got {chr(got)!r}")
                )

    def _next_package(self) -> tuple[int, bytes]:
        assert self._sock is not None, "connect first"
        while True:
            if len(self._buffer) >= rtde.HEADER.size:
                size, kind = rtde.decode_header(self._buffer[: rtde.HEADER.size])
                if len(self._buffer) >= size:
                    payload = self._buffer[rtde.HEADER.size : size]
                    self._buffer = self._buffer[size:]
                    return kind, payload
            try:
                self._sock.settimeout(self._left())
                data = self._sock.recv(65536)
            except TimeoutError:
                raise RobotNotAnswering(
                    self._failure(f"no answer within {self.timeout:g} s")
                ) from None
            except OSError as error:
                raise RobotNotAnswering(self._failure(f"connection lost ({error})")) from None
            if not data:
                raise RobotNotAnswering(self._failure("the controller closed the connection"))
            self._buffer += data


def read_outputs(
    host: str,
    names: Sequence[str],
    port: int = RTDE_PORT,
    timeout: float = 3.0,
    frequency: float = 10.0,
) -> tuple[tuple[int, int, int, int], dict[str, Any]]:
    """Handshake, one data package of ``names``, disconnect: ``(controller version, values)``.
    RobotNotAnswering within ``timeout`` seconds when nothing answers."""
    with RTDEClient(host, port, timeout) as client:
        client.negotiate_protocol()
        version = client.controller_version()
        recipe = client.setup_outputs(list(names), frequency)
        client.start()
        return version, client.receive(recipe)
