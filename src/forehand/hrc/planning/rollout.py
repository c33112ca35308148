"""Roll candidate plans forward against predicted hands, with the safety supervisor in the loop.

The sequencer's time windows say when a *service* may start; they do not say what the safety
supervisor (:class:`~forehand.hrc.safety.supervisor.SafetySupervisor`) will do to the robot on
its way. A rollout simulates each candidate (an order, optionally a delayed departure) from the
robot's present joints: a wait (the delay), then per workpiece a joint move (the robot's
``movej``: a trapezoidal profile along the straight joint path) and the service, then the move
home. Every ``step`` s it decides as the supervisor would, from the predicted hands (table
points lifted as :class:`~forehand.hrc.safety.clearance.ArmClearance` lifts them):

* **stop** (Pause) where a static clearance is violated (a hand within ``distance`` of the arm;
  within ``target_distance`` of the target's footprint once the tool tip is within
  ``approach_distance`` of its inspection position, and during the service), or where, while
  the arm moves, even the slowest slider setting (``MIN_FRACTION``) would not keep the
  protective separation distance of speed and separation monitoring
  (:mod:`forehand.hrc.safety.separation`); resume after ``resume_after`` s without either, at
  the setting allowed then. A resumed move re-plans from rest where it stopped (as the robot
  does), a paused service goes on where it was, a wait ends no earlier than planned;
* otherwise **slow** the arm to the fastest of the supervisor's ``SLIDER_STEPS`` that keeps the
  protective separation from every hand at every capsule (the supervisor's quadratic in the
  setting ``k``, :func:`~forehand.hrc.safety.clearance.protective_fraction`, judged at the move's
  full-slider joint velocity ``(q1 - q0) ds/dt`` there), at once; speed up only after
  ``resume_after`` s with room for the faster setting. Under the slider ``k`` a move's
  trajectory time runs ``k`` times as fast as the clock (``SetSpeed``); services are not slowed.

Fast by construction:

* the hands are only known up to the forecast's ``horizon``; beyond it nobody is in the way, so
  once the supervisor has let every candidate go back to full speed the rest of every tour is
  exact arithmetic: the remaining moves' ``movej`` times plus the services, as in the robot's
  travel-time matrix. Without any predicted hand a rollout *is* that arithmetic;
* every step is one batch over all candidates, capsules and hands: where each candidate's arm
  is and how fast its capsules move come from the paths' tabulated chains
  (:mod:`forehand.hrc.planning.path_chains`) at each candidate's path coordinate, the move
  profiles from :mod:`forehand.hrc.planning.move_profiles`; the target checks for every
  workpiece at every sample are computed before the steps, in one batch.

A predicted hand that disappears (NaN after it was seen) is held where it was last seen for
the separation's ``hold_unseen`` s, its age adding to the reaction time, as the supervisor holds
a hand lost from view (:func:`remembered`).

A rollout is a prediction, not the supervisor itself: it samples every ``step`` s (the
supervisor every camera frame), stops the arm where the stop is decided (the real arm brakes
over up to ``max|qd| / stop_deceleration`` s), starts every candidate at full slider, unheld and
from rest (a moving, slowed or held robot is not: the planning state does not say), and knows
the hands only as predicted: no tracker latency or dropouts, and not the supervisor's longer
hold of a hand that the arm hides from the camera (``hold_occluded``). Against the simulated
arm under the real supervisor sampled as the rollout samples, it predicts the same stops and
the finish within milliseconds (tests/hrc/planning/test_rollout.py).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from forehand.hrc.planning.move_profiles import movej_profiles, path_progress
from forehand.hrc.planning.path_chains import PathChains, pose_paths
from forehand.hrc.safety.clearance import ArmClearance, slider_settings
from forehand.hrc.safety.supervisor import MIN_FRACTION, MOVING_SPEED

HandsAt = Callable[[np.ndarray], np.ndarray]  # times (m,) -> (m, H, 2) table points, NaN unknown

WAIT, MOVE, SERVE = 0, 1, 2


@dataclass(frozen=True)
class RolloutResult:
    """Per candidate: ``finish`` (s, back home), ``stops`` (predicted supervisor pauses),
    ``paused`` (s held) and ``slowed`` (s moving below full slider)."""

    finish: np.ndarray
    stops: np.ndarray
    paused: np.ndarray
    slowed: np.ndarray


@dataclass(frozen=True)
class _Schedules:
    """Every candidate's segments (wait, then move and service per leg, the last leg home),
    (C, S) arrays; ``path``: the move's path (for a wait the first move's, at its start; for a
    service the move's before it, at its end); ``later``: seconds of the segments after."""

    kind: np.ndarray  # WAIT, MOVE or SERVE
    node: np.ndarray  # the segment's target node (0 home; -1 for the wait)
    duration: np.ndarray
    accel: np.ndarray  # a move's acceleration time (0 otherwise)
    path: np.ndarray
    later: np.ndarray


