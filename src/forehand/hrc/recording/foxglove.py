"""The visual channels as Foxglove protobuf messages (``foxglove_schemas_protobuf``).

What Foxglove draws: the camera frame (``foxglove.CompressedImage``, JPEG) with its calibration
(``foxglove.CameraCalibration``, so the 3D panel can overlay the scene on the image), the palms
seen as spheres and each hand's forecast key points as a line strip on the table
(``foxglove.SceneUpdate`` in the ``world`` frame: REP-103, metres), the arm's joints
(``foxglove.JointStates``) and its flange pose (``foxglove.FrameTransform``), and the
supervisor's events (``foxglove.Log``). For the Image panel the palms and the forecast key
points drawn on the frame (``foxglove.ImageAnnotations``); for the 3D panel the table and the
workpieces (``/cell``, once) and the arm as the supervisor's capsules (``/robot/arm``). These
are for looking; replay reads the exact JSON channels.
"""

from __future__ import annotations

import math

import numpy as np
from foxglove_schemas_protobuf.CameraCalibration_pb2 import CameraCalibration
from foxglove_schemas_protobuf.Color_pb2 import Color
from foxglove_schemas_protobuf.CompressedImage_pb2 import CompressedImage
from foxglove_schemas_protobuf.FrameTransform_pb2 import FrameTransform
from foxglove_schemas_protobuf.ImageAnnotations_pb2 import ImageAnnotations
from foxglove_schemas_protobuf.JointStates_pb2 import JointStates
from foxglove_schemas_protobuf.LinePrimitive_pb2 import LinePrimitive
from foxglove_schemas_protobuf.Log_pb2 import Log
from foxglove_schemas_protobuf.PointsAnnotation_pb2 import PointsAnnotation
from foxglove_schemas_protobuf.SceneUpdate_pb2 import SceneUpdate
from google.protobuf.timestamp_pb2 import Timestamp

from forehand.hrc.cell.camera import Camera

from .channels import CAMERA_FRAME, TOOL_FRAME, WORLD_FRAME

HAND_COLOURS = ((0.0, 0.9, 0.9), (0.9, 0.0, 0.9))  # left cyan, right magenta (as the cue's)
PALM_DIAMETER = 0.06  # m
JOINT_NAMES = ("shoulder_pan", "shoulder_lift", "elbow", "wrist_1", "wrist_2", "wrist_3")


def timestamp(t: float) -> Timestamp:
    """A protobuf Timestamp of ``t`` session seconds, to the nanosecond (negative ones too)."""
    ns = int(round(t * 1e9))
    seconds, nanos = divmod(ns, 1_000_000_000)
    return Timestamp(seconds=seconds, nanos=nanos)


def seconds_of(stamp: Timestamp) -> float:
    return stamp.seconds + stamp.nanos * 1e-9


def compressed_image(t: float, jpeg: bytes) -> CompressedImage:
    return CompressedImage(timestamp=timestamp(t), frame_id=CAMERA_FRAME, data=jpeg,
                           format="jpeg")  # fmt: skip


def camera_calibration(t: float, camera: Camera) -> CameraCalibration:
    """The camera in ROS's convention: pixel centres at integers, so cx, cy less 0.5 here."""
    K = camera.K.copy()
    K[:2, 2] -= 0.5
    d = (
        list(camera.distortion[:5])
        if not np.any(camera.distortion[5:])
        else list(camera.distortion)
    )
    model = "plumb_bob" if len(d) == 5 else "rational_polynomial"
    P = np.concatenate([K, np.zeros((3, 1))], axis=1)
    height, width = camera.size
    return CameraCalibration(
        timestamp=timestamp(t), frame_id=CAMERA_FRAME, width=width, height=height,
        distortion_model=model, D=d, K=K.ravel().tolist(),
        R=np.eye(3).ravel().tolist(), P=P.ravel().tolist(),
    )  # fmt: skip


def _colour(rgb: tuple[float, float, float], alpha: float = 1.0) -> Color:
    return Color(r=rgb[0], g=rgb[1], b=rgb[2], a=alpha)


def hands_scene(t: float, positions_m: np.ndarray, visible: np.ndarray) -> SceneUpdate:
    """One entity ``hands`` holding a sphere per palm seen (empty when none is)."""
    update = SceneUpdate()
    entity = update.entities.add(timestamp=timestamp(t), frame_id=WORLD_FRAME, id="hands")
    for h in range(2):
        if not visible[h]:
            continue
        sphere = entity.spheres.add(color=_colour(HAND_COLOURS[h]))
        x, y, z = (float(v) for v in positions_m[h])
        sphere.pose.position.x, sphere.pose.position.y, sphere.pose.position.z = x, y, z
        sphere.pose.orientation.w = 1.0
        sphere.size.x = sphere.size.y = sphere.size.z = PALM_DIAMETER
    return update


