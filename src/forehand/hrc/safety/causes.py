"""Where the robot's lost time goes: the cause of every paused or slowed loop step, and its phase.

Every supervisor (:func:`~forehand.hrc.safety.modes.make_supervisor`) says after each update
*why* the arm is held or slowed (``last_cause``, one of :data:`CAUSES` by index):

- ``functional``: a hand within the functional distance of the target's footprint (the target
  rule; in every mode);
- ``distance``: a seen hand too close to the arm (strict's static clearance, or the protective
  separation distance of speed and separation monitoring, held or slowed);
- ``lost_hand``: a hand no longer seen, assumed to approach from where it was last seen;
- ``contact_reset``: PFL's protective stop after a contact, the person resetting the arm;
- ``reduced_speed``: the safety configuration's speed limits (PFL's Reduced mode in the
  collaborative zone, the Stopping Time limit): slowed, never paused.

The loop records the cause and the robot's phase (:data:`PHASES`) per step
(``EpisodeLog.cause``, ``EpisodeLog.phase``); :func:`cause_seconds` turns them into seconds,
paused steps by their cause, slowed steps (running under a slider below 1) by theirs. Paused
seconds over the causes add up to the log's paused steps times the period.
"""

from __future__ import annotations

import numpy as np

CAUSES = ("none", "functional", "distance", "lost_hand", "contact_reset", "reduced_speed")
NONE, FUNCTIONAL, DISTANCE, LOST_HAND, CONTACT_RESET, REDUCED_SPEED = range(len(CAUSES))
PHASES = ("idle", "moving", "dwelling")
IDLE, MOVING, DWELLING = range(len(PHASES))

# the loop's phases (forehand.hrc.runtime.run._Loop.phase) as the accounting's
LOOP_PHASES = {"moving": MOVING, "homing": MOVING, "parking": MOVING, "dwelling": DWELLING}


def phase_code(loop_phase: str) -> int:
    """The accounting's phase of one of the loop's (idle, done and anything else: idle)."""
    return LOOP_PHASES.get(loop_phase, IDLE)


def cause_seconds(
    cause: np.ndarray, phase: np.ndarray, paused: np.ndarray, slowed: np.ndarray, dt: float
) -> dict[str, float]:
    """Seconds per cause and phase of a run's steps (each step lasting ``dt``).

    ``cause``, ``phase`` (N,) int codes, ``paused`` (N,) bool (the robot held), ``slowed`` (N,)
    bool (running below full speed). Keys: ``paused_<cause>_s`` for every cause but ``none`` and
    ``reduced_speed`` (a pause without a known cause counts as ``distance``), ``slowed_<cause>_s``
    for ``distance`` and ``reduced_speed``, ``paused_<phase>_s`` and ``slowed_<phase>_s`` for
    ``moving`` and ``dwelling`` (``idle`` too for pauses)."""
    cause = np.asarray(cause, dtype=np.int64)
    phase = np.asarray(phase, dtype=np.int64)
    paused = np.asarray(paused, dtype=bool)
    slowed = np.asarray(slowed, dtype=bool) & ~paused
    pause_cause = np.where(np.isin(cause, (NONE, REDUCED_SPEED)), DISTANCE, cause)
    out: dict[str, float] = {}
    for code in (FUNCTIONAL, DISTANCE, LOST_HAND, CONTACT_RESET):
        out[f"paused_{CAUSES[code]}_s"] = float(np.sum(paused & (pause_cause == code)) * dt)
    for code in (DISTANCE, REDUCED_SPEED):
        out[f"slowed_{CAUSES[code]}_s"] = float(np.sum(slowed & (cause == code)) * dt)
    for code in (IDLE, MOVING, DWELLING):
        out[f"paused_{PHASES[code]}_s"] = float(np.sum(paused & (phase == code)) * dt)
    for code in (MOVING, DWELLING):
        out[f"slowed_{PHASES[code]}_s"] = float(np.sum(slowed & (phase == code)) * dt)
    return out
