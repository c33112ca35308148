"""UR's Real-Time Data Exchange (RTDE) protocol, version 2: packages, recipes, field types.

Every package is ``uint16 size`` (header included), ``uint8 type``, then a payload, all
big-endian (UR's public RTDE guide). The client asks for a protocol version ('V'), the
controller version ('v'), sets up an output recipe ('O': frequency and comma-separated field
names -> a recipe id and the comma-separated types, ``NOT_FOUND`` for an unknown name) and
input recipes ('I'), then starts ('S') or pauses ('P') the stream of data packages ('U': a
recipe id, then the fields in recipe order). Text messages ('M') carry a message, its source
and a warning level.

Only the standard library and this module's tables: the fake controller
(:mod:`forehand.hrc.arm.fake_rtde`) and the status probe (:mod:`forehand.hrc.arm.rtde_client`)
share it.
"""

from __future__ import annotations

import struct
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from enum import IntEnum
from typing import Any

__all__ = [
    "INPUT_TYPES",
    "OUTPUT_TYPES",
    "PROTOCOL_VERSION",
    "RTDE_PORT",
    "PackageType",
    "ProtocolError",
    "Recipe",
    "TextMessage",
    "decode_accepted",
    "decode_controller_version",
    "decode_header",
    "decode_protocol_version_request",
    "decode_setup_reply",
    "decode_setup_request",
    "decode_text_message",
    "encode_accepted",
    "encode_controller_version",
    "encode_package",
    "encode_protocol_version_request",
    "encode_setup_inputs",
    "encode_setup_outputs",
    "encode_setup_reply",
    "encode_text_message",
    "split_packages",
    "zero_value",
]

PROTOCOL_VERSION = 2
RTDE_PORT = 30004  # the controller's RTDE server (ur_rtde cannot use another)
HEADER = struct.Struct(">HB")  # size (header included), type
MAX_PACKAGE_SIZE = 0xFFFF


class ProtocolError(ValueError):
    """Bytes that are not a well-formed RTDE package (or not the one expected)."""


class PackageType(IntEnum):
    """RTDE package types: the ASCII letter of each."""

    REQUEST_PROTOCOL_VERSION = ord("V")  # 86
    GET_URCONTROL_VERSION = ord("v")  # 118
    TEXT_MESSAGE = ord("M")  # 77
    DATA_PACKAGE = ord("U")  # 85
    CONTROL_PACKAGE_SETUP_OUTPUTS = ord("O")  # 79
    CONTROL_PACKAGE_SETUP_INPUTS = ord("I")  # 73
    CONTROL_PACKAGE_START = ord("S")  # 83
    CONTROL_PACKAGE_PAUSE = ord("P")  # 80


# -- field types -------------------------------------------------------------------------------

# struct codes of each RTDE data type (all big-endian)
TYPE_FORMATS: dict[str, str] = {
    "BOOL": "?",
    "UINT8": "B",
    "UINT32": "I",
    "UINT64": "Q",
    "INT32": "i",
    "DOUBLE": "d",
    "VECTOR3D": "3d",
    "VECTOR6D": "6d",
    "VECTOR6INT32": "6i",
    "VECTOR6UINT32": "6I",
}
_VECTOR_SIZES = {"VECTOR3D": 3, "VECTOR6D": 6, "VECTOR6INT32": 6, "VECTOR6UINT32": 6}


def zero_value(rtde_type: str) -> Any:
    """The zero of an RTDE type: False, 0, 0.0 or a list of zeros of the vector's length."""
    if rtde_type not in TYPE_FORMATS:
        raise ProtocolError(f"unknown RTDE data type {rtde_type!r}")
    code = TYPE_FORMATS[rtde_type][-1]
    scalar: Any = False if code == "?" else 0.0 if code == "d" else 0
    size = _VECTOR_SIZES.get(rtde_type)
    return scalar if size is None else [scalar] * size


def _registers(prefix: str, rtde_type: str, numbers: Iterable[int]) -> dict[str, str]:
    return {f"{prefix}{i}": rtde_type for i in numbers}


