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
forecaster, planner, robot) may record concurrently. The messages themselves are made by
:class:`~forehand.hrc.recording.messages.SessionMessages` (outside the lock: the JPEG is the slow
part), and the same bytes go to any other sink added, such as the live Foxglove view.
"""

from __future__ import annotations

import datetime
import errno
import os
import secrets
import time
from pathlib import Path
from typing import BinaryIO

from forehand.atomic import file_exists_error
from forehand.hrc.cell.workcell import Workcell

from . import channels as ch
from .messages import Message, SessionPublisher, channel_spec
from .messages import forecast_points_m as forecast_points_m  # (it lived here)

CHUNK_BYTES = 1 << 20
FLUSH_SECONDS = 1.0


class SessionRecorder(SessionPublisher):
    """Writes one session (module docstring): a :class:`SessionPublisher` whose first sink is
    the MCAP file; more sinks (a live view) may be added with :meth:`add_sink`."""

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
        self.flush_seconds, self.overwrite = flush_seconds, overwrite
        self.file = McapFile(self.path, workcell, values, overwrite=overwrite,
                             flush_seconds=flush_seconds)  # fmt: skip
        self.temporary = self.file.temporary
        super().__init__(workcell, [self.file], jpeg_quality=jpeg_quality)

    def __enter__(self) -> SessionRecorder:
        return self

    def _name(self) -> str:
        return f"SessionRecorder({self.path})"


class McapFile:
    """The MCAP file sink: channels registered on their first message, one chunked (zstd)
    file under a temporary name, renamed into place on close (module docstring). Not
    thread-safe on its own: :class:`SessionPublisher` writes under its lock."""

    def __init__(self, path: Path, workcell: Workcell, metadata: dict[str, str], *,
                 overwrite: bool, flush_seconds: float) -> None:  # fmt: skip
        from mcap.writer import CompressionType, Writer

        self.path, self.overwrite, self.flush_seconds = path, overwrite, flush_seconds
        self.temporary, self._file = _open_temporary(path)
        self._writer = Writer(self._file, chunk_size=CHUNK_BYTES, compression=CompressionType.ZSTD)
        self._writer.start(profile="", library="forehand SessionRecorder")
        self._channels: dict[str, int] = {}
        self._closed = False
        self._last_flush = time.monotonic()
        text = workcell.to_toml()
        self._writer.add_attachment(0, 0, ch.WORKCELL_ATTACHMENT, "application/toml",
                                    text.encode("utf-8"))  # fmt: skip
        self._writer.add_metadata(ch.METADATA_NAME, metadata)
        self._file.flush()

    def write(self, message: Message) -> None:
        if self._closed:
            raise RuntimeError(f"SessionRecorder({self.path}): already closed")
        channel = self._channels.get(message.topic)
        if channel is None:
            spec = channel_spec(message.topic)
            schema = self._writer.register_schema(spec.schema_name, spec.schema_encoding,
                                                  spec.schema_data)  # fmt: skip
            channel = self._writer.register_channel(message.topic, spec.message_encoding, schema)
            self._channels[message.topic] = channel
        ns = max(0, int(round(message.time * 1e9)))
        self._writer.add_message(channel, log_time=ns, data=message.data, publish_time=ns)
        now = time.monotonic()
        if now - self._last_flush >= self.flush_seconds:
            self._writer.flush()  # the chunk in progress reaches the file: a crash keeps it
            self._last_flush = now

    def add_metadata(self, name: str, values: dict[str, str]) -> None:
        """A metadata record (strings only), such as the live view's counts at the end."""
        self._writer.add_metadata(name, _strings(name, values))

    def close(self) -> None:
        """Finish the file and rename it to ``path`` (idempotent)."""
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
    values.update(_strings("metadata", metadata or {}))
    return values


def _strings(name: str, values: dict) -> dict[str, str]:
    for key, value in values.items():
        if not isinstance(key, str) or not isinstance(value, str):
            raise ValueError(
                f"{name}[{key!r}]: MCAP metadata holds strings only, got {type(value).__name__}"
            )
    return dict(values)
