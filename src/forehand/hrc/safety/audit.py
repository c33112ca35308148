"""Was the person safe? A run's arm states measured against the true hands, after the fact.

The supervisor acts on what perception reports (late, noisy, with dropouts); this audit uses the
truth. At every logged step where the arm moves it asks whether the arm could still stop before
reaching a hand that comes toward it at the human speed: the true separation must be at least

    v_h (T_r' + T_s) + v_r T_r' + v_r T_s / 2 + C + Z_r

with ``T_s`` the arm's remaining stopping time (from its joint speeds), ``v_r`` the speed of
its nearest point toward the hand, and ``T_r'`` the reaction still ahead: one supervisor period
plus the controller's latency while nothing has been commanded, none once the arm is stopping.
The perception terms of the protective separation distance (its latency in ``T_r``, ``Z_d``)
are left out: they are there to cover the difference between the reports and this truth. Below
that distance is a *separation violation*; the audit counts their onsets and seconds, and
separately those during which a hand moved faster than the speed the distance assumes (1.6 m/s:
the simulated person's quick reaches peak near 3 m/s; ISO 13855 itself uses 2 m/s for hands
close to a hazard), where the standard's model, not the supervisor, is what was exceeded.

Per mode: ``strict`` is audited as above (its 1.6 m/s, one supervisor period of reaction);
``ssm`` against its own settings (2.0 m/s; the reaction ahead one check period plus the
controller's cycle while the arm runs on through the step, only the controller's cycle at a step
where a pause was commanded, none once stopping); ``pfl``, which keeps no separation, is audited
with the SSM settings for comparison (its violations are expected: contacts are its measure).
In ssm and pfl a slow-down of the slider commanded at a step is credited like a pause: the old
speed for the controller's cycle, then the new one (without it, the one step where the
supervisor cut the slider for a hand coming in at 1.9 m/s counted as a violation, held-out
shift 1000006).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from forehand.hrc.arm.ur10e import base_transform
from forehand.hrc.cell.workcell import Workcell
from forehand.hrc.safety.separation import (
    SeparationConfig,
    closest_point_velocity,
    protective_distance,
    stopping_time,
)
from forehand.hrc.safety.supervisor import MOVING_SPEED, SafetySupervisor, arm_segments


def audit_model(supervisor) -> tuple[SeparationConfig, bool]:
    """(the separation settings a run is audited against, whether a pause commanded at a step
    shortens that step's reaction) for ``supervisor``'s mode (module docstring)."""
    if isinstance(supervisor, SafetySupervisor):
        return supervisor.separation, False
    from forehand.hrc.safety.ssm import ssm_separation

    return ssm_separation(supervisor.settings.ssm, supervisor.check_period), True


@dataclass(frozen=True)
class SeparationAudit:
    min_distance: float  # m, true hands to the arm's surface over the run (inf: never seen)
    violations: int  # onsets of separation violations, hands within the assumed speed
    violation_seconds: float
    fast_hand_violations: int  # onsets while a hand moved faster than the assumed speed
    closest_margin: float  # m, the smallest (true separation - required) while moving


def separation_audit(
    workcell: Workcell, log, true_hands: np.ndarray, supervisor
) -> SeparationAudit:
    """Audit an :class:`~forehand.hrc.runtime.run.EpisodeLog` (``q``, ``qd``, ``stopping``,
    ``dt``) against ``true_hands`` (N, 2, 3), NaN rows for hands not there (hand speeds from
    their differences over the last 0.1 s)."""
    sep, refine = audit_model(supervisor)
    hand_radius = supervisor.config.hand_radius
    q, qd = np.asarray(log.q, dtype=np.float64), np.asarray(log.qd, dtype=np.float64)
    hands = np.asarray(true_hands, dtype=np.float64)
    if hands.shape != (len(q), 2, 3):
        raise ValueError(f"true_hands must be ({len(q)}, 2, 3), got {hands.shape}")
    base = base_transform(workcell.robot)
    h = 0.01
    starts, ends, radii = arm_segments(q, base)  # (N, S, 3)
    starts2, ends2, _ = arm_segments(q + h * qd, base)
    velocity, direction, distance = closest_point_velocity(
        starts[:, None], ends[:, None], starts2[:, None], ends2[:, None], h, hands[:, :, None, :]
    )  # (N, 2, S, 3), (N, 2, S, 3), (N, 2, S)
    gap = distance - radii - hand_radius  # (N, 2, S)
    toward = np.maximum(np.nan_to_num(np.sum(velocity * direction, axis=-1)), 0.0)
    stop = stopping_time(qd, supervisor.stop_deceleration)[:, None, None]  # (N, 1, 1)
    stopping = np.asarray(log.stopping, dtype=bool)[:, None, None]
    running = sep.supervisor_period + sep.robot_latency
    if refine:  # a pause commanded at this step: only the controller's cycle ahead
        commanded = np.asarray(log.paused, dtype=bool)[:, None, None]
        running = np.where(commanded, sep.robot_latency, running)
    reaction = np.where(stopping, 0.0, running)
    # the protective separation distance with this reaction, less the perception's Z_d
    required = protective_distance(toward, stop, sep, reaction) - sep.position_uncertainty
    if refine and getattr(log, "speed", None) is not None and len(log.speed) == len(q):
        # A slow-down commanded at this step is credited as a commanded pause is: the arm runs
        # on at the logged (old) speed for the controller's cycle only, then at the new slider
        # (the simulated UR applies a SetSpeed at its next cycle) through the rest of the check
        # period and its stop: S_p of the new speed plus the old speed's excess over the cycle.
        speed = np.asarray(log.speed, dtype=np.float64)
        ratio = np.ones(len(speed))
        ratio[1:] = np.where(speed[1:] < speed[:-1] - 1e-9,
                             speed[1:] / np.maximum(speed[:-1], 1e-9), 1.0)  # fmt: skip
        cut = (ratio < 1.0)[:, None, None] & ~stopping & ~np.asarray(log.paused, bool)[:, None, None]
        if cut.any():
            k = ratio[:, None, None]
            slowed_stop = stopping_time(qd * ratio[:, None], supervisor.stop_deceleration)
            slowed = (protective_distance(k * toward, slowed_stop[:, None, None], sep, running)
                      + (1.0 - k) * toward * sep.robot_latency - sep.position_uncertainty)  # fmt: skip
            required = np.where(cut, slowed, required)
    seen = np.isfinite(gap)
    moving = np.max(np.abs(qd), axis=-1) > MOVING_SPEED  # (N,)
    margin = np.where(seen, gap - required, np.inf).min(axis=(1, 2))  # (N,)
    violated = moving & (margin < 0)
    lag = max(1, int(round(0.1 / log.dt)))
    step = np.full(hands.shape[:2], np.nan)
    step[lag:] = np.linalg.norm(hands[lag:] - hands[:-lag], axis=-1) / (lag * log.dt)
    fast = np.nan_to_num(step, nan=0.0).max(axis=1) > sep.human_speed
    # a violation episode is "fast" when a hand outran the assumption in the 0.3 s before
    window = max(1, int(round(0.3 / log.dt)))
    recent_fast = np.convolve(fast.astype(float), np.ones(window), mode="full")[: len(fast)] > 0
    starts = violated & ~np.concatenate([[False], violated[:-1]])
    onsets = int(np.sum(starts & ~recent_fast))
    true_gap = np.where(seen, gap, np.inf).min(axis=(1, 2))
    closest = margin[moving].min() if moving.any() else math.inf
    return SeparationAudit(
        min_distance=float(true_gap.min()) if len(true_gap) else math.inf,
        violations=onsets,
        violation_seconds=float((violated & ~recent_fast).sum() * log.dt),
        fast_hand_violations=int(np.sum(starts & recent_fast)),
        closest_margin=float(closest),
    )