# Controller outputs and their types, from UR's RTDE guide (e-Series, PolyScope 5).
OUTPUT_TYPES: dict[str, str] = {
    "timestamp": "DOUBLE",
    "target_q": "VECTOR6D",
    "target_qd": "VECTOR6D",
    "target_qdd": "VECTOR6D",
    "target_current": "VECTOR6D",
    "target_moment": "VECTOR6D",
    "actual_q": "VECTOR6D",
    "actual_qd": "VECTOR6D",
    "actual_qdd": "VECTOR6D",
    "actual_current": "VECTOR6D",
    "actual_current_window": "VECTOR6D",
    "actual_current_as_torque": "VECTOR6D",
    "joint_control_output": "VECTOR6D",
    "actual_TCP_pose": "VECTOR6D",
    "actual_TCP_speed": "VECTOR6D",
    "actual_TCP_force": "VECTOR6D",
    "target_TCP_pose": "VECTOR6D",
    "target_TCP_speed": "VECTOR6D",
    "actual_digital_input_bits": "UINT64",
    "joint_temperatures": "VECTOR6D",
    "actual_execution_time": "DOUBLE",
    "robot_mode": "INT32",
    "joint_mode": "VECTOR6INT32",
    "safety_mode": "INT32",
    "safety_status": "INT32",
    "actual_tool_accelerometer": "VECTOR3D",
    "speed_scaling": "DOUBLE",
    "target_speed_fraction": "DOUBLE",
    "actual_momentum": "DOUBLE",
    "actual_main_voltage": "DOUBLE",
    "actual_robot_voltage": "DOUBLE",
    "actual_robot_current": "DOUBLE",
    "actual_joint_voltage": "VECTOR6D",
    "actual_digital_output_bits": "UINT64",
    "runtime_state": "UINT32",
    "elbow_position": "VECTOR3D",
    "elbow_velocity": "VECTOR3D",
    "robot_status_bits": "UINT32",
    "safety_status_bits": "UINT32",
    "analog_io_types": "UINT32",
    "standard_analog_input0": "DOUBLE",
    "standard_analog_input1": "DOUBLE",
    "standard_analog_output0": "DOUBLE",
    "standard_analog_output1": "DOUBLE",
    "io_current": "DOUBLE",
    "euromap67_input_bits": "UINT32",
    "euromap67_output_bits": "UINT32",
    "euromap67_24V_voltage": "DOUBLE",
    "euromap67_24V_current": "DOUBLE",
    "tool_mode": "UINT32",
    "tool_analog_input_types": "UINT32",
    "tool_analog_input0": "DOUBLE",
    "tool_analog_input1": "DOUBLE",
    "tool_output_voltage": "INT32",
    "tool_output_current": "DOUBLE",
    "tool_temperature": "DOUBLE",
    "tcp_force_scalar": "DOUBLE",
    "output_bit_registers0_to_31": "UINT32",
    "output_bit_registers32_to_63": "UINT32",
    **_registers("output_bit_register_", "BOOL", range(64, 128)),
    **_registers("output_int_register_", "INT32", range(48)),
    **_registers("output_double_register_", "DOUBLE", range(48)),
    "input_bit_registers0_to_31": "UINT32",
    "input_bit_registers32_to_63": "UINT32",
    **_registers("input_bit_register_", "BOOL", range(64, 128)),
    **_registers("input_int_register_", "INT32", range(48)),
    **_registers("input_double_register_", "DOUBLE", range(48)),
    "tool_output_mode": "UINT8",
    "tool_digital_output0_mode": "UINT8",
    "tool_digital_output1_mode": "UINT8",
    "payload": "DOUBLE",
    "payload_cog": "VECTOR3D",
    "payload_inertia": "VECTOR6D",
    "script_control_line": "UINT32",
    "ft_raw_wrench": "VECTOR6D",
    "joint_position_deviation_ratio": "DOUBLE",
    "collision_detection_ratio": "DOUBLE",
    "time_scale_source": "UINT32",
}

# Controller inputs (what a client may write) and their types, from the same guide.
INPUT_TYPES: dict[str, str] = {
    "speed_slider_mask": "UINT32",
    "speed_slider_fraction": "DOUBLE",
    "standard_digital_output_mask": "UINT8",
    "standard_digital_output": "UINT8",
    "configurable_digital_output_mask": "UINT8",
    "configurable_digital_output": "UINT8",
    "tool_digital_output_mask": "UINT8",
    "tool_digital_output": "UINT8",
    "standard_analog_output_mask": "UINT8",
    "standard_analog_output_type": "UINT8",
    "standard_analog_output_0": "DOUBLE",
    "standard_analog_output_1": "DOUBLE",
    "input_bit_registers0_to_31": "UINT32",
    "input_bit_registers32_to_63": "UINT32",
    **_registers("input_bit_register_", "BOOL", range(64, 128)),
    **_registers("input_int_register_", "INT32", range(48)),
    **_registers("input_double_register_", "DOUBLE", range(48)),
    "external_force_torque": "VECTOR6D",
}


