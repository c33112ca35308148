"""The work as a cell can know it: the job board, the units the person has open and the step
each hand is on.

A real cell knows this from its work instructions and events (the person's step confirmations,
the MES, the job list); the simulation reads it off the simulated person
(:func:`work_state_from_worker`), never anything a cell could not know: not the person's drawn
durations, deviations or the units they will choose.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

from forehand.hrc.cell.workcell import Workcell

PLACES = ("none", "bin_dominant", "bin_support", "tray", "workpiece")


@dataclass(frozen=True)
class HandStep:
    """The step a hand is on: ``place`` (one of ``PLACES``), its workpiece (-1 at a bin, the
    tray or none), seconds since it started, the routine's median for it and whether the hand
    has arrived (is manipulating)."""

    place: str = "none"
    workpiece: int = -1
    elapsed: float = 0.0
    median: float = 1.0
    arrived: bool = False


@dataclass(frozen=True)
class OpenUnit:
    workpiece: int
    steps_done: int
    steps_total: int
    gated: bool  # waits for the robot's mid-unit inspection


@dataclass(frozen=True)
class WorkState:
    """What the forecaster knows of the work now (module docstring)."""

    right_handed: bool
    units_total: int
    units_done: int
    open_units: tuple[OpenUnit, ...]
    pending: tuple[int, ...]  # workpieces waiting for the robot's inspection
    hands: tuple[HandStep, HandStep]
    order: tuple[int, ...]  # the person's order through the workpieces, as estimated

    @classmethod
    def idle(cls, workpieces: int) -> WorkState:
        return cls(True, 1, 0, (), (), (HandStep(), HandStep()), tuple(range(workpieces)))


def estimated_order(orders: dict[str, tuple[int, ...]], pieces: Sequence[int]) -> tuple[int, ...]:
    """The order among ``orders`` (name -> workpiece order) that explains the most transitions
    of ``pieces`` (the workpieces of the units started, in order); the first name's order when
    none does better."""
    best, score = None, -1
    for name in sorted(orders):
        order = orders[name]
        n = len(order)
        hits = sum(order[(order.index(a) + 1) % n] == b for a, b in zip(pieces, pieces[1:]))
        if hits > score:
            best, score = order, hits
    return best if best is not None else ()


def work_state_from_worker(workcell: Workcell, worker, orders: dict) -> WorkState:
    """The :class:`WorkState` of a simulated :class:`~forehand.hrc.sim.worker.Worker` (what a
    cell would log: step starts and arrivals, the routine's medians, the job board)."""
    board = worker.board
    routine = worker.person.routine
    fps = worker.fps
    units = tuple(
        OpenUnit(u.workpiece, len(u.done), len(u.steps), bool(u.gated(board))) for u in worker.units
    )
    hands = []
    for hand in worker.hands:
        if hand.step is None or hand.unit is None or hand.record is None:
            hands.append(HandStep())
            continue
        step = hand.unit.steps[hand.step]
        name = step[0]
        where = int(step[3])
        if where >= 0:
            place = "workpiece"
        else:
            index = hand.step if hand.step < len(routine.steps) else None
            place = routine.steps[index].place if index is not None else "none"
            place = place if place in PLACES else "none"
        median = (routine.steps[hand.step].seconds * worker.person.speed
                  if hand.step < len(routine.steps) and name != "touch"
                  else worker.config.touch_seconds)  # fmt: skip
        elapsed = (worker.frame - hand.record.start) / fps
        hands.append(HandStep(place, where, elapsed, max(median, 0.1), hand.arrive_in < 0))
    started = [(u, w) for u, w, _, _ in worker.units_log] + [(u.index, u.workpiece)
                                                            for u in worker.units]  # fmt: skip
    order = estimated_order(orders, [w for _, w in sorted(started)])
    return WorkState(
        bool(worker.person.right_handed), int(board.units), int(board.units_done), units,
        tuple(int(w) for w in board.pending()), (hands[0], hands[1]), order,
    )  # fmt: skip

