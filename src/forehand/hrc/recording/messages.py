"""Every channel's messages of a session, built once, for any number of sinks.

:class:`SessionMessages` turns the loop's objects (a frame, a hand report, a forecast, a plan,
a robot observation, a command, a supervisor event, a latency) into the :class:`Message` s of
their channels: the exact JSON channels through :mod:`~forehand.hrc.recording.codec`, the
visual ones as Foxglove protobuf through :mod:`~forehand.hrc.recording.foxglove`.
:func:`channel_spec` gives each channel's encoding and schema before any message is made, so a
live view can advertise every channel the moment it starts.

:class:`SessionPublisher` is the recorder's interface over sinks: each kind's messages are made
once and handed, in order, to every sink (anything with ``write(message)`` and ``close()``):
the MCAP file (:class:`~forehand.hrc.recording.writer.SessionRecorder` is a publisher whose
first sink is the file) and the Foxglove WebSocket view
(:class:`~forehand.hrc.live.foxglove_view.FoxgloveView`). The *latched* channels (the camera's
calibration, the cell) hold state a viewer needs whenever it joins: a sink added later gets
their newest message first.
"""

from __future__ import annotations

import functools
import json
import threading
from collections.abc import Iterable
from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np

from forehand.forecasting.forecast import HandForecast
from forehand.hrc.arm.robot import Command, RobotObservation
from forehand.hrc.cell.camera import Camera
from forehand.hrc.cell.workcell import Workcell
from forehand.hrc.perception.hands import HandReport
from forehand.hrc.planning.contract import PlanDecision, PlanningState

from . import channels as ch
from . import codec
from .images import camera_for_size, encode_jpeg


@dataclass(frozen=True)
class ChannelSpec:
    """How a channel is encoded: as MCAP's channel and schema records and Foxglove's advertise
    hold it."""

    topic: str
    message_encoding: str  # "json" or "protobuf"
    schema_name: str
    schema_encoding: str  # "jsonschema" or "protobuf"
    schema_data: bytes
    latched: bool = False  # state a viewer needs whenever it joins


@dataclass(frozen=True)
class Message:
    """One message of a channel at ``time`` (seconds on the session clock)."""

    topic: str
    time: float
    data: bytes


class Sink(Protocol):
    def write(self, message: Message) -> None: ...

    def close(self) -> None: ...


def _proto_types() -> dict[str, type]:
    from foxglove_schemas_protobuf.CameraCalibration_pb2 import CameraCalibration
    from foxglove_schemas_protobuf.CompressedImage_pb2 import CompressedImage
    from foxglove_schemas_protobuf.FrameTransform_pb2 import FrameTransform
    from foxglove_schemas_protobuf.ImageAnnotations_pb2 import ImageAnnotations
    from foxglove_schemas_protobuf.JointStates_pb2 import JointStates
    from foxglove_schemas_protobuf.Log_pb2 import Log
    from foxglove_schemas_protobuf.SceneUpdate_pb2 import SceneUpdate

    return {
        ch.CAMERA_IMAGE: CompressedImage, ch.CAMERA_CALIBRATION: CameraCalibration,
        ch.CAMERA_HANDS: ImageAnnotations, ch.CAMERA_FORECAST: ImageAnnotations,
        ch.HANDS_SCENE: SceneUpdate, ch.FORECAST_SCENE: SceneUpdate, ch.CELL_SCENE: SceneUpdate,
        ch.ROBOT_ARM: SceneUpdate, ch.ROBOT_JOINTS: JointStates, ch.ROBOT_TOOL: FrameTransform,
        ch.LOG: Log,
    }  # fmt: skip


LATCHED = frozenset({ch.CAMERA_CALIBRATION, ch.CELL_SCENE})


@functools.cache
def channel_specs() -> dict[str, ChannelSpec]:
    """Every channel a session has, topic -> its spec (exact channels first)."""
    from mcap_protobuf.schema import build_file_descriptor_set

    specs = {
        topic: ChannelSpec(topic, "json", ch.SCHEMAS[topic]["title"], "jsonschema",
                           ch.schema_bytes(topic))  # fmt: skip
        for topic in ch.EXACT_CHANNELS
    }
    for topic, kind in _proto_types().items():
        data = build_file_descriptor_set(kind).SerializeToString()
        specs[topic] = ChannelSpec(topic, "protobuf", kind.DESCRIPTOR.full_name, "protobuf", data,
                                   latched=topic in LATCHED)  # fmt: skip
    return specs


def channel_spec(topic: str) -> ChannelSpec:
    return channel_specs()[topic]


def _json(topic: str, t: float, message: dict) -> Message:
    data = json.dumps(message, allow_nan=False, separators=(",", ":")).encode("utf-8")
    return Message(topic, float(t), data)


def _proto(topic: str, t: float, message: Any) -> Message:
    return Message(topic, float(t), message.SerializeToString())


