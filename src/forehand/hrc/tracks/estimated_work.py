"""The work as a cell can tell it from its hand tracks, plans and robot, known when known.

A simulated shift reads the work state off the simulated person; a real cell would know it from
its work instructions and events (the MES). Without those, :class:`WorkEstimator` estimates it
from what the live loop has seen up to now, fed in time order (``observe_report``,
``observe_plan``, ``observe_robot``). The same estimator makes the track data of a recording
(:mod:`forehand.hrc.recording.tracks_from_recording`) and feeds the live forecaster
(:mod:`forehand.hrc.live.forecast_worker`), so a forecaster fine-tuned on a cell's recordings
sees live the inputs it was trained on. At ``at(report, t)``:

- ``right_handed``: the session's ``right_handed`` metadata ("true" / "false") when given, else
  whether the right hand has spent at least as long at workpieces so far;
- ``units_total``: the ``units_total`` metadata, else the number of workpieces; ``units_done``:
  the robot's inspections finished so far (``Dwell`` finish events);
- ``pending``: the robot's remaining inspections in the newest plan (none before one);
- ``open_units``: the workpieces of each hand's newest workpiece dwell in the last
  ``OPEN_SECONDS`` s, its dwells there as the steps done, one more step to go, never gated;
- per hand its step: the place its palm is in now (a workpiece, the bin on the dominant or the
  support side, the tray; arrived), else ``none``; elapsed since it left its previous place;
  the median of its earlier steps at that kind of place (1 s before there is one);
- ``order``: the routine order (``forehand.hrc.sim.worker.sequences``) that best explains the
  order of the workpieces dwelt at so far (:func:`~forehand.hrc.tracks.work_state.estimated_order`).

Dwells come from :class:`~forehand.hrc.recording.dwell.DwellTracker`: one under way counts once
it has lasted the minimum time, one is over once the palm is elsewhere or unseen for the gap
allowed; nothing is known before a cell could know it.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from forehand.hrc.arm.robot import Dwell as DwellCommand
from forehand.hrc.arm.robot import RobotObservation
from forehand.hrc.cell.workcell import Workcell
from forehand.hrc.perception.hands import HandReport
from forehand.hrc.planning.contract import PlanningState
from forehand.hrc.recording.dwell import Dwell, DwellConfig, DwellTracker
from forehand.hrc.tracks.work_state import HandStep, OpenUnit, WorkState, estimated_order

__all__ = ["OPEN_SECONDS", "WorkEstimator"]

OPEN_SECONDS = 10.0


class WorkEstimator:
    """The work state a cell can tell from what it has seen up to now (module docstring)."""

    def __init__(self, workcell: Workcell, metadata: dict[str, str] | None = None,
                 dwell: DwellConfig | None = None) -> None:  # fmt: skip
        from forehand.hrc.sim.worker import sequences

        metadata = metadata or {}
        self.workcell = workcell
        self.tracker = DwellTracker(workcell, dwell)
        self.places = self.tracker.places
        self.orders = sequences(workcell)
        self.pending: tuple[int, ...] = ()
        self.inspections = 0
        handed = metadata.get("right_handed", "").strip().lower()
        self.right_handed = {"true": True, "false": False}.get(handed)
        units = metadata.get("units_total", "")
        self.units_total = int(units) if units.isdigit() else len(workcell.workpieces)

    def observe_report(self, report: HandReport) -> None:
        self.tracker.observe(report)

    def observe_plan(self, state: PlanningState) -> None:
        self.pending = tuple(int(w) for w in state.remaining)

    def observe_robot(self, obs: RobotObservation) -> None:
        self.inspections += sum(1 for e in obs.events
                                if e.kind == "finish" and isinstance(e.command, DwellCommand))  # fmt: skip

    def at(self, report: HandReport, t: float) -> WorkState:
        """The work state at ``t`` from everything observed so far; ``report``: the newest."""
        done = self.tracker.ended(t)
        started = self.tracker.dwells(t)
        right = self._right_handed(done)
        pending = self.pending
        units_done = min(self.inspections, self.units_total)
        hands = tuple(self._step(report, h, t, done, right) for h in (0, 1))
        pieces = [d.workpiece for d in started if d.place == "workpiece"]
        pieces = [w for i, w in enumerate(pieces) if i == 0 or pieces[i - 1] != w]
        order = estimated_order(self.orders, pieces)
        return WorkState(right, self.units_total, units_done, self._open(started, t),
                         tuple(int(w) for w in pending), hands, order)  # fmt: skip

    def _right_handed(self, done: Sequence[Dwell]) -> bool:
        if self.right_handed is not None:
            return self.right_handed
        seconds = [sum(d.seconds for d in done if d.hand == h and d.place == "workpiece")
                   for h in (0, 1)]  # fmt: skip
        return seconds[1] >= seconds[0]

    def _open(self, started: Sequence[Dwell], t: float) -> tuple[OpenUnit, ...]:
        units: list[OpenUnit] = []
        for h in (0, 1):
            mine = [d for d in started if d.hand == h and d.place == "workpiece"]
            if not mine or t - min(mine[-1].end, t) > OPEN_SECONDS:
                continue
            w = mine[-1].workpiece
            if any(u.workpiece == w for u in units):
                continue
            steps = sum(1 for d in started if d.place == "workpiece" and d.workpiece == w
                        and t - d.start <= OPEN_SECONDS * 3)  # fmt: skip
            units.append(OpenUnit(w, steps, steps + 1, False))
        return tuple(units)

    def _step(self, report: HandReport, h: int, t: float, done: Sequence[Dwell],
              right: bool) -> HandStep:  # fmt: skip
        mine = [d for d in done if d.hand == h]
        left_at = mine[-1].end if mine else -math.inf
        elapsed = t - left_at if math.isfinite(left_at) else 0.0
        here = self.places.where(report.positions_m[h, :2]) if report.visible[h] else None
        if here is None:
            return HandStep("none", -1, max(elapsed, 0.0), 1.0, False)
        place, workpiece = here
        place = _routine_place(place, right)
        steps = [b.end - a.end for a, b in zip(mine, mine[1:])
                 if _routine_place(b.place, right) == place]  # fmt: skip
        median = float(np.median(steps)) if steps else 1.0
        return HandStep(place, workpiece, max(elapsed, 0.0), max(median, 0.1), True)


def _routine_place(place: str, right_handed: bool) -> str:
    """A dwell's place in the routine's words: the bin on the dominant hand's side is
    ``bin_dominant`` (whichever hand reaches into it)."""
    if place in ("workpiece", "tray"):
        return place
    dominant_bin = "bin_right" if right_handed else "bin_left"
    return "bin_dominant" if place == dominant_bin else "bin_support"