# -- framing -----------------------------------------------------------------------------------


def encode_package(kind: int, payload: bytes = b"") -> bytes:
    """One package: ``uint16 size`` (3 + len(payload)), ``uint8 type``, payload."""
    size = HEADER.size + len(payload)
    if size > MAX_PACKAGE_SIZE:
        raise ProtocolError(f"RTDE package of {size} bytes exceeds the uint16 size field")
    return HEADER.pack(size, int(kind)) + bytes(payload)


def decode_header(header: bytes) -> tuple[int, int]:
    """``(size, type)`` of a 3-byte header; the size counts the header itself."""
    if len(header) != HEADER.size:
        raise ProtocolError(f"an RTDE header is 3 bytes, got {len(header)}")
    size, kind = HEADER.unpack(header)
    if size < HEADER.size:
        raise ProtocolError(f"RTDE package size {size} is smaller than its 3-byte header")
    return size, kind


def split_packages(buffer: bytes) -> tuple[list[tuple[int, bytes]], bytes]:
    """The complete ``(type, payload)`` packages at the start of a byte stream, and the rest
    (an incomplete package, kept for the next read)."""
    packages = []
    view = memoryview(buffer)
    while len(view) >= HEADER.size:
        size, kind = decode_header(bytes(view[: HEADER.size]))
        if len(view) < size:
            break
        packages.append((kind, bytes(view[HEADER.size : size])))
        view = view[size:]
    return packages, bytes(view)


# -- handshake ---------------------------------------------------------------------------------


def encode_protocol_version_request(version: int = PROTOCOL_VERSION) -> bytes:
    """'V': ``uint16`` protocol version (b"\\x00\\x05V\\x00\\x02" for version 2)."""
    return encode_package(PackageType.REQUEST_PROTOCOL_VERSION, struct.pack(">H", version))


def decode_protocol_version_request(payload: bytes) -> int:
    return _unpack(">H", payload, "protocol version request")[0]


def encode_accepted(kind: int, accepted: bool) -> bytes:
    """The controller's ``uint8`` accepted / success reply to a 'V', 'S' or 'P'."""
    return encode_package(kind, struct.pack(">B", 1 if accepted else 0))


def decode_accepted(payload: bytes) -> bool:
    return bool(_unpack(">B", payload, "accepted reply")[0])


def encode_controller_version(major: int, minor: int, bugfix: int, build: int) -> bytes:
    """'v' reply: four ``uint32`` (major, minor, bugfix, build)."""
    return encode_package(
        PackageType.GET_URCONTROL_VERSION, struct.pack(">IIII", major, minor, bugfix, build)
    )


def decode_controller_version(payload: bytes) -> tuple[int, int, int, int]:
    return _unpack(">IIII", payload, "controller version")


def encode_setup_outputs(frequency: float, names: Sequence[str]) -> bytes:
    """'O' request: ``double`` frequency (Hz), then the field names joined by commas."""
    body = struct.pack(">d", frequency) + ",".join(names).encode("ascii")
    return encode_package(PackageType.CONTROL_PACKAGE_SETUP_OUTPUTS, body)


def encode_setup_inputs(names: Sequence[str]) -> bytes:
    """'I' request: the field names joined by commas."""
    return encode_package(PackageType.CONTROL_PACKAGE_SETUP_INPUTS, ",".join(names).encode())


def decode_setup_request(kind: int, payload: bytes) -> tuple[float | None, list[str]]:
    """``(frequency, names)`` of an 'O' request (frequency None for an 'I'). Names are split
    at commas as sent: a trailing comma (ur_rtde sends one) gives a trailing empty name."""
    frequency = None
    if kind == PackageType.CONTROL_PACKAGE_SETUP_OUTPUTS:
        (frequency,) = _unpack(">d", payload[:8], "output setup frequency")
        payload = payload[8:]
    elif kind != PackageType.CONTROL_PACKAGE_SETUP_INPUTS:
        raise ProtocolError(f"package type {kind} is not a recipe setup ('O' or 'I')")
    return frequency, payload.decode("ascii").split(",")


def encode_setup_reply(kind: int, recipe_id: int, types: Sequence[str]) -> bytes:
    """'O' / 'I' reply: ``uint8`` recipe id, then the types joined by commas."""
    return encode_package(kind, struct.pack(">B", recipe_id) + ",".join(types).encode("ascii"))


