"""What a shift measures: throughput, time to finish, idle and waiting, fluency, safety.

Over the loop's run (from the robot's start, after the warm-up, to the end: the robot home after
the workload, or the shift's ``max_seconds``):

- **throughput**: inspections per minute; **time to finish**: the fixed workload done and the
  robot home (NaN when the shift ran out; ``finished`` says which);
- **robot idle**: share of time with no inspection under way (nothing released, parked,
  waiting to depart); **robot paused**: share held by the safety supervisor;
- **person idle**: share of time neither hand is on a step; **person waiting for the robot**:
  the part of it caused by the robot (holding off the arm, waiting for an inspection or for a
  workpiece to be inspected: Hoffman's functional delay, seen from the person);
- **concurrent activity**: share of time the person works while the robot works (moving to or
  serving an inspection, not paused);
- **safety stops per minute**, **time paused**, the **minimum true separation** and the
  **separation violations** of the audit (:mod:`forehand.hrc.safety.audit`, against the
  run's safety mode's assumed hand speed);
- **where the time goes** (:mod:`forehand.hrc.safety.causes`): seconds paused per cause
  (``paused_functional_s``, ``paused_distance_s``, ``paused_lost_hand_s``,
  ``paused_contact_reset_s``) and per phase (``paused_idle_s``, ``paused_moving_s``,
  ``paused_dwelling_s``), seconds moving under a reduced slider per cause
  (``slowed_distance_s``, ``slowed_reduced_speed_s``) and phase; the paused seconds per cause
  add up to the time paused (steps held times the period);
- **contacts** (PFL: protective stops after a true hand touched the moving arm) and per hour.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, fields

import numpy as np

from forehand.hrc.safety.causes import MOVING, cause_seconds
from forehand.hrc.scenario.shift import ShiftRun
from forehand.hrc.sim.worker import IDLE, WAITING, WORKING


@dataclass(frozen=True)
class ShiftMetrics:
    finished: bool
    seconds: float  # the loop's run: time to finish, or max_seconds
    time_to_finish: float  # NaN when not finished
    inspections: int
    throughput: float  # inspections per minute
    robot_idle: float  # fractions of ``seconds``
    robot_paused: float
    person_idle: float
    person_waiting: float
    concurrent: float
    stops_per_minute: float
    safety_stops: int
    paused_seconds: float
    min_separation: float  # m, true hands to the arm
    violations: int
    fast_hand_violations: int
    replans: int
    median_replan_ms: float
    # where the time goes (module docstring); defaults for rows written before these existed
    contacts: int = 0
    contacts_per_hour: float = 0.0
    paused_functional_s: float = 0.0
    paused_distance_s: float = 0.0
    paused_lost_hand_s: float = 0.0
    paused_contact_reset_s: float = 0.0
    slowed_distance_s: float = 0.0
    slowed_reduced_speed_s: float = 0.0
    paused_idle_s: float = 0.0
    paused_moving_s: float = 0.0
    paused_dwelling_s: float = 0.0
    slowed_moving_s: float = 0.0
    slowed_dwelling_s: float = 0.0
    # the shift's wall-clock seconds on the machine that ran it (NaN: not timed)
    wall_seconds: float = math.nan

    def as_dict(self) -> dict:
        return asdict(self)


CAUSE_FIELDS = tuple(f.name for f in fields(ShiftMetrics) if f.name.startswith(("paused_", "slowed_"))
                     and f.name != "paused_seconds")  # fmt: skip


def time_accounting(log) -> dict[str, float]:
    """The log's seconds per cause and phase (:func:`~forehand.hrc.safety.causes.
    cause_seconds`); zeros for a log without the per-step causes."""
    if log.cause is None or log.phase is None or log.speed is None or not len(log.times):
        return dict.fromkeys(CAUSE_FIELDS, 0.0)
    slowed = (log.speed < 1.0 - 1e-9) & (log.phase == MOVING)
    seconds = cause_seconds(log.cause, log.phase, log.paused, slowed, log.dt)
    return {name: seconds.get(name, 0.0) for name in CAUSE_FIELDS}


def shift_metrics(run: ShiftRun) -> ShiftMetrics:
    """The metrics of one run (module docstring)."""
    log, worker = run.log, run.worker
    seconds = float(log.makespan) if log.finished else float(log.times[-1] + log.dt)
    fps = worker.fps
    warm = int(round(run.warmup * fps))
    states = worker.state_array()[warm : warm + len(log.times)]
    n = len(log.times)
    if len(states) < n:  # the person was simulated to the last step only
        states = np.concatenate([states, np.full(n - len(states), IDLE, np.int8)])
    robot_working = (log.target >= 0) & ~log.paused
    inspections = len(log.visits)
    solve = [1e3 * s for s in log.solve_seconds]
    minutes = seconds / 60.0
    return ShiftMetrics(
        finished=bool(log.finished),
        seconds=seconds,
        time_to_finish=seconds if log.finished else math.nan,
        inspections=inspections,
        throughput=inspections / minutes if minutes > 0 else math.nan,
        robot_idle=float(np.mean(log.target < 0)),
        robot_paused=float(np.mean(log.paused)),
        person_idle=float(np.mean(states != WORKING)),
        person_waiting=float(np.mean(states == WAITING)),
        concurrent=float(np.mean((states == WORKING) & robot_working)),
        stops_per_minute=log.safety_stops / minutes if minutes > 0 else math.nan,
        safety_stops=int(log.safety_stops),
        paused_seconds=float(log.paused_seconds),
        min_separation=float(log.true_min_distance),
        violations=int(log.separation_violations),
        fast_hand_violations=int(log.fast_hand_violations),
        replans=len(solve),
        median_replan_ms=float(np.median(solve)) if solve else math.nan,
        contacts=int(log.contacts),
        contacts_per_hour=log.contacts / (seconds / 3600.0) if seconds > 0 else math.nan,
        **time_accounting(log),
    )
