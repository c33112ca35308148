"""Roll candidate plans forward against predicted hands, with the safety supervisor in the loop.

The sequencer's time windows say when a *service* may start; they do not say what the safety
supervisor will do to the robot on its way: an arm crossing above a hand, or arriving while a
hand is still at the workpiece, is paused, and a pause shifts everything after it. A rollout
simulates each candidate (an order, optionally a delayed departure) from the robot's present
joints: a wait (the delay), then per workpiece a joint move (a smooth time scaling of the
straight joint-space path, lasting as long as the robot's ``movej``) and the service, then the
move home. The supervisor is sampled every ``step`` s: the robot is paused wherever a predicted
hand comes within the supervisor's distances (the arm everywhere, the target on the final
approach, i.e. the last 30 % of the move, and during the service) and resumes after
``resume_after`` s clear; a resumed move restarts from rest at the joints where it stopped, a
paused service or wait resumes where it was (a wait ends no earlier than planned).

Fast by construction:

* the hands are only known up to the forecast's ``horizon``; beyond it nobody is in the way, so
  the rest of every tour is exact arithmetic: the remaining moves' ``movej`` times plus the
  services, as in the robot's travel-time matrix;
* every candidate's schedule is a row of segment end times (all move durations are computed at
  once, :func:`~forehand.hrc.planning.moves.movej_durations`); the poses of all candidates at all
  sample times, and the supervisor's margins there, are evaluated in one batch
  (:meth:`~forehand.hrc.safety.clearance.ArmClearance.arm_margins`); a predicted pause shifts
  the rest of its row, and the next round re-evaluates only the candidates that were paused,
  from their resume on. The rounds are as many as the most-paused candidate has pauses.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from forehand.hrc.planning.moves import movej_durations
from forehand.hrc.safety.clearance import ArmClearance

HandsAt = Callable[[np.ndarray], np.ndarray]  # times (m,) -> (m, H, 2) table points, NaN unknown

WAIT, MOVE, SERVE = 0, 1, 2
FINAL_APPROACH = 0.7  # fraction of a move after which the supervisor's target check applies


@dataclass(frozen=True)
class RolloutResult:
    """Per candidate: ``finish`` (s, back home), ``stops`` (predicted supervisor pauses) and
    ``paused`` (s)."""

    finish: np.ndarray
    stops: np.ndarray
    paused: np.ndarray


def _smooth(s: np.ndarray) -> np.ndarray:
    s = np.clip(s, 0.0, 1.0)
    return s * s * (3.0 - 2.0 * s)


@dataclass
class _Schedules:
    """Every candidate's segments (wait, then move and service per leg, the last leg home),
    (C, S) arrays; ``ends`` are absolute seconds and shift when a pause is predicted."""

    kind: np.ndarray  # WAIT, MOVE or SERVE
    node: np.ndarray  # the segment's target node (0 home; -1 for the wait)
    duration: np.ndarray
    ends: np.ndarray
    start_q: np.ndarray  # (C, S, 6) joints at the segment's start
    goal_q: np.ndarray  # (C, S, 6) joints at its end

    def at(self, rows: np.ndarray, times: np.ndarray):
        """Joints (R, T, 6), target workpiece (R, T) (-1: no target check), done (R, T) and the
        segment under way (R, T) of candidates ``rows`` at ``times`` (R, T)."""
        ends = self.ends[rows]  # (R, S)
        segment = (ends[:, None, :] <= times[..., None]).sum(axis=-1)  # (R, T)
        done = segment >= ends.shape[1]
        segment = np.minimum(segment, ends.shape[1] - 1)
        pick = rows[:, None], segment
        duration = self.duration[pick]
        begin = self.ends[pick] - duration
        progress = np.where(duration > 0, (times - begin) / np.where(duration > 0, duration, 1), 1)
        start, goal = self.start_q[pick], self.goal_q[pick]
        q = start + (goal - start) * _smooth(progress)[..., None]
        kind, node = self.kind[pick], self.node[pick]
        final = (kind == SERVE) | ((kind == MOVE) & (progress > FINAL_APPROACH))
        target = np.where(final & (node > 0) & ~done, node - 1, -1)
        return q, target, done, segment

    def resume(
        self,
        rows: np.ndarray,
        segment: np.ndarray,
        q_stop: np.ndarray,
        t_stop: np.ndarray,
        t_go: np.ndarray,
        speed: float,
        acceleration: float,
    ) -> None:
        """Candidates ``rows``, stopped at ``t_stop`` in ``segment`` at joints ``q_stop``, go on
        at ``t_go``: a move restarts from rest at ``q_stop``, a service finishes what was left,
        a wait ends as planned (or at once); every later segment shifts with it."""
        pick = rows, segment
        kind, end = self.kind[pick], self.ends[pick]
        resumed_move = movej_durations(q_stop, self.goal_q[pick], speed, acceleration)
        remaining = np.where(
            kind == MOVE, resumed_move,
            np.where(kind == SERVE, end - t_stop, np.maximum(end - t_go, 0.0)),
        )  # fmt: skip
        shift = t_go + remaining - end
        later = np.arange(self.ends.shape[1])[None, :] >= segment[:, None]
        self.ends[rows] += np.where(later, shift[:, None], 0.0)
        self.duration[pick] = remaining
        self.start_q[pick] = np.where((kind == MOVE)[:, None], q_stop, self.start_q[pick])


def _release(held: np.ndarray, stopped: np.ndarray, clear_needed: int) -> np.ndarray:
    """Per row of ``held`` (R, T: the supervisor would hold the robot at sample t), the index of
    the sample at which a robot stopped at sample ``stopped`` (R,) resumes: the end of the first
    ``clear_needed`` clear samples after it; samples past T are clear (nothing is known there),
    so the index may be up to T + clear_needed - 1."""
    rows, samples = held.shape
    clear = np.ones((rows, samples + clear_needed), dtype=bool)
    clear[:, :samples] = ~held
    clear[np.arange(samples + clear_needed)[None, :] <= stopped[:, None]] = False
    runs = np.cumsum(np.pad(clear, ((0, 0), (1, 0))), axis=1)  # clear samples before each
    full = runs[:, clear_needed:] - runs[:, :-clear_needed] == clear_needed
    return clear_needed - 1 + full.argmax(axis=1)


def _schedules(
    poses: np.ndarray,
    service: np.ndarray,
    q_now: np.ndarray,
    now: float,
    orders: Sequence[Sequence[int]],
    delays: np.ndarray,
    speed: float,
    acceleration: float,
) -> _Schedules:
    count = len(orders)
    longest = max((len(order) for order in orders), default=0)
    # Legs: the workpieces' nodes, then home; shorter orders stay home (zero-length legs).
    nodes = np.zeros((count, longest + 1), dtype=np.int64)
    for c, order in enumerate(orders):
        nodes[c, : len(order)] = np.asarray(order, dtype=np.int64) + 1
    between = movej_durations(poses[:, None, :], poses[None, :, :], speed, acceleration)
    from_now = movej_durations(q_now[None, :], poses, speed, acceleration)
    previous = np.concatenate([np.full((count, 1), -1), nodes[:, :-1]], axis=1)
    move = np.where(previous < 0, from_now[nodes], between[np.maximum(previous, 0), nodes])
    legs = nodes.shape[1]
    segments = 1 + 2 * legs
    kind = np.empty((count, segments), dtype=np.int64)
    node = np.empty((count, segments), dtype=np.int64)
    duration = np.empty((count, segments))
    kind[:, 0], node[:, 0], duration[:, 0] = WAIT, -1, delays
    kind[:, 1::2], node[:, 1::2], duration[:, 1::2] = MOVE, nodes, move
    kind[:, 2::2], node[:, 2::2], duration[:, 2::2] = SERVE, nodes, service[nodes]
    goal_q = np.empty((count, segments, 6))
    goal_q[:, 0] = q_now
    goal_q[:, 1::2] = goal_q[:, 2::2] = poses[nodes]
    start_q = np.concatenate([np.broadcast_to(q_now, (count, 1, 6)), goal_q[:, :-1]], axis=1)
    ends = now + np.cumsum(duration, axis=1)
    return _Schedules(kind, node, duration, ends, start_q.copy(), goal_q)


def _danger(
    clearance: ArmClearance,
    q: np.ndarray,
    target: np.ndarray,
    hands: np.ndarray,
    margin: float,
) -> np.ndarray:
    """(R, T) the supervisor would hold the robot at joints ``q`` (R, T, 6), or (R, 1, 6) for
    one pose per row, with hands (T, H, 2) (its target check where ``target`` (R, T) >= 0)."""
    danger = clearance.arm_margins(q, hands[None]) < margin
    checked = target >= 0
    if checked.any():
        near = clearance.target_margins(np.maximum(target, 0), hands[None]) < margin
        danger |= checked & near
    return danger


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
    horizon: float,
    step: float = 0.1,
    resume_after: float = 0.3,
    margin: float = 0.0,
) -> RolloutResult:
    """Simulate ``orders`` (workpiece indices) from joints ``q_now`` at ``now``, each after its
    ``delays`` (s, waiting where the robot is), then home. ``poses``: (n + 1, 6) home then the
    inspection poses; ``service``: (n + 1,) service seconds (index 0 unused). ``hands_at`` is
    asked once, for the supervisor's sample times ``now + step, now + 2 step, ...`` up to
    ``now + horizon`` (s); after that no hand is in the way. The robot is predicted to be
    stopped where the supervisor's margin falls below ``margin`` (m)."""
    if not (step > 0 and math.isfinite(step)):
        raise ValueError(f"rollout step must be positive and finite, got {step}")
    if not (horizon >= 0 and math.isfinite(horizon)):
        raise ValueError(f"rollout horizon must be finite and non-negative, got {horizon}")
    count = len(orders)
    delays = np.zeros(count) if delays is None else np.asarray(delays, dtype=np.float64)
    if delays.shape != (count,) or not (delays >= 0).all():
        raise ValueError(f"delays must be {count} non-negative seconds, got {delays}")
    q_now = np.asarray(q_now, dtype=np.float64)
    poses = np.asarray(poses, dtype=np.float64)
    plan = _schedules(poses, np.asarray(service, dtype=np.float64), q_now, float(now), orders,
                      delays, speed, acceleration)  # fmt: skip
    stops = np.zeros(count, dtype=np.int64)
    paused = np.zeros(count)
    samples = int(math.ceil(horizon / step - 1e-9))
    times = float(now) + step * np.arange(1, samples + 1)
    hands = np.full((samples, 0, 2), np.nan)
    if samples:
        hands = np.asarray(hands_at(times), dtype=np.float64).reshape(samples, -1, 2)
    seen = np.isfinite(hands).all(axis=-1)  # (T, H)
    known = seen.any(axis=-1)  # (T,) some hand is predicted
    if known.any():
        last = int(np.flatnonzero(known)[-1]) + 1  # after the last known hand nobody stops it
        times, hands = times[:last], hands[:last][:, seen.any(axis=0)]  # hands ever predicted
        clear_needed = max(1, math.ceil(resume_after / step - 1e-9))
        # Beyond the samples nothing is in the way: a pause there ends clear_needed steps on.
        later = times[-1] + step * np.arange(1, clear_needed + 1)
        extended = np.concatenate([times, later])
        rows = np.arange(count)
        restart = np.full(count, float(now))
        while rows.size:
            first = int(np.searchsorted(times, restart[rows].min() + 1e-9))
            window = times[first:]
            if window.size == 0:
                break
            grid = np.broadcast_to(window, (rows.size, window.size))
            q, target, done, segment = plan.at(rows, grid)
            danger = _danger(clearance, q, target, hands[first:], margin)
            danger &= ~done & (grid > restart[rows, None] + 1e-9)
            hit = danger.any(axis=1)
            rows, k, q, target, segment = (
                rows[hit],
                danger[hit].argmax(axis=1),
                q[hit],
                target[hit],
                segment[hit],
            )
            if not rows.size:
                break
            at = np.arange(rows.size)
            q_stop, target_stop, segment_stop = q[at, k], target[at, k], segment[at, k]
            stops[rows] += 1
            # Held at q_stop while the hands stay close; resumes after clear_needed clear samples.
            held = _danger(
                clearance,
                q_stop[:, None, :],  # one pose per row, its kinematics once, for every time
                np.broadcast_to(target_stop[:, None], (rows.size, window.size)),
                hands[first:],
                margin,
            )
            release = _release(held, k, clear_needed)  # index into window + padding
            t_stop, t_go = window[k], extended[first + release]
            paused[rows] += t_go - t_stop
            restart[rows] = t_go
            plan.resume(rows, segment_stop, q_stop, t_stop, t_go, speed, acceleration)
    return RolloutResult(finish=plan.ends[:, -1].copy(), stops=stops, paused=paused)