def _schedules(
    poses: np.ndarray,
    service: np.ndarray,
    q_now: np.ndarray,
    orders: Sequence[Sequence[int]],
    delays: np.ndarray,
    speed: float,
    acceleration: float,
) -> _Schedules:
    """Paths ``f * m + j`` (m poses) from pose ``f`` to pose ``j``, then ``m * m + j`` from
    ``q_now`` to pose ``j``."""
    count, m = len(orders), len(poses)
    longest = max((len(order) for order in orders), default=0)
    # Legs: the workpieces' nodes, then home; shorter orders stay home (zero-length legs).
    nodes = np.zeros((count, longest + 1), dtype=np.int64)
    for c, order in enumerate(orders):
        nodes[c, : len(order)] = np.asarray(order, dtype=np.int64) + 1
    between = movej_profiles(poses[:, None, :], poses[None, :, :], speed, acceleration)
    from_now = movej_profiles(q_now[None, :], poses, speed, acceleration)
    previous = np.concatenate([np.full((count, 1), -1), nodes[:, :-1]], axis=1)
    first = previous < 0
    move, accel = (np.where(first, now[nodes], pair[np.maximum(previous, 0), nodes])
                   for now, pair in zip(from_now, between))  # fmt: skip
    path = np.where(first, m * m + nodes, np.maximum(previous, 0) * m + nodes)
    legs = nodes.shape[1]
    segments = 1 + 2 * legs
    kind = np.empty((count, segments), dtype=np.int64)
    node = np.empty((count, segments), dtype=np.int64)
    duration = np.empty((count, segments))
    kind[:, 0], node[:, 0], duration[:, 0] = WAIT, -1, delays
    kind[:, 1::2], node[:, 1::2], duration[:, 1::2] = MOVE, nodes, move
    kind[:, 2::2], node[:, 2::2], duration[:, 2::2] = SERVE, nodes, service[nodes]
    accels = np.zeros((count, segments))
    accels[:, 1::2] = accel
    paths = np.empty((count, segments), dtype=np.int64)
    paths[:, 0], paths[:, 1::2], paths[:, 2::2] = path[:, 0], path, path
    later = np.cumsum(duration[:, ::-1], axis=1)[:, ::-1] - duration
    return _Schedules(kind, node, duration, accels, paths, later)


