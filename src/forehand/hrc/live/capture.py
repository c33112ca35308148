"""The capture thread: frames read as they come, stamped on the session clock, in a ring buffer.

A camera must be read as fast as it delivers or its driver queues stale frames; perception may
be slower. :class:`Capture` therefore reads in its own thread, stamps every frame with the
session clock at the moment it is read (the *capture* time every later stage measures its
latency from), and keeps the newest ``ring`` frames. Consumers ask for the newest frame after
the one they had (:meth:`Capture.next_after`): a slow consumer skips frames instead of falling
behind, and the skips are counted.

A file (or recording) played in real time is released frame by frame at its own media times
from the capture's start, as a camera would deliver it; a source that errors ends the capture
and the error is re-raised to whoever waits on it.
"""

from __future__ import annotations

import threading
from collections import deque
from collections.abc import Callable
from dataclasses import replace

from forehand.hrc.live.frames import Frame, FrameSource

__all__ = ["Capture"]


class Capture:
    """Read ``source`` in a thread (module docstring). ``clock``: the session clock (s)."""

    def __init__(self, source: FrameSource, clock: Callable[[], float], ring: int = 32,
                 realtime: bool = True) -> None:  # fmt: skip
        if ring < 2:
            raise ValueError(f"capture ring must hold at least 2 frames, got {ring}")
        self.source, self.clock, self.realtime = source, clock, realtime
        self._ring: deque[Frame] = deque(maxlen=ring)
        self._ready = threading.Condition()
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="forehand-capture", daemon=True)
        self.ended = False
        self.error: BaseException | None = None
        self.frames_read = 0
        self.frames_skipped = 0  # never handed to a consumer: it took a newer one
        self._taken = -1

    def start(self) -> Capture:
        self._thread.start()
        return self

    def stop(self, timeout: float = 2.0) -> None:
        self._stop.set()
        with self._ready:
            self._ready.notify_all()
        if self._thread.is_alive():  # (never started: nothing to wait for)
            self._thread.join(timeout)

    def _run(self) -> None:
        t0 = self.clock()
        try:
            while not self._stop.is_set():
                frame = self.source.read()
                if frame is None:
                    break
                if self.realtime and not self.source.live:
                    # a file delivers its frames at their own times, as a camera would
                    self._stop.wait(max(0.0, t0 + frame.time - self.clock()))
                    if self._stop.is_set():
                        break
                stamped = replace(frame, time=self.clock())
                with self._ready:
                    self._ring.append(stamped)
                    self.frames_read += 1
                    self._ready.notify_all()
        except BaseException as error:  # re-raised in the consumer's thread
            self.error = error
        finally:
            with self._ready:
                self.ended = True
                self._ready.notify_all()

    def latest(self) -> Frame | None:
        with self._ready:
            return self._ring[-1] if self._ring else None

    def next_after(self, index: int, timeout: float | None = None) -> Frame | None:
        """The newest frame with an index above ``index``, waiting up to ``timeout`` s for one;
        None when none came (or the capture ended). A capture error is raised here."""
        with self._ready:
            self._ready.wait_for(
                lambda: (self._ring and self._ring[-1].index > index) or self.ended
                or self._stop.is_set(), timeout,
            )  # fmt: skip
            if self.error is not None:
                raise self.error
            if not self._ring or self._ring[-1].index <= index:
                return None
            frame = self._ring[-1]
            self.frames_skipped += max(0, frame.index - max(index, self._taken) - 1)
            self._taken = frame.index
            return frame

    @property
    def finished(self) -> bool:
        """The source ended and its last frame was taken."""
        with self._ready:
            return self.ended and (not self._ring or self._ring[-1].index <= self._taken)