def forecast_scene(t: float, points_m: np.ndarray, existence: np.ndarray) -> SceneUpdate:
    """One entity ``forecast``: per hand a line strip through its key points (2, 5, 2) on the
    table (z = 0) and a sphere at each, as opaque as the hand's existence probability there."""
    update = SceneUpdate()
    entity = update.entities.add(timestamp=timestamp(t), frame_id=WORLD_FRAME, id="forecast")
    for h in range(2):
        keep = np.isfinite(points_m[h]).all(axis=1)
        if keep.sum() < 2:
            continue
        line = entity.lines.add(type=LinePrimitive.LINE_STRIP, thickness=0.01,
                                color=_colour(HAND_COLOURS[h]))  # fmt: skip
        line.pose.orientation.w = 1.0
        for (x, y), p in zip(points_m[h][keep], existence[h][keep]):
            line.points.add(x=float(x), y=float(y), z=0.0)
            sphere = entity.spheres.add(color=_colour(HAND_COLOURS[h], float(np.clip(p, 0, 1))))
            sphere.pose.position.x, sphere.pose.position.y = float(x), float(y)
            sphere.pose.orientation.w = 1.0
            sphere.size.x = sphere.size.y = sphere.size.z = 0.03
    return update


def joint_states(t: float, q: np.ndarray, qd: np.ndarray) -> JointStates:
    message = JointStates(timestamp=timestamp(t))
    for name, position, velocity in zip(JOINT_NAMES, q, qd):
        message.joints.add(name=name, position=float(position), velocity=float(velocity))
    return message


def tool_transform(t: float, pose: np.ndarray) -> FrameTransform:
    """world -> flange from a (4, 4) pose."""
    w, x, y, z = quaternion(np.asarray(pose)[:3, :3])
    message = FrameTransform(timestamp=timestamp(t), parent_frame_id=WORLD_FRAME,
                             child_frame_id=TOOL_FRAME)  # fmt: skip
    message.translation.x, message.translation.y, message.translation.z = (
        float(v) for v in pose[:3, 3]
    )
    message.rotation.w, message.rotation.x = w, x
    message.rotation.y, message.rotation.z = y, z
    return message


def quaternion(R: np.ndarray) -> tuple[float, float, float, float]:
    """(w, x, y, z) of a rotation matrix, w >= 0 (Shepperd: the largest diagonal term first,
    which stays accurate near 180 degrees)."""
    trace = float(np.trace(R))
    k = int(np.argmax([trace, R[0, 0], R[1, 1], R[2, 2]]))
    if k == 0:
        s = 2.0 * math.sqrt(max(1.0 + trace, 0.0))
        q = (0.25 * s, (R[2, 1] - R[1, 2]) / s, (R[0, 2] - R[2, 0]) / s, (R[1, 0] - R[0, 1]) / s)
    else:
        i, j, m = k - 1, k % 3, (k + 1) % 3
        s = 2.0 * math.sqrt(max(1.0 + R[i, i] - R[j, j] - R[m, m], 0.0))
        v = [0.0, 0.0, 0.0]
        v[i] = 0.25 * s
        v[j] = (R[j, i] + R[i, j]) / s
        v[m] = (R[m, i] + R[i, m]) / s
        q = ((R[m, j] - R[j, m]) / s, *v)
    sign = -1.0 if q[0] < 0 else 1.0
    return tuple(float(sign * c) for c in q)  # type: ignore[return-value]


LOG_LEVELS = (("error", Log.ERROR), ("fault", Log.ERROR), ("stop", Log.WARNING),
              ("pause", Log.WARNING), ("hold", Log.WARNING))  # fmt: skip


def log(t: float, kind: str, text: str) -> Log:
    """A supervisor event for Foxglove's Log panel; errors and holds stand out by level."""
    level = next((lv for word, lv in LOG_LEVELS if word in kind.lower()), Log.INFO)
    return Log(timestamp=timestamp(t), level=level, message=text, name=kind)


# -- drawn on the camera frame ------------------------------------------------------------------


