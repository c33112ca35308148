"""Per-stage latencies of a live run: every sample kept, summarised as a table at the end."""

from __future__ import annotations

import threading
from collections.abc import Callable

import numpy as np

__all__ = ["LatencyLog"]

# The stages a run measures, in the order of the pipeline (a table row each).
STAGES = (
    "capture_to_report",  # capture stamp -> hand report ready (queueing + perception)
    "perception",  # the hand detector on one frame
    "forecast",  # one forecast
    "forecast_age",  # newest report used -> forecast ready
    "plan",  # one planner call (windows, DynamicVNS, rollouts)
    "loop_interval",  # start to start of loop steps: the frame period, plus any jitter
)


class LatencyLog:
    """Thread-safe samples per stage (seconds); ``sink(stage, seconds)`` sees each (a recorder)."""

    def __init__(self, sink: Callable[[str, float], None] | None = None) -> None:
        self._samples: dict[str, list[float]] = {}
        self._lock = threading.Lock()
        self.sink = sink

    def add(self, stage: str, seconds: float) -> None:
        with self._lock:
            self._samples.setdefault(stage, []).append(float(seconds))
        if self.sink is not None:
            self.sink(stage, float(seconds))

    def samples(self, stage: str) -> list[float]:
        with self._lock:
            return list(self._samples.get(stage, ()))

    def summary(self) -> list[dict]:
        """One row per stage measured: count, median, p90, p99 and max in milliseconds."""
        with self._lock:
            stages = [s for s in STAGES if s in self._samples]
            stages += sorted(s for s in self._samples if s not in STAGES)
            rows = []
            for stage in stages:
                values = np.asarray(self._samples[stage]) * 1000.0
                rows.append({
                    "stage": stage, "count": int(values.size),
                    "median_ms": float(np.median(values)),
                    "p90_ms": float(np.percentile(values, 90)),
                    "p99_ms": float(np.percentile(values, 99)), "max_ms": float(values.max()),
                })  # fmt: skip
            return rows

    def table(self) -> str:
        lines = [f"{'stage':<18} {'count':>6} {'median ms':>10} {'p90 ms':>8} {'p99 ms':>8} "
                 f"{'max ms':>8}"]  # fmt: skip
        for row in self.summary():
            lines.append(f"{row['stage']:<18} {row['count']:>6} {row['median_ms']:>10.1f} "
                         f"{row['p90_ms']:>8.1f} {row['p99_ms']:>8.1f} {row['max_ms']:>8.1f}")  # fmt: skip
        return "\n".join(lines)
