"""Record a session of the cell to one MCAP file: camera, hands, forecasts, plans, the robot.

Times are seconds on the session's clock (the loop's ``now``); each message's MCAP
``log_time`` and ``publish_time`` are the same instant in nanoseconds, so the file's time 0 is
the session's start (a time before it, such as a report captured just before the start, is
written with log time 0 and keeps its exact time in its payload).

Crashes. The file is written under a temporary name next to ``path``
(``.NAME.XXXXXXXX.tmp.mcap``) and renamed to ``path`` by :meth:`SessionRecorder.close` (fsynced
first), so ``path`` never holds half a recording; if ``path`` appeared meanwhile and
``overwrite`` is off, close raises :class:`FileExistsError` and keeps the temporary file. The MCAP is
chunked (zstd) and the chunk in progress is written out at least every ``flush_seconds`` of
wall time (1 s), so after a crash the temporary file holds everything up to its last
complete chunk: :class:`~forehand.hrc.recording.reader.SessionReader` reads such a file (it
reports ``truncated``); rename it to keep it. A recorder left by an exception in a ``with``
block still closes normally: the session up to the error is what one wants to look at.

Thread safety: one lock around every write, so the runtime's threads (capture, tracker,
forecaster, planner, robot) may record concurrently.
"""

from __future__ import annotations

import datetime
import errno
import json
import os
import secrets
import threading
import time
from pathlib import Path
from typing import Any, BinaryIO

import numpy as np

from forehand.atomic import file_exists_error
from forehand.forecasting.forecast import HandForecast
from forehand.hrc.arm.robot import Command, RobotObservation
from forehand.hrc.cell.camera import Camera
from forehand.hrc.cell.workcell import Workcell
from forehand.hrc.perception.hands import HandReport
from forehand.hrc.planning.contract import PlanDecision, PlanningState

from . import channels as ch
from . import codec
from .images import camera_for_size, encode_jpeg

CHUNK_BYTES = 1 << 20
FLUSH_SECONDS = 1.0