def palm_annotations(t: float, pixels: np.ndarray, visible: np.ndarray,
                     diameter: float = 16.0) -> ImageAnnotations:
    """A circle at each palm seen, at its pixel (2, 2) in the frame (empty when none is)."""
    message = ImageAnnotations()
    for h in range(2):
        u, v = (float(x) for x in pixels[h])
        if not (visible[h] and math.isfinite(u) and math.isfinite(v)):
            continue
        circle = message.circles.add(timestamp=timestamp(t), diameter=diameter, thickness=3.0,
                                     outline_color=_colour(HAND_COLOURS[h]),
                                     fill_color=_colour(HAND_COLOURS[h], 0.25))  # fmt: skip
        circle.position.x, circle.position.y = u, v
    return message


def forecast_annotations(t: float, pixels: np.ndarray, existence: np.ndarray) -> ImageAnnotations:
    """Per hand a line strip through its forecast key points (2, 5, 2) in the frame's pixels,
    and the points themselves, as opaque as the hand's existence probability there."""
    message = ImageAnnotations()
    for h in range(2):
        keep = np.isfinite(pixels[h]).all(axis=1)
        if keep.sum() < 2:
            continue
        line = message.points.add(timestamp=timestamp(t), type=PointsAnnotation.LINE_STRIP,
                                  thickness=2.0,
                                  outline_color=_colour(HAND_COLOURS[h]))  # fmt: skip
        dots = message.points.add(timestamp=timestamp(t), type=PointsAnnotation.POINTS,
                                  thickness=8.0,
                                  outline_color=_colour(HAND_COLOURS[h]))  # fmt: skip
        for (u, v), p in zip(pixels[h][keep], existence[h][keep]):
            line.points.add(x=float(u), y=float(v))
            dots.points.add(x=float(u), y=float(v))
            dots.outline_colors.append(_colour(HAND_COLOURS[h], float(np.clip(p, 0, 1))))
    return message


# -- the cell in 3D -----------------------------------------------------------------------------

TABLE_COLOUR = (0.55, 0.45, 0.35)
WORKPIECE_COLOUR = (0.95, 0.75, 0.1)
ARM_COLOUR = (0.35, 0.55, 0.85)


def cell_scene(t: float, workcell) -> SceneUpdate:
    """One entity ``cell``: the table (its top at z = 0) and each workpiece with its name."""
    update = SceneUpdate()
    entity = update.entities.add(timestamp=timestamp(t), frame_id=WORLD_FRAME, id="cell")
    table = workcell.table
    top = entity.cubes.add(color=_colour(TABLE_COLOUR, 0.6))
    top.pose.position.z = -table.height / 2
    top.pose.orientation.w = 1.0
    top.size.x, top.size.y, top.size.z = table.length, table.width, table.height
    for piece in workcell.workpieces:
        cube = entity.cubes.add(color=_colour(WORKPIECE_COLOUR, 0.9))
        cube.pose.position.x, cube.pose.position.y = (float(v) for v in piece.position)
        cube.pose.position.z = piece.height / 2
        cube.pose.orientation.w = 1.0
        cube.size.x = cube.size.y = piece.size
        cube.size.z = piece.height
        label = entity.texts.add(text=piece.name, font_size=0.04, billboard=True,
                                 color=_colour((1.0, 1.0, 1.0)))  # fmt: skip
        label.pose.position.x, label.pose.position.y = (float(v) for v in piece.position)
        label.pose.position.z = piece.height + 0.04
        label.pose.orientation.w = 1.0
    return update


def arm_scene(t: float, starts: np.ndarray, ends: np.ndarray, radii: np.ndarray) -> SceneUpdate:
    """One entity ``arm``: each capsule (7, 3) -> (7, 3) of radius (7,) as a line as thick as
    the capsule, with a sphere at each joint: what the supervisor measures distances to."""
    update = SceneUpdate()
    entity = update.entities.add(timestamp=timestamp(t), frame_id=WORLD_FRAME, id="arm")
    for start, end, radius in zip(starts, ends, radii):
        line = entity.lines.add(type=LinePrimitive.LINE_LIST, thickness=2 * float(radius),
                                color=_colour(ARM_COLOUR, 0.8))  # fmt: skip
        line.pose.orientation.w = 1.0
        for point in (start, end):
            line.points.add(x=float(point[0]), y=float(point[1]), z=float(point[2]))
        joint = entity.spheres.add(color=_colour(ARM_COLOUR, 0.8))
        joint.pose.position.x, joint.pose.position.y, joint.pose.position.z = (
            float(v) for v in start
        )
        joint.pose.orientation.w = 1.0
        joint.size.x = joint.size.y = joint.size.z = 2 * float(radius)
    return update
