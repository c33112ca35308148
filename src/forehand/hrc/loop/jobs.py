"""The job stream the loop serves: workpieces released for inspection as the person works.

A real cell's job list comes from the line (a button the person presses, the MES); the
simulated person's :class:`~forehand.hrc.sim.worker.JobBoard` is one. The loop asks for the
pending workpieces at every instant, reports each finished inspection, and stops once the stream
is finished.
"""

from __future__ import annotations

from typing import Protocol


class Jobs(Protocol):
    def pending(self) -> tuple[int, ...]:
        """Workpieces released and not yet inspected, in release order."""
        ...

    def inspected(self, workpiece: int, time: float) -> None:
        """The robot finished inspecting ``workpiece`` at ``time`` (loop seconds)."""
        ...

    @property
    def finished(self) -> bool:
        """No more work will come and none is pending."""
        ...
