"""A session recording as a ROS 2 bag of standard messages (``forehand recording export --ros2``).

What goes where (one bag message per recorded message; see :mod:`.ros2_messages` for frames):

=============================  ======================================  ========================
bag topic                      type                                    from the recording
=============================  ======================================  ========================
``/camera/image/compressed``   ``sensor_msgs/msg/CompressedImage``     ``/camera/image``
``/camera/camera_info``        ``sensor_msgs/msg/CameraInfo``          ``/camera/calibration``,
                                                                       one per frame
``/hands/left``, ``/right``    ``geometry_msgs/msg/PoseArray``         ``/hands/report``
``/forecast/markers``          ``visualization_msgs/msg/MarkerArray``  ``/forecast/data``
``/joint_states``              ``sensor_msgs/msg/JointState``          ``/robot/state``
``/tf``                        ``tf2_msgs/msg/TFMessage``              ``/robot/state`` (tool)
``/tf_static``                 ``tf2_msgs/msg/TFMessage``              the workcell, once
``/cell/markers``              ``visualization_msgs/msg/MarkerArray``  the workcell, once
``/rosout``                    ``rcl_interfaces/msg/Log``              ``/supervisor/event``
``/diagnostics``               ``diagnostic_msgs/msg/DiagnosticArray`` ``/latency``
=============================  ======================================  ========================

The recording's Foxglove channels (``/hands``, ``/forecast``, ``/robot/joints``, ``/robot/tool``,
``/log`` and the other drawings) draw the moments of the exact channels above, which are what
the bag is made from, and are not converted. Not exported, having no standard message:
``/plan``, ``/robot/command``, a hand's confidence, a forecast's pixels, uncertainty, contact
probability and workpiece occupancy, an event's fields, and any channel this module does not
know (:class:`BagExport` lists them). The workcell's TOML and the session's metadata go
into the bag's ``custom_data`` (``forehand.workcell``, ``forehand.session``).

Times. Each bag message's time is its MCAP log time (session seconds in nanoseconds, the file's
time 0 the session's start), and its header stamp is the same instant, so ``ros2 bag play
--clock`` with ``use_sim_time`` replays the session's own clock. (A payload time before the
start, logged at 0, is stamped 0 too: ROS times are never negative.)

Format. rosbag2 metadata version 8 (Humble's reader reads it: it takes each topic's QoS as a
string, which version 9 no longer writes) in ``sqlite3`` storage by default, the storage
every ROS 2 distribution plays out of the box (Humble's default; Jazzy's default is ``mcap``,
which Humble plays only with ``ros-humble-rosbag2-storage-mcap``). ``/tf_static``,
``/cell/markers`` and ``/rosout`` are offered transient-local, as their live publishers are,
so late subscribers (tf2, RViz, rqt_console) still get them.

The bag is written in a temporary folder next to ``out`` and renamed into place when complete.
"""

from __future__ import annotations

import errno
import json
import shutil
import tempfile
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path

from rosbags.interfaces import (
    Qos,
    QosDurability,
    QosHistory,
    QosLiveliness,
    QosReliability,
    QosTime,
)
from rosbags.rosbag2 import StoragePlugin, Writer

from . import channels as ch
from . import codec
from . import ros2_messages as rm
from .reader import SessionReader
from .writer import forecast_points_m

STORAGES = ("sqlite3", "mcap")
BAG_VERSION = 8

IMAGE = "/camera/image/compressed"
CAMERA_INFO = "/camera/camera_info"
HANDS = ("/hands/left", "/hands/right")
FORECAST = "/forecast/markers"
JOINT_STATES = "/joint_states"
TF = "/tf"
TF_STATIC = "/tf_static"
CELL = "/cell/markers"
ROSOUT = "/rosout"
DIAGNOSTICS = "/diagnostics"

# the recording's channels the bag is made from (its Foxglove scenes draw the same data)
SOURCES = (ch.CAMERA_IMAGE, ch.CAMERA_CALIBRATION, ch.HAND_REPORT, ch.FORECAST_DATA,
           ch.ROBOT_STATE, ch.SUPERVISOR_EVENT, ch.LATENCY)  # fmt: skip
_ZERO = QosTime(sec=0, nsec=0)
LATCHED = Qos(QosHistory.KEEP_LAST, 1, QosReliability.RELIABLE, QosDurability.TRANSIENT_LOCAL,
              _ZERO, _ZERO, QosLiveliness.AUTOMATIC, _ZERO, False)  # fmt: skip
LATCHED_TOPICS = (TF_STATIC, CELL, ROSOUT)


