"""A session's contents as standard ROS 2 messages (rosbags' Humble type store), one kind each.

Frames (REP-103, metres): ``world`` is the cell's (z up, on the table top); ``camera`` is the
camera's optical frame (z forward, x right, y down), as the recording's own frames say;
``base_link`` is the root of Universal Robots' ROS 2 description (``ur_description``), which
puts UR's controller ``base`` frame at base_link rotated half a turn about z, so that
``robot_state_publisher`` with the UR10e's URDF draws the arm from ``/joint_states`` where it
stands in the cell; ``tool0_measured`` is the flange pose the controller reported (UR's
``tool0`` with no TCP offset), not called ``tool0`` so it never clashes with the one the URDF
computes. Joint names are the description's (``shoulder_pan_joint``, ...).

The message definitions of these types are the same on Humble and Jazzy (Jazzy adds only
constants to ``Marker`` and retypes those of ``Log``), so one bag serves both.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from rosbags.typesys import Stores, get_typestore

from forehand.hrc.arm.robot import RobotObservation
from forehand.hrc.arm.ur10e import JOINT_NAMES, base_transform
from forehand.hrc.cell.camera import Camera
from forehand.hrc.cell.workcell import Workcell
from forehand.hrc.perception.hands import HandReport

from .channels import CAMERA_FRAME, WORLD_FRAME
from .foxglove import HAND_COLOURS, quaternion

TYPESTORE = get_typestore(Stores.ROS2_HUMBLE)
T = TYPESTORE.types

BASE_LINK_FRAME = "base_link"
TOOL_FRAME = "tool0_measured"
UR_JOINT_NAMES = tuple(f"{name}_joint" for name in JOINT_NAMES)
# UR's base frame in base_link's: half a turn about z (ur_description's base_link-base_fixed_joint)
BASE_IN_BASE_LINK = np.diag([-1.0, -1.0, 1.0, 1.0])
# foxglove.Log levels (DEBUG 1 ... FATAL 5) -> rcl_interfaces/msg/Log levels (10 ... 50)
ROS_LOG_LEVELS = {1: 10, 2: 20, 3: 30, 4: 40, 5: 50}


def serialize(message: Any) -> memoryview:
    return TYPESTORE.serialize_cdr(message, message.__msgtype__)


def stamp(ns: int) -> Any:
    seconds, nanoseconds = divmod(int(ns), 1_000_000_000)
    return T["builtin_interfaces/msg/Time"](sec=seconds, nanosec=nanoseconds)


def header(ns: int, frame: str) -> Any:
    return T["std_msgs/msg/Header"](stamp=stamp(ns), frame_id=frame)


# -- the camera --------------------------------------------------------------------------------


def compressed_image(ns: int, data: bytes, image_format: str) -> Any:
    return T["sensor_msgs/msg/CompressedImage"](
        header=header(ns, CAMERA_FRAME), format=image_format,
        data=np.frombuffer(data, dtype=np.uint8),
    )  # fmt: skip


def camera_info(ns: int, calibration: Any) -> Any:
    """From a ``foxglove.CameraCalibration`` (already in ROS's pixel convention)."""
    return T["sensor_msgs/msg/CameraInfo"](
        header=header(ns, CAMERA_FRAME), height=calibration.height, width=calibration.width,
        distortion_model=calibration.distortion_model,
        d=np.array(calibration.D, dtype=np.float64), k=np.array(calibration.K, dtype=np.float64),
        r=np.array(calibration.R, dtype=np.float64), p=np.array(calibration.P, dtype=np.float64),
        binning_x=0, binning_y=0,
        roi=T["sensor_msgs/msg/RegionOfInterest"](x_offset=0, y_offset=0, height=0, width=0,
                                                   do_rectify=False),
    )  # fmt: skip


# -- hands and forecasts -----------------------------------------------------------------------


def point(x: float, y: float, z: float) -> Any:
    return T["geometry_msgs/msg/Point"](x=float(x), y=float(y), z=float(z))


def pose(position: np.ndarray, rotation: np.ndarray | None = None) -> Any:
    w, x, y, z = (1.0, 0.0, 0.0, 0.0) if rotation is None else quaternion(rotation)
    orientation = T["geometry_msgs/msg/Quaternion"](x=x, y=y, z=z, w=w)
    return T["geometry_msgs/msg/Pose"](position=point(*position), orientation=orientation)


def hand_poses(ns: int, report: HandReport) -> list[Any]:
    """Per hand (left, right) a PoseArray holding its palm when it is seen, else empty: the
    hand stays known by its topic, and 'not seen' is a message rather than a gap or a NaN."""
    arrays = []
    for h in range(2):
        position = np.asarray(report.positions_m[h], dtype=np.float64)
        seen = bool(report.visible[h]) and bool(np.isfinite(position).all())
        poses = [pose(position)] if seen else []
        arrays.append(T["geometry_msgs/msg/PoseArray"](header=header(ns, WORLD_FRAME), poses=poses))
    return arrays


def _colour(rgb: tuple[float, float, float], alpha: float = 1.0) -> Any:
    return T["std_msgs/msg/ColorRGBA"](r=float(rgb[0]), g=float(rgb[1]), b=float(rgb[2]),
                                       a=float(alpha))  # fmt: skip


def marker(ns: int, namespace: str, marker_id: int, kind: int, **fields: Any) -> Any:
    """A ``visualization_msgs/Marker`` in the world frame; ``fields`` override the defaults."""
    Marker = T["visualization_msgs/msg/Marker"]
    values = dict(
        header=header(ns, WORLD_FRAME), ns=namespace, id=marker_id, type=kind, action=Marker.ADD,
        pose=pose(np.zeros(3)), scale=T["geometry_msgs/msg/Vector3"](x=1.0, y=1.0, z=1.0),
        color=_colour((1.0, 1.0, 1.0)), frame_locked=False,
        lifetime=T["builtin_interfaces/msg/Duration"](sec=0, nanosec=0),
        points=[], colors=[], texture_resource="",
        texture=T["sensor_msgs/msg/CompressedImage"](header=header(ns, ""), format="",
                                                      data=np.zeros(0, np.uint8)),
        uv_coordinates=[], text="", mesh_resource="",
        mesh_file=T["visualization_msgs/msg/MeshFile"](filename="", data=np.zeros(0, np.uint8)),
        mesh_use_embedded_materials=False,
    )  # fmt: skip
    values.update(fields)
    return Marker(**values)


def forecast_markers(ns: int, points_m: np.ndarray, existence: np.ndarray) -> Any:
    """What the recording's ``/forecast`` scene draws: per hand a line strip through its key
    points (2, 5, 2) on the table and a sphere at each, as opaque as the hand's existence
    probability there; a DELETEALL first, so a hand without a forecast leaves no old path."""
    Marker = T["visualization_msgs/msg/Marker"]
    markers = [marker(ns, "forecast", 0, Marker.LINE_STRIP, action=Marker.DELETEALL)]
    for h in range(2):
        keep = np.isfinite(points_m[h]).all(axis=1)
        if keep.sum() < 2:
            continue
        points = [point(x, y, 0.0) for x, y in points_m[h][keep]]
        colours = [_colour(HAND_COLOURS[h], np.clip(p, 0.0, 1.0)) for p in existence[h][keep]]
        markers.append(marker(ns, "forecast", 2 * h, Marker.LINE_STRIP, points=points,
                              color=_colour(HAND_COLOURS[h]), scale=_scale(0.01)))  # fmt: skip
        markers.append(marker(ns, "forecast", 2 * h + 1, Marker.SPHERE_LIST, points=points,
                              colors=colours, scale=_scale(0.03)))  # fmt: skip
    return T["visualization_msgs/msg/MarkerArray"](markers=markers)


def _scale(x: float, y: float | None = None, z: float | None = None) -> Any:
    return T["geometry_msgs/msg/Vector3"](x=x, y=x if y is None else y, z=x if z is None else z)


def cell_markers(ns: int, workcell: Workcell) -> Any:
    """The table (its top at z = 0) and each workpiece as a box with its name above it."""
    Marker = T["visualization_msgs/msg/Marker"]
    table = workcell.table
    markers = [marker(ns, "table", 0, Marker.CUBE, pose=pose((0.0, 0.0, -table.height / 2)),
                      scale=_scale(table.length, table.width, table.height),
                      color=_colour((0.55, 0.45, 0.35), 0.6))]  # fmt: skip
    for i, piece in enumerate(workcell.workpieces):
        x, y = piece.position
        markers.append(marker(ns, "workpieces", i, Marker.CUBE,
                              pose=pose((x, y, piece.height / 2)),
                              scale=_scale(piece.size, piece.size, piece.height),
                              color=_colour((0.95, 0.75, 0.1), 0.9)))  # fmt: skip
        markers.append(marker(ns, "names", i, Marker.TEXT_VIEW_FACING, text=piece.name,
                              pose=pose((x, y, piece.height + 0.04)),
                              scale=_scale(0.04)))  # fmt: skip
    return T["visualization_msgs/msg/MarkerArray"](markers=markers)


# -- the robot and the frames ------------------------------------------------------------------


def joint_state(ns: int, obs: RobotObservation) -> Any:
    return T["sensor_msgs/msg/JointState"](
        header=header(ns, ""), name=list(UR_JOINT_NAMES),
        position=np.asarray(obs.q, dtype=np.float64), velocity=np.asarray(obs.qd, dtype=np.float64),
        effort=np.zeros(0),
    )  # fmt: skip


def transform(ns: int, parent: str, child: str, pose_4x4: np.ndarray) -> Any:
    """``child``'s pose in ``parent`` (a 4x4) as a TransformStamped."""
    M = np.asarray(pose_4x4, dtype=np.float64)
    w, x, y, z = quaternion(M[:3, :3])
    x0, y0, z0 = (float(v) for v in M[:3, 3])
    translation = T["geometry_msgs/msg/Vector3"](x=x0, y=y0, z=z0)
    rotation = T["geometry_msgs/msg/Quaternion"](x=x, y=y, z=z, w=w)
    return T["geometry_msgs/msg/TransformStamped"](
        header=header(ns, parent), child_frame_id=child,
        transform=T["geometry_msgs/msg/Transform"](translation=translation, rotation=rotation),
    )  # fmt: skip


def tool_transform(ns: int, obs: RobotObservation) -> Any:
    tool = transform(ns, WORLD_FRAME, TOOL_FRAME, obs.tcp_pose)
    return T["tf2_msgs/msg/TFMessage"](transforms=[tool])


def static_transforms(ns: int, workcell: Workcell) -> Any:
    """world -> base_link (the robot's mounting) and world -> camera (its optical frame)."""
    base_link = base_transform(workcell.robot) @ np.linalg.inv(BASE_IN_BASE_LINK)
    camera = Camera(workcell.camera)
    camera_pose = np.eye(4)
    camera_pose[:3, :3] = camera.R.T  # R maps world to optical coordinates
    camera_pose[:3, 3] = workcell.camera.position
    return T["tf2_msgs/msg/TFMessage"](transforms=[
        transform(ns, WORLD_FRAME, BASE_LINK_FRAME, base_link),
        transform(ns, WORLD_FRAME, CAMERA_FRAME, camera_pose),
    ])  # fmt: skip


# -- events and latencies ----------------------------------------------------------------------


def log(ns: int, kind: str, text: str) -> Any:
    """A supervisor event as ``/rosout`` carries it: the logger is the event's kind, the level
    the one the recording's Foxglove log gives it (errors and holds stand out)."""
    from .foxglove import log as foxglove_log

    level = ROS_LOG_LEVELS.get(int(foxglove_log(0.0, kind, text).level), 20)
    return T["rcl_interfaces/msg/Log"](stamp=stamp(ns), level=level, name=kind, msg=text,
                                       file="", function="", line=0)  # fmt: skip


def latency(ns: int, stage: str, seconds: float) -> Any:
    """A stage's latency as a ``/diagnostics`` status ``forehand/latency/STAGE`` whose value
    ``seconds`` is the float's repr (which reads back to the same double)."""
    value = repr(float(seconds)) if math.isfinite(seconds) else str(seconds)
    status = T["diagnostic_msgs/msg/DiagnosticStatus"](
        level=0, name=f"forehand/latency/{stage}", message="", hardware_id="forehand",
        values=[T["diagnostic_msgs/msg/KeyValue"](key="seconds", value=value)],
    )  # fmt: skip
    return T["diagnostic_msgs/msg/DiagnosticArray"](header=header(ns, ""), status=[status])
