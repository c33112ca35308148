"""Read a session recording back: the workcell, the metadata and every kind, exactly.

:class:`SessionReader` reads the file linearly (MCAP's stream reader), so it also reads a
recording whose writer never finished (a crash leaves the temporary file of
:class:`~forehand.hrc.recording.writer.SessionRecorder` with no summary and maybe half a chunk):
everything up to the last complete record is read and ``truncated`` says the rest was lost.
Construction makes one pass that keeps every message except the camera's (small: JSON and
Foxglove scenes); :meth:`SessionReader.frames` makes another and decodes each JPEG only when
it is reached, so a long session's frames are never all in memory (a replay of a session as
a camera iterates it).

Each kind comes back in time order (stable: the order of recording among equal times); frames
come in file order, which is their recording order.
"""

from __future__ import annotations

import json
import tomllib
import weakref
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from forehand.forecasting.forecast import HandForecast
from forehand.hrc.arm.robot import Command, RobotObservation
from forehand.hrc.cell.workcell import Workcell
from forehand.hrc.perception.hands import HandReport
from forehand.hrc.planning.contract import PlanDecision, PlanningState

from . import channels as ch
from . import codec

MCAP_MAGIC = b"\x89MCAP0\r\n"


@dataclass(frozen=True)
class SessionEvent:
    """A supervisor event or error as :meth:`SessionRecorder.event` recorded it."""

    time: float
    kind: str
    text: str
    fields: dict[str, Any] = field(default_factory=dict)


@dataclass(frozen=True)
class LatencySample:
    time: float
    stage: str
    seconds: float


@dataclass(frozen=True)
class ChannelInfo:
    topic: str
    message_encoding: str  # "json" or "protobuf"
    schema_name: str  # e.g. "foxglove.CompressedImage", "forehand.HandReport"
    schema_encoding: str  # "jsonschema" or "protobuf"
    messages: int