@dataclass(frozen=True)
class BagExport:
    """What :func:`export_ros2_bag` wrote."""

    path: Path
    storage: str
    messages: dict[str, int]  # bag topic -> messages, in the order the topics first appear
    not_exported: tuple[str, ...]  # the recording's data channels with no standard message
    drawings: tuple[str, ...]  # its Foxglove-only channels, drawn from data exported or not
    truncated: bool  # the recording ended early (a crash): everything up to the cut is in


def export_ros2_bag(recording: str | Path, out: str | Path, *, storage: str = "sqlite3",
                    overwrite: bool = False) -> BagExport:  # fmt: skip
    """Write the session ``recording`` (.mcap) as the ROS 2 bag folder ``out`` (module
    docstring). An existing ``out`` is replaced only with ``overwrite``, and only when it is a
    ROS 2 bag (it holds ``metadata.yaml``) or an empty folder."""
    if storage not in STORAGES:
        raise ValueError(f"storage must be one of {', '.join(STORAGES)}, got {storage!r}")
    reader = SessionReader(recording)
    _check_channels(reader)
    workcell = reader.workcell
    out = Path(out)
    with _staged_folder(out, overwrite) as staged:
        writer = Writer(staged, version=BAG_VERSION, storage_plugin=StoragePlugin[storage.upper()])
        writer.set_custom_data("forehand.workcell", workcell.to_toml())
        writer.set_custom_data("forehand.session", json.dumps(reader.metadata, sort_keys=True))
        with writer:
            bag = _Bag(writer)
            bag.write(TF_STATIC, 0, rm.static_transforms(0, workcell))
            bag.write(CELL, 0, rm.cell_markers(0, workcell))
            _convert(reader, workcell, bag)
    left = [info for c, info in reader.channels.items() if reader.has(c) and c not in SOURCES]
    drawings = tuple(i.topic for i in left if i.schema_name.startswith("foxglove."))
    skipped = tuple(i.topic for i in left if i.topic not in drawings)
    return BagExport(out, storage, dict(bag.counts), skipped, drawings, reader.truncated)


def _check_channels(reader: SessionReader) -> None:
    """Refuse a recording that is not a forehand session or lacks what a frame's camera_info
    is made from, naming the missing channel."""
    reader.require(ch.WORKCELL)
    if not any(reader.has(c) for c in SOURCES):
        raise ValueError(f"{reader.path}: the recording has none of the channels a ROS 2 bag is "
                         f"made from ({', '.join(SOURCES)})")  # fmt: skip
    if reader.has(ch.CAMERA_IMAGE) and not reader.has(ch.CAMERA_CALIBRATION):
        raise ValueError(f"{reader.path}: the recording has camera frames but no "
                         f"{ch.CAMERA_CALIBRATION} (each frame's camera_info is made "
                         "from it)")  # fmt: skip


class _Bag:
    """The writer's connections, made when a topic's first message comes."""

    def __init__(self, writer: Writer) -> None:
        self.writer = writer
        self.connections: dict = {}
        self.counts: dict[str, int] = {}

    def write(self, topic: str, ns: int, message) -> None:
        connection = self.connections.get(topic)
        if connection is None:
            qos = [LATCHED] if topic in LATCHED_TOPICS else []
            connection = self.writer.add_connection(topic, message.__msgtype__,
                                                    typestore=rm.TYPESTORE,
                                                    offered_qos_profiles=qos)  # fmt: skip
            self.connections[topic] = connection
            self.counts[topic] = 0
        self.writer.write(connection, ns, rm.serialize(message))
        self.counts[topic] += 1


def _convert(reader: SessionReader, workcell, bag: _Bag) -> None:
    from foxglove_schemas_protobuf.CameraCalibration_pb2 import CameraCalibration
    from foxglove_schemas_protobuf.CompressedImage_pb2 import CompressedImage
    from google.protobuf.message import DecodeError

    calibrations: dict[tuple[int, int], CameraCalibration] = {}
    index: dict[str, int] = {}
    for topic, ns, data in reader.messages(set(SOURCES)):
        i = index[topic] = index.get(topic, -1) + 1
        try:
            if topic == ch.CAMERA_CALIBRATION:
                calibration = CameraCalibration.FromString(data)
                calibrations[(calibration.height, calibration.width)] = calibration
            elif topic == ch.CAMERA_IMAGE:
                image = CompressedImage.FromString(data)
                calibration = _calibration_of(image, calibrations)
                bag.write(IMAGE, ns, rm.compressed_image(ns, image.data, image.format))
                bag.write(CAMERA_INFO, ns, rm.camera_info(ns, calibration))
            elif topic == ch.HAND_REPORT:
                report = codec.to_hand_report(json.loads(data))
                for hand_topic, poses in zip(HANDS, rm.hand_poses(ns, report)):
                    bag.write(hand_topic, ns, poses)
            elif topic == ch.FORECAST_DATA:
                forecast = codec.to_hand_forecast(json.loads(data)["forecast"])
                points = forecast_points_m(forecast, workcell)
                bag.write(FORECAST, ns, rm.forecast_markers(ns, points, forecast.existence))
            elif topic == ch.ROBOT_STATE:
                obs = codec.to_robot_observation(json.loads(data))
                bag.write(JOINT_STATES, ns, rm.joint_state(ns, obs))
                bag.write(TF, ns, rm.tool_transform(ns, obs))
            elif topic == ch.SUPERVISOR_EVENT:
                event = json.loads(data)
                bag.write(ROSOUT, ns, rm.log(ns, str(event["kind"]), str(event["text"])))
            elif topic == ch.LATENCY:
                sample = json.loads(data)
                seconds = codec.unnumber(sample["seconds"])
                bag.write(DIAGNOSTICS, ns, rm.latency(ns, str(sample["stage"]), seconds))
        except (ValueError, KeyError, TypeError, IndexError, DecodeError) as error:
            raise ValueError(f"{reader.path}: {topic} message {i}: {error}") from None


