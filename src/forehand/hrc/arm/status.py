"""Read a UR's status over RTDE (receive only): joints, tool pose, modes, controller version.

Nothing is sent to the robot but the RTDE handshake and one output recipe; the read gives up
after ``timeout`` seconds (:class:`~forehand.hrc.arm.rtde_client.RobotNotAnswering`). Mode
names are UR's published codes (the RTDE guide; ur_rtde's and UR's ROS driver's enums).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from forehand.hrc.arm.robot import pose_from_axis_angle
from forehand.hrc.arm.rtde_client import RTDE_PORT, read_outputs
from forehand.hrc.arm.ur10e import base_transform
from forehand.hrc.arm.ur_pose import axis_angle_pose
from forehand.hrc.cell.workcell import Workcell

__all__ = [
    "ROBOT_MODES",
    "RUNTIME_STATES",
    "SAFETY_MODES",
    "STATUS_FIELDS",
    "RobotStatus",
    "mode_name",
    "read_status",
]

ROBOT_MODES = {
    -1: "NO_CONTROLLER",
    0: "DISCONNECTED",
    1: "CONFIRM_SAFETY",
    2: "BOOTING",
    3: "POWER_OFF",
    4: "POWER_ON",
    5: "IDLE",
    6: "BACKDRIVE",
    7: "RUNNING",
    8: "UPDATING_FIRMWARE",
}
SAFETY_MODES = {
    1: "NORMAL",
    2: "REDUCED",
    3: "PROTECTIVE_STOP",
    4: "RECOVERY",
    5: "SAFEGUARD_STOP",
    6: "SYSTEM_EMERGENCY_STOP",
    7: "ROBOT_EMERGENCY_STOP",
    8: "VIOLATION",
    9: "FAULT",
    10: "VALIDATE_JOINT_ID",
    11: "UNDEFINED_SAFETY_MODE",
    12: "AUTOMATIC_MODE_SAFEGUARD_STOP",
    13: "SYSTEM_THREE_POSITION_ENABLING_STOP",
}
RUNTIME_STATES = {
    0: "STOPPING",
    1: "STOPPED",
    2: "PLAYING",
    3: "PAUSING",
    4: "PAUSED",
    5: "RESUMING",
}

# The outputs a status reads (all in every PolyScope 5 controller's RTDE table).
STATUS_FIELDS = (
    "timestamp",
    "actual_q",
    "actual_qd",
    "actual_TCP_pose",
    "robot_mode",
    "safety_mode",
    "runtime_state",
    "speed_scaling",
    "target_speed_fraction",
)


def mode_name(table: dict[int, str], code: int) -> str:
    """The name of ``code`` in a mode table, or ``UNKNOWN(code)``."""
    return table.get(int(code), f"UNKNOWN({int(code)})")


@dataclass(frozen=True)
class RobotStatus:
    """One reading of the controller. ``tcp_pose`` is RTDE's ``actual_TCP_pose``: the tool
    centre point in the robot's base frame, ``[x, y, z, rx, ry, rz]`` (m, axis-angle rad)."""

    host: str
    port: int
    controller_version: tuple[int, int, int, int]
    timestamp: float  # s since the controller started
    q: tuple[float, ...]  # rad
    qd: tuple[float, ...]  # rad/s
    tcp_pose: tuple[float, ...]
    robot_mode: int
    safety_mode: int
    runtime_state: int
    speed_scaling: float
    target_speed_fraction: float

    @property
    def robot_mode_name(self) -> str:
        return mode_name(ROBOT_MODES, self.robot_mode)

    @property
    def safety_mode_name(self) -> str:
        return mode_name(SAFETY_MODES, self.safety_mode)

    @property
    def runtime_state_name(self) -> str:
        return mode_name(RUNTIME_STATES, self.runtime_state)

    @property
    def version_text(self) -> str:
        return ".".join(str(v) for v in self.controller_version)

    def tool_in_table(self, workcell: Workcell) -> np.ndarray:
        """(4, 4) pose of the TCP in the workcell's table (world) frame: the calibrated base
        mounting times the base-frame TCP pose."""
        return base_transform(workcell.robot) @ pose_from_axis_angle(np.asarray(self.tcp_pose))

    def to_dict(self, workcell: Workcell | None = None) -> dict[str, Any]:
        """JSON-ready: everything read, mode names, and the table-frame pose with a workcell."""
        out: dict[str, Any] = {
            "host": self.host,
            "port": self.port,
            "controller_version": self.version_text,
            "timestamp": self.timestamp,
            "q_rad": list(self.q),
            "q_deg": [math.degrees(v) for v in self.q],
            "qd_rad_s": list(self.qd),
            "tcp_pose_base": list(self.tcp_pose),
            "robot_mode": {"code": self.robot_mode, "name": self.robot_mode_name},
            "safety_mode": {"code": self.safety_mode, "name": self.safety_mode_name},
            "runtime_state": {"code": self.runtime_state, "name": self.runtime_state_name},
            "speed_scaling": self.speed_scaling,
            "target_speed_fraction": self.target_speed_fraction,
        }
        if workcell is not None:
            out["tcp_pose_table"] = axis_angle_pose(self.tool_in_table(workcell)).tolist()
        return out

    def format(self, workcell: Workcell | None = None) -> str:
        """A human-readable report (one line per item)."""

        def numbers(values: Any, digits: int) -> str:
            return "[" + ", ".join(f"{v:.{digits}f}" for v in values) + "]"

        lines = [
            f"robot       ur://{self.host}"
            + ("" if self.port == RTDE_PORT else f" port {self.port}"),
            f"controller  {self.version_text}",
            f"robot mode  {self.robot_mode} {self.robot_mode_name}",
            f"safety mode {self.safety_mode} {self.safety_mode_name}",
            f"program     {self.runtime_state} {self.runtime_state_name}",
            f"speed       slider {self.target_speed_fraction:.2f}, scaling {self.speed_scaling:.2f}",
            f"joints deg  {numbers((math.degrees(v) for v in self.q), 2)}",
            f"joints rad  {numbers(self.q, 5)}",
            f"tool (base) {numbers(self.tcp_pose, 4)}  [x y z m, rx ry rz rad]",
        ]
        if workcell is not None:
            table = axis_angle_pose(self.tool_in_table(workcell))
            lines.append(f"tool (table) {numbers(table, 4)}")
        return "\n".join(lines)


def read_status(host: str, port: int = RTDE_PORT, timeout: float = 3.0) -> RobotStatus:
    """Connect (receive only), read one data package, disconnect. RobotNotAnswering (a
    ConnectionError) when nothing answers within ``timeout`` seconds."""
    version, values = read_outputs(host, STATUS_FIELDS, port=port, timeout=timeout)
    return RobotStatus(
        host=host,
        port=int(port),
        controller_version=version,
        timestamp=float(values["timestamp"]),
        q=tuple(values["actual_q"]),
        qd=tuple(values["actual_qd"]),
        tcp_pose=tuple(values["actual_TCP_pose"]),
        robot_mode=int(values["robot_mode"]),
        safety_mode=int(values["safety_mode"]),
        runtime_state=int(values["runtime_state"]),
        speed_scaling=float(values["speed_scaling"]),
        target_speed_fraction=float(values["target_speed_fraction"]),
    )
