"""The live view: a session's channels served over the Foxglove WebSocket protocol as it runs.

``forehand run --foxglove [HOST:]PORT`` adds a :class:`FoxgloveView` to the session's
publisher (:class:`~forehand.hrc.recording.messages.SessionPublisher`): the very messages the
recording gets (the same channels, encodings and schemas; built once), served by
``foxglove-sdk``'s WebSocket server, which the Foxglove app opens as *Foxglove WebSocket* at
``ws://HOST:PORT`` (``configs/foxglove_layout.json`` lays the panels out).

The loop never waits for a viewer. :meth:`FoxgloveView.write` only appends to a bounded queue
(the oldest message is dropped when it is full, and counted per channel); one sender thread
hands the queue to the SDK every ``SEND_INTERVAL`` (20 ms), whose server keeps a bounded
backlog per client and drops a slow client's oldest messages itself (it says so in its log, "outbox ... full", which is counted as
``slow_client_notices``; the SDK does not count those messages). Every channel is advertised
at the start; a client subscribing to a latched channel (the camera's calibration, the cell)
gets its newest message again at once.

Default host 127.0.0.1: the cell is watched from this machine unless ``0.0.0.0:PORT`` (or
another address) says otherwise; PORT 0 picks a free port (:attr:`FoxgloveView.port`).
"""

from __future__ import annotations

import collections
import logging
import threading
import time
from dataclasses import dataclass, field

from forehand.hrc.recording.messages import LATCHED, Message, channel_specs

DEFAULT_HOST = "127.0.0.1"
QUEUE_MESSAGES = 2048  # about 4 s of a 15 fps session's messages (~30 a frame)
# The sender wakes this often and sends everything queued in one go, rather than on every
# message: a thread woken per message takes the GIL from the loop's thread ~30 times a step.
SEND_INTERVAL = 0.02  # s
CLIENT_BACKLOG = 1024  # the SDK's per-client outbox (its default)
METADATA_NAME = "forehand.live_view"
_SDK_SEND_LOGGER = "foxglove.websocket.connected_client.send_lossy"


class LiveViewError(ConnectionError):
    """The live view could not start (a bad address, a port in use)."""


def parse_address(text: str) -> tuple[str, int]:
    """``[HOST:]PORT`` -> (host, port); an IPv6 host in brackets (``[::1]:8765``)."""
    spec = str(text).strip()
    host, sep, port_text = spec.rpartition(":")
    if not sep:
        host = DEFAULT_HOST
    elif host.startswith("[") and host.endswith("]"):
        host = host[1:-1]
    elif ":" in host:
        raise LiveViewError(f"--foxglove {text!r}: an IPv6 host goes in brackets, [::1]:PORT")
    if sep and not host:
        raise LiveViewError(f"--foxglove {text!r}: no host before ':' (expected [HOST:]PORT)")
    if not port_text.isdigit() or not 0 <= int(port_text) <= 65535:
        raise LiveViewError(
            f"--foxglove {text!r}: the port must be a number in 0-65535 (expected [HOST:]PORT)"
        )
    return host, int(port_text)


@dataclass
class ViewCounts:
    """What the view did: messages written to it, handed to the SDK, dropped by its queue (per
    channel), and the clients and subscriptions it saw."""

    written: int = 0
    sent: int = 0
    dropped: dict[str, int] = field(default_factory=dict)
    clients: int = 0
    subscriptions: int = 0
    slow_client_notices: int = 0

    @property
    def dropped_total(self) -> int:
        return sum(self.dropped.values())

    def summary(self) -> dict:
        return {"written": self.written, "sent": self.sent, "dropped": self.dropped_total,
                "dropped_by_channel": dict(sorted(self.dropped.items())),
                "clients": self.clients, "subscriptions": self.subscriptions,
                "slow_client_notices": self.slow_client_notices}  # fmt: skip