class _Rollout:
    """The candidates' state, one row each, stepped as the supervisor would act on them."""

    def __init__(self, clearance, plan, chains, now, speed, acceleration, resume_after, margin):
        self.clearance, self.plan, self.chains = clearance, plan, chains
        self.speed, self.acceleration = speed, acceleration
        self.resume_after, self.margin = resume_after, margin
        count = plan.kind.shape[0]
        self.rows = np.arange(count)
        self.time = float(now)
        # The segment under way: its index, what it is and its timing. ``elapsed``: seconds
        # into a wait or service, trajectory seconds into a move (``duration``/``accel`` its
        # profile, re-planned from ``s_from`` after a pause).
        self.segment = np.zeros(count, dtype=np.int64)
        self.kind, self.node, self.path = (np.empty(count, dtype=np.int64) for _ in range(3))
        self.duration, self.accel, self.elapsed, self.s_from = (np.empty(count) for _ in range(4))
        self._load(self.rows)
        self.done = np.zeros(count, dtype=bool)
        self.finish = np.full(count, np.nan)
        # The supervisor's state: held, the slider, and its hysteresis.
        self.held = np.zeros(count, dtype=bool)
        self.fraction = np.ones(count)
        self.raise_since = np.full(count, math.inf)
        self.last_danger = np.full(count, -math.inf)
        self.held_rate = np.zeros(count)  # the move's full-slider path rate when it was stopped
        self.stops = np.zeros(count, dtype=np.int64)
        self.paused = np.zeros(count)
        self.slowed = np.zeros(count)

    def _load(self, rows: np.ndarray) -> None:
        """Rows ``rows`` start their (new) ``segment`` from its beginning."""
        seg, plan = self.segment[rows], self.plan
        self.kind[rows], self.node[rows] = plan.kind[rows, seg], plan.node[rows, seg]
        self.path[rows] = plan.path[rows, seg]
        self.duration[rows], self.accel[rows] = plan.duration[rows, seg], plan.accel[rows, seg]
        self.elapsed[rows] = 0.0
        self.s_from[rows] = 0.0

    def advance(self, dt: float) -> None:
        """Run ``dt`` s from :attr:`time` as decided: moves at the slider, services and waits
        in clock time, held rows still (a held wait runs out but cannot end)."""
        moving = (self.kind == MOVE) & ~self.held & ~self.done
        self.slowed += np.where(moving & (self.fraction < 1.0), dt, 0.0)
        self.paused += np.where(self.held & ~self.done, dt, 0.0)
        waiting = self.held & (self.kind == WAIT)
        self.elapsed = np.where(waiting, np.minimum(self.elapsed + dt, self.duration), self.elapsed)
        left = np.where(self.held | self.done, 0.0, dt)
        while True:
            active = left > 0
            rate = np.where(self.kind == MOVE, self.fraction, 1.0)
            need = (self.duration - self.elapsed) / rate  # clock seconds to the segment's end
            ends = active & (need <= left)
            going = active & ~ends
            self.elapsed = np.where(going, self.elapsed + left * rate, self.elapsed)
            if not ends.any():
                break
            left = np.where(ends, left - need, 0.0)
            rows = self.rows[ends]
            self.segment[rows] += 1
            last = rows[self.segment[rows] >= self.plan.kind.shape[1]]
            self.done[last] = True
            self.finish[last] = self.time + dt - left[last]
            left[last] = 0.0
            self._load(rows[self.segment[rows] < self.plan.kind.shape[1]])
        self.time += dt

    def decide(self, hands_m: np.ndarray, ages: np.ndarray, target_margins: np.ndarray) -> None:
        """The supervisor's update at :attr:`time` with hands ``hands_m`` (H, 3) (NaN unseen)
        ``ages`` (H,) s old, and the target checks' margins ``target_margins`` (n,) there."""
        c, t = self.clearance, self.time
        on_move = self.kind == MOVE
        s, rate = path_progress(self.elapsed, np.where(on_move, self.duration, 0.0), self.accel)
        s = np.where(on_move, self.s_from + (1.0 - self.s_from) * s, (self.kind == SERVE) * 1.0)
        rate = np.where(on_move & ~self.held, (1.0 - self.s_from) * rate, 0.0)
        nominal = np.where(self.held, self.held_rate, rate)  # the move judged at full slider
        points, slope = self.chains.at(self.path, s)
        top_speed = self.chains.reach[self.path] * nominal
        gap, fraction = c.protective_fractions(
            points, slope * nominal[:, None, None], top_speed / c.stop_deceleration, hands_m,
            self.margin, ages,
        )  # fmt: skip
        allowed = np.where(top_speed > MOVING_SPEED, slider_settings(fraction), 1.0)
        danger = (gap < c.safety.distance) | (allowed < MIN_FRACTION)
        workpiece = np.maximum(self.node - 1, 0)
        serving = self.kind == SERVE
        if (on_move | serving).any():
            tip = points[:, -1]
            near = np.linalg.norm(tip - c.inspection_tips[workpiece], axis=-1)
            final = serving | (on_move & (near <= c.safety.approach_distance))
            danger |= final & (self.node > 0) & (target_margins[workpiece] < self.margin)
        danger &= ~self.done
        self._supervise(t, danger, allowed, s, nominal)

    def decide_clear(self) -> None:
        """The supervisor's update at :attr:`time` with no hand in sight."""
        self._supervise(self.time, np.zeros_like(self.done), np.ones(len(self.done)), None, None)

    def _supervise(self, t, danger, allowed, s, nominal) -> None:
        """:meth:`SafetySupervisor.update`'s pause / resume and slider rules, row-wise."""
        onset = danger & ~self.held
        self.last_danger = np.where(danger, t, self.last_danger)
        if onset.any():
            rows = self.rows[onset]
            self.stops[rows] += 1
            self.held_rate[rows] = nominal[rows]
            stopped = rows[self.kind[rows] == MOVE]
            if stopped.size:  # the arm stops here; it will re-plan the rest of the path
                path, at = self.path[stopped], s[stopped]
                q_stop = self.chains.joints(path, at)
                goal = self.chains.q0[path] + self.chains.dq[path]
                self.duration[stopped], self.accel[stopped] = movej_profiles(
                    q_stop, goal, self.speed, self.acceleration
                )
                self.s_from[stopped], self.elapsed[stopped] = at, 0.0
        release = self.held & ~danger & (t - self.last_danger >= self.resume_after - 1e-9)
        self.held = (self.held | onset) & ~release
        self.fraction = np.where(release, allowed, self.fraction)
        free = ~self.held
        lower = free & (allowed < self.fraction)
        higher = free & (allowed > self.fraction)
        since = np.where(higher & ~(self.raise_since <= t), t, self.raise_since)
        up = higher & (t - since >= self.resume_after - 1e-9)
        self.fraction = np.where(lower | up, allowed, self.fraction)
        self.raise_since = np.where(free & ~(higher & ~up), math.inf, since)

    def tail(self) -> np.ndarray:
        """Finish times with nobody in the way from :attr:`time` on (every row at full slider
        and not held: the rest is the remaining segments' durations)."""
        rows = self.rows[~self.done]
        rate = np.where(self.kind[rows] == MOVE, self.fraction[rows], 1.0)
        rest = (self.duration[rows] - self.elapsed[rows]) / rate
        finish = self.finish.copy()
        finish[rows] = self.time + rest + self.plan.later[rows, self.segment[rows]]
        return finish


