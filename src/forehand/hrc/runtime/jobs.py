"""The job stream the loop serves: workpieces released for inspection as the person works.

A real cell's job list comes from the line (a button the person presses, the MES); the
simulated person's :class:`~forehand.hrc.sim.worker.JobBoard` is one. The loop asks for the
pending workpieces at every instant, reports each finished inspection, and stops once the stream
is finished. A stream may also say when each pending piece was released (``released_at(w)``,
loop seconds) and which one the person waits for (``waiting_for()``): the planning state's job
fields (:func:`job_view`).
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


def job_view(jobs, remaining) -> tuple[tuple[float, ...], int | None]:
    """(release times of ``remaining``, the pending workpiece the person waits for) from a job
    stream that knows them (``released_at(w)``, ``waiting_for()``); ``((), None)`` for one that
    does not (the live runtime's fixed list), and a gate only while it is still remaining."""
    released = getattr(jobs, "released_at", None)
    waiting = getattr(jobs, "waiting_for", None)
    times: tuple[float, ...] = ()
    if released is not None:
        times = tuple(float(released(w)) for w in remaining)
    gate = None if waiting is None else waiting()
    if gate is not None and gate not in remaining:
        gate = None
    return times, gate