class SessionMessages:
    """Builds each kind's messages (module docstring). It remembers the camera at the newest
    frame's size, to draw hands and forecasts on the frames they belong to."""

    def __init__(self, workcell: Workcell, jpeg_quality: int = 85) -> None:
        if not isinstance(jpeg_quality, int) or not 1 <= jpeg_quality <= 100:
            raise ValueError(f"jpeg_quality must be an integer in [1, 100], got {jpeg_quality!r}")
        self.workcell, self.jpeg_quality = workcell, jpeg_quality
        self._cameras: dict[tuple[int, int], Camera] = {}
        self._camera = Camera(workcell.camera)  # the newest frame's; the workcell's until one
        self._lock = threading.Lock()  # frames (perception) and hands may come from two threads
        from forehand.hrc.arm.ur10e import base_transform

        self._base = base_transform(workcell.robot)

    def cell(self, t: float) -> list[Message]:
        from . import foxglove as fx

        return [_proto(ch.CELL_SCENE, t, fx.cell_scene(t, self.workcell))]

    def frame(self, t: float, image_rgb: np.ndarray) -> list[Message]:
        """A camera frame (H, W, 3) uint8 RGB, as JPEG; the camera's calibration first on the
        first frame of each size."""
        image = np.asarray(image_rgb)
        if image.ndim != 3 or image.shape[2] != 3 or image.dtype != np.uint8:
            raise ValueError(f"frame must be (H, W, 3) uint8 RGB, got {image.shape} {image.dtype}")
        from . import foxglove as fx

        jpeg = encode_jpeg(image, self.jpeg_quality)
        size = image.shape[:2]
        messages = []
        with self._lock:
            if size not in self._cameras:
                self._cameras[size] = camera_for_size(self.workcell.camera, size)
                messages.append(_proto(ch.CAMERA_CALIBRATION, t,
                                       fx.camera_calibration(t, self._cameras[size])))  # fmt: skip
            self._camera = self._cameras[size]
        messages.append(_proto(ch.CAMERA_IMAGE, t, fx.compressed_image(t, jpeg)))
        return messages

    def hands(self, report: HandReport) -> list[Message]:
        """A hand tracker's report (its ``time`` is the capture's): the exact report, the palms
        in 3D and on the frame."""
        from . import foxglove as fx

        t = report.time
        with self._lock:
            camera = self._camera
        pixels = camera.project(np.asarray(report.positions_m, dtype=np.float64))
        return [
            _json(ch.HAND_REPORT, t, codec.hand_report(report)),
            _proto(ch.HANDS_SCENE, t, fx.hands_scene(t, report.positions_m, report.visible)),
            _proto(ch.CAMERA_HANDS, t, fx.palm_annotations(t, pixels, report.visible)),
        ]

    def forecast(self, t: float, forecast: HandForecast) -> list[Message]:
        """A forecast made at ``t`` (its own ``t0`` is the observation's end): exact, as paths
        on the table and on the frame."""
        from . import foxglove as fx

        points = forecast_points_m(forecast, self.workcell)
        with self._lock:
            camera = self._camera
        pixels = _pixels_on(forecast, camera.size)
        return [
            _json(ch.FORECAST_DATA, t, {"time": codec.number(t),
                                        "forecast": codec.hand_forecast(forecast)}),
            _proto(ch.FORECAST_SCENE, t, fx.forecast_scene(t, points, forecast.existence)),
            _proto(ch.CAMERA_FORECAST, t, fx.forecast_annotations(t, pixels, forecast.existence)),
        ]  # fmt: skip

    def plan(self, t: float, state: PlanningState, decision: PlanDecision) -> list[Message]:
        return [_json(ch.PLAN, t, {"time": codec.number(t), "state": codec.planning_state(state),
                                   "decision": codec.plan_decision(decision)})]  # fmt: skip

    def robot(self, obs: RobotObservation) -> list[Message]:
        """The robot's observation with its events; its joints, flange and capsules."""
        from forehand.hrc.safety.supervisor import arm_segments

        from . import foxglove as fx

        t = obs.time
        starts, ends, radii = arm_segments(np.asarray(obs.q, dtype=np.float64), self._base)
        return [
            _json(ch.ROBOT_STATE, t, codec.robot_observation(obs)),
            _proto(ch.ROBOT_JOINTS, t, fx.joint_states(t, obs.q, obs.qd)),
            _proto(ch.ROBOT_TOOL, t, fx.tool_transform(t, obs.tcp_pose)),
            _proto(ch.ROBOT_ARM, t, fx.arm_scene(t, starts, ends, radii)),
        ]

    def command(self, t: float, command: Command) -> list[Message]:
        return [_json(ch.ROBOT_COMMAND, t, {"time": codec.number(t),
                                            "command": codec.command(command)})]  # fmt: skip

    def event(self, t: float, kind: str, text: str, fields: dict | None = None) -> list[Message]:
        from . import foxglove as fx

        message = {"time": codec.number(t), "kind": str(kind), "text": str(text),
                   "fields": codec.free_json(fields or {})}  # fmt: skip
        return [_json(ch.SUPERVISOR_EVENT, t, message),
                _proto(ch.LOG, t, fx.log(t, str(kind), str(text)))]  # fmt: skip

    def latency(self, t: float, stage: str, seconds: float) -> list[Message]:
        return [_json(ch.LATENCY, t, {"time": codec.number(t), "stage": str(stage),
                                      "seconds": codec.number(seconds)})]  # fmt: skip