def remembered(
    times: np.ndarray, hands: np.ndarray, hold_unseen: float
) -> tuple[np.ndarray, np.ndarray]:
    """The hands (T, H, 2) at ``times`` (T,) as the supervisor acts on them: a hand lost after
    it was seen (NaN) is kept where it was last seen for ``hold_unseen`` s, its report ageing.
    Returns the hands and their ages (T, H) (0 where seen)."""
    seen = np.isfinite(hands).all(axis=-1)  # (T, H)
    index = np.arange(len(times))[:, None]
    last = np.maximum.accumulate(np.where(seen, index, -1), axis=0)  # last sample seen
    age = times[:, None] - times[np.maximum(last, 0)]
    kept = ~seen & (last >= 0) & (age <= hold_unseen + 1e-9)
    columns = np.arange(hands.shape[1])[None, :]
    out = np.where(kept[..., None], hands[np.maximum(last, 0), columns], hands)
    return out, np.where(kept, age, 0.0)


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
    ``now + horizon`` (s); after that no hand is in the way. ``margin`` (m) is kept on top of
    every distance the supervisor keeps (its clearances and the protective separation)."""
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
    plan = _schedules(poses, np.asarray(service, dtype=np.float64), q_now, orders, delays,
                      speed, acceleration)  # fmt: skip
    zeros = np.zeros(count)
    exact = RolloutResult(float(now) + plan.duration.sum(axis=1), zeros.astype(np.int64), zeros,
                          zeros.copy())  # fmt: skip
    samples = int(math.ceil(horizon / step - 1e-9))
    if not samples or not count:
        return exact
    times = float(now) + step * np.arange(1, samples + 1)
    hands = np.asarray(hands_at(times), dtype=np.float64).reshape(samples, -1, 2)
    hands, ages = remembered(times, hands, clearance.separation.hold_unseen)
    seen = np.isfinite(hands).all(axis=-1)  # (T, H)
    known = seen.any(axis=-1)  # (T,) some hand is predicted
    if not known.any():
        return exact
    last = int(np.flatnonzero(known)[-1]) + 1  # after the last known hand nobody is in the way
    ever = seen.any(axis=0)  # the hands ever predicted
    hands, ages, known = hands[:last][:, ever], ages[:last][:, ever], known[:last]
    n = len(poses) - 1
    targets = clearance.target_margins(np.arange(n)[None, :], hands[:, None])  # (T, n)
    lifted = clearance.lift(hands)
    from_now = PathChains.of(clearance, np.broadcast_to(q_now, poses.shape), poses)
    chains = PathChains.join(pose_paths(clearance, poses), from_now)
    state = _Rollout(clearance, plan, chains, now, speed, acceleration, resume_after, margin)
    # Beyond the samples nobody is in the way: a hold ends resume_after on, and the slider is
    # back at full speed resume_after after the first clear sample.
    clear_needed = max(1, math.ceil(resume_after / step - 1e-9))
    for i in range(last + clear_needed + 1):
        state.advance(step)
        if state.done.all():
            break
        if i < last and known[i]:
            state.decide(lifted[i], ages[i], targets[i])
        else:
            state.decide_clear()
    return RolloutResult(state.tail(), state.stops, state.paused, state.slowed)
