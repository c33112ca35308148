"""Where a job's wall time went: seconds per named part (render, forecast, plan, report, ...).

A :class:`TimeLedger` is handed down to the code that does each part; the code opens a part
around its work (``with ledger.part("render"): ...``). Parts nest: time spent in a part opened
inside another counts for the inner part only (frames rendered while a forecast is made are
rendering, not forecasting), so the parts never overlap and add up to at most the wall time
of the whole job; :meth:`TimeLedger.breakdown` names the rest ``other``.
"""

from __future__ import annotations

import time
from collections.abc import Iterator
from contextlib import contextmanager

OTHER = "other"


class TimeLedger:
    """Wall seconds per part; a nested part's time is its own, not its enclosing part's."""

    def __init__(self) -> None:
        self._seconds: dict[str, float] = {}
        self._nested: list[float] = []  # per open part: seconds its nested parts took

    @contextmanager
    def part(self, name: str) -> Iterator[None]:
        """Count the wall time of the ``with`` block for ``name`` (less its nested parts)."""
        started = self.start(name)
        try:
            yield
        finally:
            self.stop(started)

    def start(self, name: str) -> tuple[str, float, int]:
        """Open part ``name`` now; :meth:`stop` it with what this returns (for code that cannot
        wrap its work in :meth:`part`). Parts close in the reverse order they opened."""
        if not name or name == OTHER:
            raise ValueError(f"a part needs a name other than {OTHER!r}, got {name!r}")
        self._nested.append(0.0)
        return name, time.perf_counter(), len(self._nested)

    def stop(self, started: tuple[str, float, int]) -> None:
        """Close the part :meth:`start` opened and count its seconds."""
        name, start, depth = started
        if depth != len(self._nested):
            raise RuntimeError(f"part {name!r} stopped while a part opened inside it is open")
        elapsed = time.perf_counter() - start
        nested = self._nested.pop()
        self._seconds[name] = self._seconds.get(name, 0.0) + elapsed - nested
        if self._nested:
            self._nested[-1] += elapsed

    def add(self, name: str, seconds: float) -> None:
        """Count ``seconds`` for ``name`` measured elsewhere (a worker process's ledger)."""
        if not name or name == OTHER or not seconds >= 0:
            raise ValueError(f"add needs a part name and seconds >= 0, got {name!r}, {seconds}")
        self._seconds[name] = self._seconds.get(name, 0.0) + float(seconds)

    def totals(self) -> dict[str, float]:
        """Seconds per part counted so far."""
        return dict(self._seconds)

    def seconds(self, name: str) -> float:
        """Seconds counted for ``name`` so far (0 for a part never opened)."""
        return self._seconds.get(name, 0.0)

    def breakdown(self, total: float, order: tuple[str, ...] = ()) -> dict[str, dict[str, float]]:
        """``{part: {"seconds", "percent"}}`` of ``total`` wall seconds: the parts in ``order``
        (0 s where never opened), then any others, then ``other`` = what no part counted."""
        if not total > 0:
            raise ValueError(f"total must be positive seconds, got {total}")
        names = list(order) + sorted(set(self._seconds) - set(order))
        parts = {name: self.seconds(name) for name in names}
        parts[OTHER] = max(total - sum(parts.values()), 0.0)
        return {
            name: {"seconds": seconds, "percent": 100.0 * seconds / total}
            for name, seconds in parts.items()
        }


def format_breakdown(breakdown: dict[str, dict[str, float]], total: float) -> str:
    """One line: ``time 61 s: render 12.3 s (20 %), forecast ...``."""
    items = ", ".join(
        f"{name} {part['seconds']:.1f} s ({part['percent']:.0f} %)"
        for name, part in breakdown.items()
    )
    return f"time {total:.1f} s: {items}"