class SessionRecorder:
    """Writes one session (module docstring). Each method records one kind on its channels."""

    def __init__(
        self,
        path: str | Path,
        workcell: Workcell,
        *,
        overwrite: bool = False,
        metadata: dict[str, str] | None = None,
        jpeg_quality: int = 85,
        flush_seconds: float = FLUSH_SECONDS,
    ) -> None:
        from mcap.writer import CompressionType, Writer

        self.path = Path(path)
        if not isinstance(jpeg_quality, int) or not 1 <= jpeg_quality <= 100:
            raise ValueError(f"jpeg_quality must be an integer in [1, 100], got {jpeg_quality!r}")
        if not flush_seconds > 0:
            raise ValueError(f"flush_seconds must be positive, got {flush_seconds}")
        values = _metadata(metadata)
        if self.path.exists() and not overwrite:
            raise file_exists_error(self.path)
        if not self.path.parent.is_dir():
            raise FileNotFoundError(f"{self.path.parent}: folder for the recording not found")
        self.workcell, self.jpeg_quality, self.flush_seconds = workcell, jpeg_quality, flush_seconds
        self._lock = threading.Lock()
        self.overwrite = overwrite
        self.temporary, self._file = _open_temporary(self.path)
        self._writer = Writer(self._file, chunk_size=CHUNK_BYTES, compression=CompressionType.ZSTD)
        self._writer.start(profile="", library="forehand SessionRecorder")
        self._channels: dict[str, int] = {}
        self._cameras: dict[tuple[int, int], Camera] = {}
        self._closed = False
        self._last_flush = time.monotonic()
        text = workcell.to_toml()
        self._writer.add_attachment(0, 0, ch.WORKCELL_ATTACHMENT, "application/toml",
                                    text.encode("utf-8"))  # fmt: skip
        self._writer.add_metadata(ch.METADATA_NAME, values)
        self._file.flush()

    # -- the kinds ---------------------------------------------------------------------------

    def frame(self, t: float, image_rgb: np.ndarray) -> None:
        """A camera frame (H, W, 3) uint8 RGB, as JPEG; the camera's calibration at its size
        on the first frame of each size."""
        image = np.asarray(image_rgb)
        if image.ndim != 3 or image.shape[2] != 3 or image.dtype != np.uint8:
            raise ValueError(f"frame must be (H, W, 3) uint8 RGB, got {image.shape} {image.dtype}")
        jpeg = encode_jpeg(image, self.jpeg_quality)  # outside the lock: the slow part
        from . import foxglove as fx

        size = image.shape[:2]
        with self._lock:
            if size not in self._cameras:
                self._cameras[size] = camera_for_size(self.workcell.camera, size)
                self._proto(ch.CAMERA_CALIBRATION, t, fx.camera_calibration(t, self._cameras[size]))
            self._proto(ch.CAMERA_IMAGE, t, fx.compressed_image(t, jpeg))

    def hands(self, report: HandReport) -> None:
        """A hand tracker's report (its ``time`` is the capture's)."""
        from . import foxglove as fx

        with self._lock:
            self._json(ch.HAND_REPORT, report.time, codec.hand_report(report))
            self._proto(ch.HANDS_SCENE, report.time,
                        fx.hands_scene(report.time, report.positions_m, report.visible))  # fmt: skip

    def forecast(self, t: float, forecast: HandForecast) -> None:
        """A forecast made at ``t`` (its own ``t0`` is the observation's end)."""
        from . import foxglove as fx

        points = forecast_points_m(forecast, self.workcell)
        with self._lock:
            self._json(ch.FORECAST_DATA, t, {"time": codec.number(t),
                                              "forecast": codec.hand_forecast(forecast)})  # fmt: skip
            self._proto(ch.FORECAST_SCENE, t, fx.forecast_scene(t, points, forecast.existence))

    def plan(self, t: float, state: PlanningState, decision: PlanDecision) -> None:
        """What a planner saw and decided at ``t``."""
        message = {"time": codec.number(t), "state": codec.planning_state(state),
                   "decision": codec.plan_decision(decision)}  # fmt: skip
        with self._lock:
            self._json(ch.PLAN, t, message)

    def robot(self, obs: RobotObservation) -> None:
        """The robot's observation (its ``time`` is ``t``), with its events."""
        from . import foxglove as fx

        with self._lock:
            self._json(ch.ROBOT_STATE, obs.time, codec.robot_observation(obs))
            self._proto(ch.ROBOT_JOINTS, obs.time, fx.joint_states(obs.time, obs.q, obs.qd))
            self._proto(ch.ROBOT_TOOL, obs.time, fx.tool_transform(obs.time, obs.tcp_pose))

    def command(self, t: float, command: Command) -> None:
        """A command sent to the robot at ``t``."""
        with self._lock:
            self._json(ch.ROBOT_COMMAND, t, {"time": codec.number(t),
                                              "command": codec.command(command)})  # fmt: skip

    def event(self, t: float, kind: str, text: str, **fields: Any) -> None:
        """A supervisor event or an error; ``fields`` (JSON-able) say more."""
        from . import foxglove as fx

        message = {"time": codec.number(t), "kind": str(kind), "text": str(text),
                   "fields": codec.free_json(fields)}  # fmt: skip
        with self._lock:
            self._json(ch.SUPERVISOR_EVENT, t, message)
            self._proto(ch.LOG, t, fx.log(t, str(kind), str(text)))

    def latency(self, t: float, stage: str, seconds: float) -> None:
        """How long a stage of the loop took (or how old its input was) at ``t``."""
        message = {"time": codec.number(t), "stage": str(stage), "seconds": codec.number(seconds)}
        with self._lock:
            self._json(ch.LATENCY, t, message)

    # -- closing -----------------------------------------------------------------------------

    def close(self) -> None:
        """Finish the file and rename it to ``path`` (idempotent)."""
        with self._lock:
            if self._closed:
                return
            self._closed = True
            try:
                self._writer.finish()
                self._file.flush()
                os.fsync(self._file.fileno())
            finally:
                self._file.close()
            _publish(self.temporary, self.path, self.overwrite)

    def __enter__(self) -> SessionRecorder:
        return self

    def __exit__(self, *exc_info: object) -> None:
        self.close()

    @property
    def closed(self) -> bool:
        return self._closed

    # -- writing (under the lock) ------------------------------------------------------------

    def _channel(self, topic: str, encoding: str, schema: tuple[str, str, bytes]) -> int:
        channel = self._channels.get(topic)
        if channel is None:
            schema_id = self._writer.register_schema(*schema)
            channel = self._writer.register_channel(topic, encoding, schema_id)
            self._channels[topic] = channel
        return channel

    def _json(self, topic: str, t: float, message: dict) -> None:
        schema = (ch.SCHEMAS[topic]["title"], "jsonschema", ch.schema_bytes(topic))
        data = json.dumps(message, allow_nan=False, separators=(",", ":")).encode("utf-8")
        self._add(self._channel(topic, "json", schema), t, data)

    def _proto(self, topic: str, t: float, message: Any) -> None:
        channel = self._channels.get(topic)
        if channel is None:
            from mcap_protobuf.schema import build_file_descriptor_set

            descriptor = type(message).DESCRIPTOR
            data = build_file_descriptor_set(type(message)).SerializeToString()
            channel = self._channel(topic, "protobuf", (descriptor.full_name, "protobuf", data))
        self._add(channel, t, message.SerializeToString())

    def _add(self, channel: int, t: float, data: bytes) -> None:
        if self._closed:
            raise RuntimeError(f"SessionRecorder({self.path}): already closed")
        ns = max(0, int(round(float(t) * 1e9)))
        self._writer.add_message(channel, log_time=ns, data=data, publish_time=ns)
        now = time.monotonic()
        if now - self._last_flush >= self.flush_seconds:
            self._writer.flush()  # the chunk in progress reaches the file: a crash keeps it
            self._last_flush = now