class _SlowClientNotices(logging.Handler):
    """Counts the SDK's "outbox for client ... full" log records (a client too slow for its
    backlog: the SDK drops its oldest messages)."""

    def __init__(self, counts: ViewCounts) -> None:
        super().__init__(logging.INFO)
        self.counts = counts

    def emit(self, record: logging.LogRecord) -> None:
        if "full" in record.getMessage():
            self.counts.slow_client_notices += 1


class FoxgloveView:
    """A Foxglove WebSocket server serving the session's channels (module docstring); a sink
    of :class:`~forehand.hrc.recording.messages.SessionPublisher`."""

    def __init__(self, host: str = DEFAULT_HOST, port: int = 8765, *,
                 queue_messages: int = QUEUE_MESSAGES, client_backlog: int = CLIENT_BACKLOG,
                 send_interval: float = SEND_INTERVAL, name: str = "forehand") -> None:  # fmt: skip
        import foxglove

        if queue_messages < 1:
            raise ValueError(f"queue_messages must be >= 1, got {queue_messages}")
        self.host, self.send_interval = host, float(send_interval)
        self.counts = ViewCounts()
        self._queue: collections.deque[Message | str] = collections.deque()
        self._queue_messages = int(queue_messages)
        self._wake = threading.Condition()
        self._closing = False
        self._latched: dict[str, Message] = {}
        # Latched topics whose newest message has gone out: only those are re-sent to a new
        # subscriber (one still queued reaches it anyway: re-sending it too sent it twice).
        self._latched_sent: set[str] = set()
        self._context = foxglove.Context()  # this view's channels only, not the global ones
        self._channels = {}
        self._topic_of: dict[int, str] = {}
        for topic, spec in channel_specs().items():
            schema = foxglove.Schema(name=spec.schema_name, encoding=spec.schema_encoding,
                                     data=spec.schema_data)  # fmt: skip
            channel = foxglove.Channel(topic, schema=schema, message_encoding=spec.message_encoding,
                                       context=self._context)  # fmt: skip
            self._channels[topic] = channel
            self._topic_of[channel.id()] = topic
        self._notices = _SlowClientNotices(self.counts)
        sdk_log = logging.getLogger(_SDK_SEND_LOGGER)
        sdk_log.addHandler(self._notices)
        if sdk_log.getEffectiveLevel() > logging.INFO:
            sdk_log.setLevel(logging.INFO)  # the notice is INFO (below what Python prints)
        try:
            self._server = foxglove.start_server(
                name=name, host=host, port=port, context=self._context,
                server_listener=_listener(self), message_backlog_size=client_backlog,
            )  # fmt: skip
        except RuntimeError as error:
            sdk_log.removeHandler(self._notices)
            raise LiveViewError(_start_error(host, port, error)) from None
        self.port = int(self._server.port)
        self._sender = threading.Thread(target=self._send_loop, name="forehand-foxglove",
                                        daemon=True)  # fmt: skip
        self._sender.start()

    @property
    def address(self) -> str:
        host = f"[{self.host}]" if ":" in self.host else self.host
        return f"{host}:{self.port}"

    @property
    def url(self) -> str:
        return f"ws://{self.address}"

    # -- the sink ----------------------------------------------------------------------------

    def write(self, message: Message) -> None:
        """Queue ``message`` for the viewers; never blocks (a full queue drops its oldest)."""
        with self._wake:
            if self._closing:
                return
            self.counts.written += 1
            if message.topic in LATCHED:
                self._latched[message.topic] = message
                self._latched_sent.discard(message.topic)
            if len(self._queue) >= self._queue_messages:
                old = self._queue.popleft()
                topic = old if isinstance(old, str) else old.topic
                self.counts.dropped[topic] = self.counts.dropped.get(topic, 0) + 1
            self._queue.append(message)  # no notify: the sender comes every send_interval

    def close(self, drain_seconds: float = 2.0, linger_seconds: float = 0.3) -> None:
        """Send what is queued (for at most ``drain_seconds``), give the server
        ``linger_seconds`` to pass it on to the clients (its per-client outboxes: stopped at
        once, it drops what they hold, the run's last events), then stop it (idempotent)."""
        with self._wake:
            if self._closing:
                return
            self._closing = True
            self._wake.notify()
        self._sender.join(drain_seconds)
        with self._wake:
            for left in self._queue:  # what the drain did not reach
                topic = left if isinstance(left, str) else left.topic
                self.counts.dropped[topic] = self.counts.dropped.get(topic, 0) + 1
            self._queue.clear()
        if self.counts.clients:
            time.sleep(linger_seconds)
        self._server.stop()
        logging.getLogger(_SDK_SEND_LOGGER).removeHandler(self._notices)

    def metadata_record(self) -> tuple[str, dict[str, str]]:
        """The view's counts as an MCAP metadata record (strings), for the recording."""
        values = {key: str(value) for key, value in self.counts.summary().items()
                  if key != "dropped_by_channel"}  # fmt: skip
        values["address"] = self.address
        for topic, n in sorted(self.counts.dropped.items()):
            values[f"dropped {topic}"] = str(n)
        return METADATA_NAME, values

    # -- the sender thread -------------------------------------------------------------------

    def _resend_latched(self, topic: str) -> None:
        """A client subscribed to a latched channel: its newest message again (called from
        the SDK's thread: only queued here)."""
        with self._wake:
            if topic in self._latched_sent and not self._closing:
                self._queue.append(topic)  # a name in the queue: send that topic's newest
                self._wake.notify()

    def _send_loop(self) -> None:
        while True:
            with self._wake:
                if not self._closing:
                    self._wake.wait(self.send_interval)
                if not self._queue and self._closing:
                    return  # closing, all sent
                batch = [self._latched[i] if isinstance(i, str) else i for i in self._queue]
                self._queue.clear()
            for item in batch:
                channel = self._channels.get(item.topic)
                if channel is None:  # not a session channel (a caller's own): not served
                    continue
                channel.log(item.data, log_time=max(0, int(round(item.time * 1e9))))
                self.counts.sent += 1
                if self._latched.get(item.topic) is item:
                    with self._wake:
                        if self._latched.get(item.topic) is item:  # not replaced meanwhile
                            self._latched_sent.add(item.topic)