def _calibration_of(image, calibrations: dict) -> object:
    """The calibration recorded for the frame's size (read from its JPEG header)."""
    if not calibrations:
        raise ValueError(f"a frame comes before any {ch.CAMERA_CALIBRATION}")
    if image.format.lower() not in ("jpeg", "jpg") and len(calibrations) == 1:
        return next(iter(calibrations.values()))
    size = jpeg_size(image.data)
    if size not in calibrations:
        known = ", ".join(f"{w}x{h}" for h, w in calibrations)
        raise ValueError(f"no {ch.CAMERA_CALIBRATION} for a {size[1]}x{size[0]} frame "
                         f"(recorded for {known})")  # fmt: skip
    return calibrations[size]


def jpeg_size(data: bytes) -> tuple[int, int]:
    """(height, width) of a JPEG from its frame header (SOFn), without decoding the image."""
    if data[:2] != b"\xff\xd8":
        raise ValueError("a frame is not a JPEG image")
    i = 2
    while i + 9 <= len(data):
        if data[i] != 0xFF:
            break
        marker = data[i + 1]
        if marker == 0xFF or marker == 0x01 or 0xD0 <= marker <= 0xD8:  # fill, no length
            i += 1 if marker == 0xFF else 2
            continue
        if 0xC0 <= marker <= 0xCF and marker not in (0xC4, 0xC8, 0xCC):  # SOF0..SOF15
            height, width = data[i + 5 : i + 7], data[i + 7 : i + 9]
            return int.from_bytes(height, "big"), int.from_bytes(width, "big")
        i += 2 + int.from_bytes(data[i + 2 : i + 4], "big")
    raise ValueError("a frame's JPEG has no frame header")


# -- the folder ----------------------------------------------------------------------------------


@contextmanager
def _staged_folder(out: Path, overwrite: bool) -> Iterator[Path]:
    """Yield a path (not yet there) to write the bag to, in a temporary folder next to ``out``;
    on success the bag becomes ``out``; on failure nothing of it is left."""
    if not out.parent.is_dir():
        raise FileNotFoundError(f"{out.parent}: folder for the bag not found")
    _refuse(out, overwrite)
    stage = Path(tempfile.mkdtemp(prefix=f".{out.name}.", suffix=".tmp", dir=out.parent))
    try:
        bag = stage / out.name  # the bag's files are named after its folder
        yield bag
        if out.exists() or out.is_symlink():
            _refuse(out, overwrite)  # (again: it may have appeared meanwhile)
            out.rename(stage / "replaced")  # removed with the stage below
        try:
            bag.rename(out)
        except OSError as error:  # it appeared at the last moment
            raise FileExistsError(errno.EEXIST, f"exists ({error.strerror})", str(out)) from None
    finally:
        shutil.rmtree(stage, ignore_errors=True)


def _refuse(out: Path, overwrite: bool) -> None:
    """FileExistsError unless ``out`` is free, or ``overwrite`` and a bag or an empty folder."""
    if not (out.exists() or out.is_symlink()):
        return
    if not overwrite:
        raise FileExistsError(errno.EEXIST, "exists; a bag is never written over it without "
                              "--overwrite (overwrite=True)", str(out))  # fmt: skip
    if out.is_symlink() or not out.is_dir():
        raise FileExistsError(errno.EEXIST, "exists and is not a ROS 2 bag folder; not "
                              "replaced even with --overwrite", str(out))  # fmt: skip
    if not (out / "metadata.yaml").is_file() and any(out.iterdir()):
        raise FileExistsError(errno.EEXIST, "is a folder that is not a ROS 2 bag (no "
                              "metadata.yaml); not replaced even with --overwrite",
                              str(out))  # fmt: skip
