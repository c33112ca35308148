"""Roll candidate plans forward against predicted hands, with the safety supervisor in the loop.

The sequencer's time windows say when a *service* may start; they do not say what the safety
supervisor will do to the robot on its way: an arm crossing above a hand, or arriving while a
hand is still at the workpiece, is paused, and a pause shifts everything after it. A rollout
simulates each candidate (an order, optionally a delayed departure) from the robot's present
joints in ``step`` s increments: joint moves (a smooth time scaling of the straight joint-space
path, the duration of the robot's ``movej``), services, and supervisor pauses wherever the
predicted hands come within the supervisor's distances (the arm everywhere, the target on the
final approach and during the service), resuming after ``resume_after`` s clear. All candidates
advance together (numpy over candidates), so rolling out a few dozen plans takes milliseconds.

Where the forecast says nothing (after its horizon, unknown hands) nobody is assumed to be in
the way, so a rollout is exact only as far as the forecast is; planners re-plan every period.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from forehand.hrc.safety.clearance import ArmClearance
from forehand.hrc.arm.motion import movej

HandsAt = Callable[[np.ndarray], np.ndarray]  # times (m,) -> (m, 2, 2) table points, NaN unknown


@dataclass(frozen=True)
class RolloutResult:
    """Per candidate: ``finish`` (s, back home or at the horizon's end), ``stops`` (predicted
    supervisor pauses), ``paused`` (s)."""

    finish: np.ndarray
    stops: np.ndarray
    paused: np.ndarray


def _smooth(s: np.ndarray) -> np.ndarray:
    s = np.clip(s, 0.0, 1.0)
    return s * s * (3.0 - 2.0 * s)


def rollout(
    clearance: ArmClearance,
    poses: np.ndarray,
    service: np.ndarray,
    q_now: np.ndarray,
    now: float,
    orders: Sequence[Sequence[int]],
    hands_at: HandsAt,
    delays: Sequence[float] | None = None,
    *,
    speed: float,
    acceleration: float,
    step: float = 0.1,
    max_seconds: float = 60.0,
    resume_after: float = 0.3,
    margin: float = 0.0,
) -> RolloutResult:
    """Simulate ``orders`` (workpiece indices) from joints ``q_now`` at ``now``, each after its
    ``delays`` (s, waiting where the robot is), then home. ``poses``: (n + 1, 6) home then the
    inspection poses; ``service``: (n + 1,) service seconds (index 0 unused). The robot is
    predicted to be stopped where the supervisor's margin falls below ``margin`` (m)."""
    count = len(orders)
    delays = np.zeros(count) if delays is None else np.asarray(delays, dtype=np.float64)
    # Legs per candidate: the workpieces, then home (node ids: workpiece w is node w + 1).
    legs = [[w + 1 for w in order] + [0] for order in orders]
    longest = max(len(leg) for leg in legs)
    nodes = np.array([leg + [0] * (longest - len(leg)) for leg in legs])  # (C, L)
    q_from = np.repeat(np.asarray(q_now, dtype=np.float64)[None], count, axis=0)
    leg = np.zeros(count, dtype=int)
    phase = np.zeros(count, dtype=int)  # 0 wait (delay), 1 move, 2 service, 3 done
    phase[delays <= 0] = 1
    elapsed = np.zeros(count)  # in the current phase (not counting pauses)
    duration = np.where(delays > 0, delays, 0.0)
    q = q_from.copy()
    paused = np.zeros(count, dtype=bool)
    clear_for = np.zeros(count)
    stops = np.zeros(count, dtype=int)
    paused_seconds = np.zeros(count)
    finish = np.full(count, math.nan)
    durations_cache: dict[tuple, float] = {}

    def move_duration(c: int) -> float:
        key = (tuple(np.round(q_from[c], 4)), int(nodes[c, leg[c]]))
        if key not in durations_cache:
            durations_cache[key] = movej(q_from[c], poses[key[1]], speed, acceleration).duration
        return durations_cache[key]

    for c in np.flatnonzero(phase == 1):
        duration[c] = move_duration(c)
    t = float(now)
    safety_margin = float(margin)  # m to spare: the predicted hands are not exact
    steps = int(math.ceil(max_seconds / step))
    for _ in range(steps):
        active = phase < 3
        if not active.any():
            break
        t += step
        # Where each robot is (frozen while paused), and whether the supervisor would hold it.
        moving = active & (phase == 1)
        s = np.where(duration > 0, elapsed / np.maximum(duration, 1e-9), 1.0)
        goal = poses[nodes[np.arange(count), np.minimum(leg, longest - 1)]]
        q = np.where(moving[:, None], q_from + (goal - q_from) * _smooth(s)[:, None], q)
        hands = hands_at(np.array([t]))[0]  # (2, 2)
        known = np.isfinite(hands).all(axis=1)
        danger = np.zeros(count, dtype=bool)
        working = active  # a robot waiting where it is gets stopped as well
        if known.any() and working.any():
            index = np.flatnonzero(working)
            for h in np.flatnonzero(known):
                points = np.repeat(hands[h][None], len(index), axis=0)
                margin = clearance.at_joints(q[index], points)
                target_node = nodes[index, leg[index]]
                final = (phase[index] == 2) | (s[index] > 0.7)
                for k, node in enumerate(target_node):
                    if node > 0 and final[k]:
                        margin[k] = min(margin[k], clearance.target(node - 1, hands[h][None])[0])
                danger[index] |= margin < safety_margin
        # Supervisor: pause on danger; resume after resume_after s clear.
        onset = danger & ~paused & working
        stops += onset
        paused = (paused | onset) & working
        clear_for = np.where(danger, 0.0, clear_for + step)
        release = paused & ~danger & (clear_for >= resume_after - 1e-9)
        paused &= ~release
        paused_seconds += paused * step
        run = active & ~paused
        if release.any():  # a resumed move restarts from rest at the frozen joints
            for c in np.flatnonzero(release & (phase == 1)):
                q_from[c] = q[c]
                elapsed[c] = 0.0
                duration[c] = move_duration(c)
        elapsed = np.where(run, elapsed + step, elapsed)
        # Phase changes.
        for c in np.flatnonzero(run & (elapsed >= duration - 1e-9)):
            if phase[c] == 0:  # the delay is over: set off
                phase[c], elapsed[c] = 1, 0.0
                duration[c] = move_duration(c)
            elif phase[c] == 1:
                q[c] = poses[nodes[c, leg[c]]]
                if nodes[c, leg[c]] == 0:  # home: done
                    phase[c], finish[c] = 3, t
                else:
                    phase[c], elapsed[c] = 2, 0.0
                    duration[c] = float(service[nodes[c, leg[c]]])
            elif phase[c] == 2:
                leg[c] += 1
                q_from[c] = q[c]
                phase[c], elapsed[c] = 1, 0.0
                duration[c] = move_duration(c)
    finish = np.where(np.isnan(finish), t + 1e3, finish)
    return RolloutResult(finish=finish, stops=stops, paused=paused_seconds)
