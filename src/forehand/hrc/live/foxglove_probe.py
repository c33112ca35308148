"""A headless Foxglove WebSocket client: subscribe to every channel a server advertises, count.

What the live view's test and benchmark use to see what a viewer gets (``websockets``, in the
test extra). The protocol (Foxglove WebSocket v1): the server sends ``serverInfo`` and
``advertise`` (JSON text frames); the client sends ``subscribe`` with its own subscription ids;
each message then comes as a binary frame: opcode 0x01, the subscription id (uint32 LE), the
log time (uint64 LE ns), the payload. The SDK 0.30 speaks it under the subprotocol name
``foxglove.sdk.v1``; both names are offered.
"""

from __future__ import annotations

import asyncio
import json
import struct
import threading
import time
from dataclasses import dataclass, field

SUBPROTOCOLS = ("foxglove.sdk.v1", "foxglove.websocket.v1")
MESSAGE_DATA = 0x01


@dataclass
class Probed:
    """What the probe got: per topic the payloads and their log times (ns), and the
    advertised channels (topic -> the advertise entry)."""

    advertised: dict[str, dict] = field(default_factory=dict)
    payloads: dict[str, list[bytes]] = field(default_factory=dict)
    log_times: dict[str, list[int]] = field(default_factory=dict)
    connected_at: float | None = None  # time.monotonic() when subscribed

    def counts(self) -> dict[str, int]:
        return {topic: len(items) for topic, items in sorted(self.payloads.items())}


def probe(url: str, stop: threading.Event, connect_seconds: float = 20.0,
          ready: threading.Event | None = None) -> Probed:
    """Connect to ``url`` (retrying for ``connect_seconds``), subscribe to every channel
    (also those advertised later) and collect until ``stop`` is set or the server closes.
    ``ready`` is set once subscribed."""
    return asyncio.run(_probe(url, stop, connect_seconds, ready))


async def _probe(url: str, stop: threading.Event, connect_seconds: float,
                 ready: threading.Event | None) -> Probed:  # fmt: skip
    import websockets

    got = Probed()
    deadline = time.monotonic() + connect_seconds
    while True:
        try:
            ws = await websockets.connect(url, subprotocols=list(SUBPROTOCOLS), max_size=None)
            break
        except (OSError, websockets.InvalidHandshake):
            if time.monotonic() > deadline or stop.is_set():
                raise ConnectionError(f"{url}: no Foxglove server answered") from None
            await asyncio.sleep(0.05)
    by_subscription: dict[int, str] = {}
    try:
        while not stop.is_set():
            try:
                frame = await asyncio.wait_for(ws.recv(), 0.1)
            except asyncio.TimeoutError:
                continue
            except websockets.ConnectionClosed:
                break
            if isinstance(frame, str):
                message = json.loads(frame)
                if message.get("op") == "advertise":
                    subscriptions = []
                    for channel in message["channels"]:
                        got.advertised[channel["topic"]] = channel
                        sid = len(by_subscription) + 1
                        by_subscription[sid] = channel["topic"]
                        subscriptions.append({"id": sid, "channelId": channel["id"]})
                    await ws.send(json.dumps({"op": "subscribe", "subscriptions": subscriptions}))
                    if got.connected_at is None:
                        got.connected_at = time.monotonic()
                    if ready is not None:
                        ready.set()
                continue
            if frame[0] != MESSAGE_DATA:
                continue
            sid, log_time = struct.unpack_from("<IQ", frame, 1)
            topic = by_subscription.get(sid)
            if topic is not None:
                got.payloads.setdefault(topic, []).append(bytes(frame[13:]))
                got.log_times.setdefault(topic, []).append(log_time)
    finally:
        await ws.close()
    return got