def forecast_points_m(forecast: HandForecast, workcell: Workcell) -> np.ndarray:
    """(2, 5, 2) a forecast's key points on the table: its ``positions_m`` when it has them,
    else its pixels through the workcell's camera (at the forecast's frame size) onto z = 0."""
    if forecast.positions_m is not None:
        return np.asarray(forecast.positions_m, dtype=np.float64)
    camera = camera_for_size(workcell.camera, forecast.frame_size)
    return camera.pixel_to_plane(forecast.positions_px)[..., :2]


def _pixels_on(forecast: HandForecast, size: tuple[int, int]) -> np.ndarray:
    """The forecast's key points (2, 5, 2) in the pixels of frames of ``size`` = (H, W)
    (it was made on frames of ``forecast.frame_size``)."""
    height, width = forecast.frame_size
    scale = np.array([size[1] / width, size[0] / height])
    return np.asarray(forecast.positions_px, dtype=np.float64) * scale


class SessionPublisher:
    """The recorder's interface (module docstring): each method makes one kind's messages and
    hands them to every sink, under one lock, so the runtime's threads may publish at once.
    The cell's scene is the first message."""

    def __init__(self, workcell: Workcell, sinks: Iterable[Sink] = (), *,
                 jpeg_quality: int = 85) -> None:  # fmt: skip
        self.workcell = workcell
        self.messages = SessionMessages(workcell, jpeg_quality)
        self.jpeg_quality = jpeg_quality
        self._sinks: list[Sink] = list(sinks)
        self._latched: dict[str, Message] = {}
        self._lock = threading.Lock()
        self._closed = False
        self._publish(self.messages.cell(0.0))

    def add_sink(self, sink: Sink) -> None:
        """Hand every later message to ``sink`` too; it gets the latched channels' newest first."""
        with self._lock:
            for message in self._latched.values():
                sink.write(message)
            self._sinks.append(sink)

    @property
    def sinks(self) -> tuple[Sink, ...]:
        return tuple(self._sinks)

    # -- the kinds ---------------------------------------------------------------------------

    def frame(self, t: float, image_rgb: np.ndarray) -> None:
        """A camera frame (H, W, 3) uint8 RGB (JPEG; its calibration on each new size)."""
        self._publish(self.messages.frame(t, image_rgb))

    def hands(self, report: HandReport) -> None:
        """A hand tracker's report (its ``time`` is the capture's)."""
        self._publish(self.messages.hands(report))

    def forecast(self, t: float, forecast: HandForecast) -> None:
        """A forecast made at ``t`` (its own ``t0`` is the observation's end)."""
        self._publish(self.messages.forecast(t, forecast))

    def plan(self, t: float, state: PlanningState, decision: PlanDecision) -> None:
        """What a planner saw and decided at ``t``."""
        self._publish(self.messages.plan(t, state, decision))

    def robot(self, obs: RobotObservation) -> None:
        """The robot's observation (its ``time`` is ``t``), with its events."""
        self._publish(self.messages.robot(obs))

    def command(self, t: float, command: Command) -> None:
        """A command sent to the robot at ``t``."""
        self._publish(self.messages.command(t, command))

    def event(self, t: float, kind: str, text: str, **fields: Any) -> None:
        """A supervisor event or an error; ``fields`` (JSON-able) say more."""
        self._publish(self.messages.event(t, kind, text, fields))

    def latency(self, t: float, stage: str, seconds: float) -> None:
        """How long a stage of the loop took (or how old its input was) at ``t``."""
        self._publish(self.messages.latency(t, stage, seconds))

    # -- closing -----------------------------------------------------------------------------

    def close(self) -> None:
        """Close every sink, the later ones first (idempotent), so what a sink says of itself
        when closed (``metadata_record() -> (name, {str: str})``, the live view's counts) reaches
        an earlier sink that keeps metadata (``add_metadata``: the file) before it closes. The
        first error is raised once all are closed."""
        with self._lock:
            if self._closed:
                return
            self._closed = True
            sinks = list(reversed(self._sinks))
        first: BaseException | None = None
        records: list[tuple[str, dict[str, str]]] = []
        for sink in sinks:
            try:
                if hasattr(sink, "add_metadata"):
                    for name, values in records:
                        sink.add_metadata(name, values)
                sink.close()
                record = getattr(sink, "metadata_record", lambda: None)()
                if record is not None:
                    records.append(record)
            except BaseException as error:  # close the rest: the file matters most
                first = first or error
        if first is not None:
            raise first

    @property
    def closed(self) -> bool:
        return self._closed

    def __enter__(self) -> SessionPublisher:
        return self

    def __exit__(self, *exc_info: object) -> None:
        self.close()

    def _publish(self, messages: list[Message]) -> None:
        with self._lock:
            if self._closed:
                raise RuntimeError(f"{self._name()}: already closed")
            for message in messages:
                if message.topic in LATCHED:
                    self._latched[message.topic] = message
                for sink in self._sinks:
                    sink.write(message)

    def _name(self) -> str:
        return type(self).__name__
