"""A recorded session's hand reports as a hand source: replays the perception that ran.

``forehand run --camera session.mcap`` replays the session through the loop. Detecting the
hands again on the recorded (JPEG) frames gives slightly other positions than the run saw;
replaying the recorded reports gives the loop exactly what it had, so the plans it makes are
the recorded ones (for a run made as fast as possible, where nothing depends on the wall
clock). Report times are shifted like the frames (the first frame at 0), and then onto the
session clock: the first frame processed is taken to be the recording's first, at the time it
is processed (0 in a replay as fast as possible, which runs on the frames' own times; the
capture's start in real time, so a report keeps the age it had when it was recorded instead of
looking as old as the run's warm-up).
"""

from __future__ import annotations

import bisect
import threading
from dataclasses import replace

from forehand.hrc.perception.hands import HandReport

__all__ = ["RecordedHands"]


class RecordedHands:
    """``process(image, t)``: the newest recorded report captured at or before ``t``."""

    def __init__(self, reports: list[HandReport], t0: float = 0.0) -> None:
        shifted = sorted((replace(r, time=float(r.time) - t0) for r in reports),
                         key=lambda r: r.time)  # fmt: skip
        self._reports = shifted
        self._times = [r.time for r in shifted]
        self._lock = threading.Lock()
        self._newest = HandReport.unseen(0.0)
        self._offset: float | None = None  # session time - recording time, from the first frame

    @classmethod
    def from_recording(cls, path) -> RecordedHands:
        from forehand.hrc.recording.reader import SessionReader

        reader = SessionReader(path)
        reader.require("/camera/image", "/hands/report")
        first = next(iter(reader.frames()))[0]
        return cls(reader.hands(), t0=first)

    def process(self, image, t: float) -> HandReport:
        if self._offset is None:
            self._offset = float(t)
        i = bisect.bisect_right(self._times, t - self._offset + 1e-9) - 1
        if i < 0:
            report = HandReport.unseen(t)
        elif self._offset == 0.0:
            report = self._reports[i]
        else:
            report = replace(self._reports[i], time=self._reports[i].time + self._offset)
        with self._lock:
            self._newest = report
        return report

    def read(self, now: float) -> HandReport:
        with self._lock:
            return self._newest