def _listener(view: FoxgloveView):
    from foxglove.websocket import ServerListener

    class Listener(_Listener, ServerListener):  # the SDK's no-op defaults for the rest
        pass

    return Listener(view)


class _Listener:
    """The SDK's server callbacks: counts clients and subscriptions, re-sends latched state."""

    def __init__(self, view: FoxgloveView) -> None:
        self.view = view
        self._clients: set[int] = set()

    def on_subscribe(self, client, channel) -> None:
        self.view.counts.subscriptions += 1
        if client.id not in self._clients:
            self._clients.add(client.id)
            self.view.counts.clients += 1
        topic = self.view._topic_of.get(channel.id)
        if topic in LATCHED:
            self.view._resend_latched(topic)


def _start_error(host: str, port: int, error: RuntimeError) -> str:
    text = str(error)
    where = f"--foxglove {f'[{host}]' if ':' in host else host}:{port}"
    if "in use" in text:
        return f"{where}: port {port} is in use (another viewer or server?); pick another port"
    if "lookup" in text or "not known" in text:
        return f"{where}: unknown host {host!r}"
    if "assign" in text:
        return f"{where}: {host} is not an address of this machine"
    return f"{where}: the live view could not start ({text.removeprefix('FoxgloveError: ')})"


def start_view(address: tuple[str, int], on_error=lambda: None) -> FoxgloveView:
    """The view at ``address`` (:func:`parse_address`); ``on_error()`` runs before a failure to
    start is raised (``forehand run`` closes its camera)."""
    try:
        return FoxgloveView(*address)
    except BaseException:
        on_error()
        raise


def publish_to(view: FoxgloveView, recorder, workcell):
    """The session's publisher with ``view`` as a sink: the recorder (when recording: one
    encoding for the file and the view), else a publisher for the view alone."""
    if recorder is None:
        from forehand.hrc.recording.messages import SessionPublisher

        return SessionPublisher(workcell, [view])
    recorder.add_sink(view)
    return recorder