def decode_setup_reply(payload: bytes) -> tuple[int, list[str]]:
    """``(recipe_id, types)`` of an 'O' / 'I' reply."""
    if not payload:
        raise ProtocolError("an empty recipe setup reply (no recipe id)")
    return payload[0], payload[1:].decode("ascii").split(",")


# -- text messages -----------------------------------------------------------------------------


@dataclass(frozen=True)
class TextMessage:
    """'M' (protocol 2): ``uint8`` length + message, ``uint8`` length + source, ``uint8``
    level (0 exception, 1 error, 2 warning, 3 info)."""

    message: str
    source: str = ""
    level: int = 3

    EXCEPTION, ERROR, WARNING, INFO = 0, 1, 2, 3


def encode_text_message(text: TextMessage) -> bytes:
    message, source = text.message.encode(), text.source.encode()
    if len(message) > 255 or len(source) > 255:
        raise ProtocolError("an RTDE text message and its source are at most 255 bytes each")
    body = bytes([len(message)]) + message + bytes([len(source)]) + source + bytes([text.level])
    return encode_package(PackageType.TEXT_MESSAGE, body)


def decode_text_message(payload: bytes) -> TextMessage:
    try:
        n = payload[0]
        message = payload[1 : 1 + n]
        m = payload[1 + n]
        source = payload[2 + n : 2 + n + m]
        level = payload[2 + n + m]
    except IndexError:
        raise ProtocolError(f"a truncated RTDE text message: {payload!r}") from None
    return TextMessage(message.decode(errors="replace"), source.decode(errors="replace"), level)


# -- recipes and data packages -----------------------------------------------------------------


@dataclass(frozen=True)
class Recipe:
    """A set-up recipe: its id and the fields (names, RTDE types) of its data packages."""

    recipe_id: int
    names: tuple[str, ...]
    types: tuple[str, ...]

    def __post_init__(self) -> None:
        if not 0 <= self.recipe_id <= 255:
            raise ProtocolError(f"Recipe.recipe_id must be a uint8, got {self.recipe_id}")
        if len(self.names) != len(self.types):
            raise ProtocolError(f"Recipe has {len(self.names)} names but {len(self.types)} types")
        unknown = [t for t in self.types if t not in TYPE_FORMATS]
        if unknown:
            raise ProtocolError(f"Recipe has unknown or unavailable types {unknown}")
        object.__setattr__(self, "_struct", struct.Struct(self.format))

    @property
    def format(self) -> str:
        """The ``struct`` format of a data package's payload (recipe id first)."""
        return ">B" + "".join(TYPE_FORMATS[t] for t in self.types)

    def pack(self, values: Mapping[str, Any]) -> bytes:
        """A whole 'U' package of ``values`` (each name of the recipe must be there)."""
        flat: list[Any] = [self.recipe_id]
        for name, rtde_type in zip(self.names, self.types, strict=True):
            value = values[name]
            if rtde_type in _VECTOR_SIZES:
                if len(value) != _VECTOR_SIZES[rtde_type]:
                    raise ProtocolError(
                        f"{name} is {rtde_type}: {_VECTOR_SIZES[rtde_type]} values, got {value!r}"
                    )
                flat.extend(value)
            else:
                flat.append(value)
        return encode_package(PackageType.DATA_PACKAGE, self._struct.pack(*flat))  # type: ignore[attr-defined]

    def unpack(self, payload: bytes) -> dict[str, Any]:
        """The fields of a 'U' payload by name (vectors as lists)."""
        fields = _unpack(self.format, payload, "data package")
        if fields[0] != self.recipe_id:
            raise ProtocolError(f"data package for recipe {fields[0]}, expected {self.recipe_id}")
        values: dict[str, Any] = {}
        i = 1
        for name, rtde_type in zip(self.names, self.types, strict=True):
            size = _VECTOR_SIZES.get(rtde_type)
            if size is None:
                values[name], i = fields[i], i + 1
            else:
                values[name], i = list(fields[i : i + size]), i + size
        return values


def _unpack(fmt: str, payload: bytes, what: str) -> tuple[Any, ...]:
    try:
        return struct.unpack(fmt, payload)
    except struct.error:
        size = struct.calcsize(fmt)
        raise ProtocolError(f"RTDE {what}: expected {size} bytes, got {len(payload)}") from None