class SessionReader:
    """A recording (module docstring). ``workcell`` and ``metadata`` are the session's."""

    def __init__(self, path: str | Path) -> None:
        self.path = Path(path)
        if not self.path.is_file():
            raise FileNotFoundError(f"{self.path}: recording not found")
        with self.path.open("rb") as handle:
            magic = handle.read(len(MCAP_MAGIC))
        if magic != MCAP_MAGIC:
            raise ValueError(f"{self.path}: not an MCAP recording (its first bytes are {magic!r})")
        self._messages: dict[str, list[bytes]] = {}
        self._frame_times: list[float] = []
        self._attachments: dict[str, bytes] = {}
        self.metadata: dict[str, str] = {}
        self.metadata_records: dict[str, dict[str, str]] = {}  # every metadata record, by name
        self._info: dict[str, list] = {}
        self._iterators: weakref.WeakSet = weakref.WeakSet()
        self.truncated = self._scan()
        self._workcell: Workcell | None = None

    # -- what the file holds ---------------------------------------------------------------

    @property
    def channels(self) -> dict[str, ChannelInfo]:
        """topic -> its encoding, schema and message count."""
        return {topic: ChannelInfo(topic, *info) for topic, info in self._info.items()}

    def has(self, channel: str) -> bool:
        if channel == ch.WORKCELL:
            return ch.WORKCELL_ATTACHMENT in self._attachments
        info = self._info.get(channel)
        return info is not None and info[3] > 0

    def require(self, *channels: str) -> None:
        """Raise ValueError naming the file and every channel in ``channels`` it lacks."""
        missing = [c for c in channels if not self.has(c)]
        if missing:
            present = sorted(t for t in self._info if self.has(t))
            if self.has(ch.WORKCELL):
                present.append(ch.WORKCELL)
            raise ValueError(
                f"{self.path}: the recording has no {', '.join(missing)} "
                f"(it has: {', '.join(present) or 'nothing'})"
            )

    @property
    def workcell(self) -> Workcell:
        """The session's workcell, from the recording's ``workcell.toml`` attachment."""
        if self._workcell is None:
            self.require(ch.WORKCELL)
            from forehand.settings import SettingsError, from_mapping

            text = self._attachments[ch.WORKCELL_ATTACHMENT].decode("utf-8")
            try:
                self._workcell = from_mapping(Workcell, tomllib.loads(text))
            except (tomllib.TOMLDecodeError, SettingsError) as error:
                raise ValueError(f"{self.path}: {ch.WORKCELL_ATTACHMENT}: {error}") from None
        return self._workcell

    # -- the kinds -----------------------------------------------------------------------------

    def frame_times(self) -> list[float]:
        """Session seconds of every camera frame, in file order (to the nanosecond)."""
        return list(self._frame_times)

    @property
    def frame_count(self) -> int:
        return len(self._frame_times)

    def frames(self, start: float | None = None, end: float | None = None
               ) -> Iterator[tuple[float, np.ndarray]]:  # fmt: skip
        """(t, (H, W, 3) uint8 RGB) of the frames with ``start <= t < end``, decoded lazily
        (each iterator holds the file open until it ends or :meth:`close`)."""
        iterator = self._frames(start, end)
        self._iterators.add(iterator)
        return iterator

    def close(self) -> None:
        """Close the files the frame iterators still hold open (idempotent)."""
        for iterator in list(self._iterators):
            iterator.close()

    def __enter__(self) -> SessionReader:
        return self

    def __exit__(self, *exc_info: object) -> None:
        self.close()

    def _frames(self, start: float | None, end: float | None
                ) -> Iterator[tuple[float, np.ndarray]]:  # fmt: skip
        from foxglove_schemas_protobuf.CompressedImage_pb2 import CompressedImage

        from .foxglove import seconds_of
        from .images import decode_jpeg

        for data in self._stream(ch.CAMERA_IMAGE):
            image = CompressedImage()
            image.ParseFromString(data)
            t = seconds_of(image.timestamp)
            if (start is not None and t < start) or (end is not None and t >= end):
                continue
            try:
                yield t, decode_jpeg(image.data)
            except ValueError as error:
                raise ValueError(f"{self.path}: frame at {t:.3f} s: {error}") from None

    def hands(self) -> list[HandReport]:
        return _by_time([codec.to_hand_report(d) for d in self._json(ch.HAND_REPORT)],
                        lambda r: r.time)  # fmt: skip

    def forecasts(self) -> list[tuple[float, HandForecast]]:
        made = [(codec.unnumber(d["time"]), codec.to_hand_forecast(d["forecast"]))
                for d in self._json(ch.FORECAST_DATA)]  # fmt: skip
        return _by_time(made, lambda x: x[0])

    def plans(self) -> list[tuple[float, PlanningState, PlanDecision]]:
        made = [(codec.unnumber(d["time"]), codec.to_planning_state(d["state"]),
                 codec.to_plan_decision(d["decision"])) for d in self._json(ch.PLAN)]  # fmt: skip
        return _by_time(made, lambda x: x[0])

    def robot_states(self) -> list[RobotObservation]:
        made = [codec.to_robot_observation(d) for d in self._json(ch.ROBOT_STATE)]
        return _by_time(made, lambda o: o.time)

    def commands(self) -> list[tuple[float, Command]]:
        made = [(codec.unnumber(d["time"]), codec.to_command(d["command"]))
                for d in self._json(ch.ROBOT_COMMAND)]  # fmt: skip
        return _by_time(made, lambda x: x[0])

    def events(self) -> list[SessionEvent]:
        made = [SessionEvent(codec.unnumber(d["time"]), d["kind"], d["text"],
                             codec.from_free_json(d.get("fields", {})))
                for d in self._json(ch.SUPERVISOR_EVENT)]  # fmt: skip
        return _by_time(made, lambda e: e.time)

    def latencies(self) -> list[LatencySample]:
        made = [LatencySample(codec.unnumber(d["time"]), d["stage"], codec.unnumber(d["seconds"]))
                for d in self._json(ch.LATENCY)]  # fmt: skip
        return _by_time(made, lambda s: s.time)

    def raw(self, topic: str) -> list[bytes]:
        """The payloads of a (non-camera) channel, in file order."""
        return list(self._messages.get(topic, []))

    def messages(self, topics: set[str] | frozenset[str]) -> Iterator[tuple[str, int, bytes]]:
        """(topic, MCAP log time in ns, payload) of every message on ``topics``, camera frames
        included, in file order, read lazily (a conversion that needs the file's own times)."""
        from mcap.records import Channel, Message

        wanted: dict[int, str] = {}
        for record in self._records():
            if isinstance(record, Channel) and record.topic in topics:
                wanted[record.id] = record.topic
            elif isinstance(record, Message) and record.channel_id in wanted:
                yield wanted[record.channel_id], record.log_time, record.data

    # -- reading ---------------------------------------------------------------------------

    def _json(self, topic: str) -> list[dict]:
        out = []
        for i, data in enumerate(self._messages.get(topic, [])):
            try:
                out.append(json.loads(data))
            except (json.JSONDecodeError, UnicodeDecodeError) as error:
                raise ValueError(f"{self.path}: {topic} message {i}: not JSON ({error})") from None
        return out

    def _records(self) -> Iterator[Any]:
        """The file's records; stops quietly where a crash cut the file (sets ``_cut``)."""
        from mcap.stream_reader import StreamReader

        self._cut = False
        with self.path.open("rb") as handle:
            records = StreamReader(handle).records
            while True:
                try:
                    record = next(records)
                except StopIteration:
                    return
                except Exception:  # noqa: BLE001 - any damage past this point: the file ends
                    self._cut = True
                    return
                yield record

    def _scan(self) -> bool:
        from mcap.records import Attachment, Channel, Message, Metadata, Schema

        schemas: dict[int, Schema] = {}
        topics: dict[int, str] = {}
        for record in self._records():
            if isinstance(record, Message):
                topic = topics.get(record.channel_id)
                if topic is None:
                    continue
                self._info[topic][3] += 1
                if topic == ch.CAMERA_IMAGE:
                    self._frame_times.append(_image_time(record.data))
                else:
                    self._messages.setdefault(topic, []).append(record.data)
            elif isinstance(record, Schema):
                schemas[record.id] = record
            elif isinstance(record, Channel) and record.id not in topics:
                topics[record.id] = record.topic
                schema = schemas.get(record.schema_id)
                self._info[record.topic] = [
                    record.message_encoding,
                    "" if schema is None else schema.name,
                    "" if schema is None else schema.encoding,
                    0,
                ]
            elif isinstance(record, Attachment):
                self._attachments[record.name] = record.data
            elif isinstance(record, Metadata):
                self.metadata_records[record.name] = dict(record.metadata)
                if record.name == ch.METADATA_NAME:
                    self.metadata = dict(record.metadata)
        return self._cut

    def _stream(self, topic: str) -> Iterator[bytes]:
        from mcap.records import Channel, Message

        wanted: set[int] = set()
        for record in self._records():
            if isinstance(record, Channel) and record.topic == topic:
                wanted.add(record.id)
            elif isinstance(record, Message) and record.channel_id in wanted:
                yield record.data


def _image_time(data: bytes) -> float:
    from foxglove_schemas_protobuf.CompressedImage_pb2 import CompressedImage

    from .foxglove import seconds_of

    image = CompressedImage()
    image.ParseFromString(data)
    return seconds_of(image.timestamp)


def _by_time(items: list, key) -> list:
    return sorted(items, key=key)  # sorted is stable: equal times keep the recording order