def _open_temporary(path: Path) -> tuple[Path, BinaryIO]:
    for _ in range(100):
        temporary = path.with_name(f".{path.name}.{secrets.token_hex(4)}.tmp{path.suffix}")
        try:
            return temporary, open(temporary, "xb")
        except FileExistsError:
            continue
    raise FileExistsError(errno.EEXIST, "no free temporary name next to the file", str(path))


def _publish(temporary: Path, path: Path, overwrite: bool) -> None:
    """Move the finished file into place; never over an existing one without ``overwrite``
    (a hard link fails atomically if ``path`` exists), and then the temporary file stays."""
    if overwrite:
        os.replace(temporary, path)
        return
    try:
        os.link(temporary, path)
    except FileExistsError:
        raise FileExistsError(
            errno.EEXIST, f"file exists; the recording is kept as {temporary}", str(path)
        ) from None
    except OSError:  # no hard links on this file system: a (racy) check instead
        if path.exists():
            raise file_exists_error(path) from None
        os.replace(temporary, path)
        return
    temporary.unlink()


def _metadata(metadata: dict[str, str] | None) -> dict[str, str]:
    from forehand import __version__

    values = {
        "forehand_version": __version__,
        "created_utc": datetime.datetime.now(datetime.UTC).isoformat(timespec="seconds"),
        "time_base": "seconds on the session clock; log_time = round(t * 1e9) ns",
    }
    for key, value in (metadata or {}).items():
        if not isinstance(key, str) or not isinstance(value, str):
            raise ValueError(
                f"metadata[{key!r}]: MCAP metadata holds strings only, got {type(value).__name__}"
            )
        values[key] = value
    return values


def forecast_points_m(forecast: HandForecast, workcell: Workcell) -> np.ndarray:
    """(2, 5, 2) a forecast's key points on the table: its ``positions_m`` when it has them,
    else its pixels through the workcell's camera (at the forecast's frame size) onto z = 0."""
    if forecast.positions_m is not None:
        return np.asarray(forecast.positions_m, dtype=np.float64)
    camera = camera_for_size(workcell.camera, forecast.frame_size)
    return camera.pixel_to_plane(forecast.positions_px)[..., :2]
