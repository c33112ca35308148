"""The rollout's supervisor steps, compiled: every candidate stepped as the supervisor acts.

:func:`~forehand.hrc.planning.rollout.rollout` prepares the candidates' schedules, the paths'
tabulated chains and the predicted hands in numpy; the steps themselves (advance every
candidate ``step`` s, then decide as the supervisor would) are small per-candidate arithmetic
that numpy spends most of its time dispatching (some 60 array calls a step on arrays of ten
or twenty rows: 0.4 ms a step, 28 steps a rollout). This kernel runs the same rules row by
row: the arithmetic of :func:`~forehand.hrc.planning.move_profiles.path_progress` and
``movej_profiles``, :meth:`PathChains.at`, :meth:`ArmClearance.protective_fractions`,
:func:`~forehand.hrc.safety.separation.protective_fraction` and ``slider_settings``, in the
same order of operations (``tests/hrc/planning/rollout_reference.py`` keeps the numpy steps
this replaced, and ``test_rollout_steps.py`` checks that the two agree).
"""

from __future__ import annotations

import math

import numpy as np

from forehand.jit import njit

# (numba caches this module on its own mtime: after editing _capsule_gaps, clear __pycache__)
from forehand.hrc.safety._capsule_gaps import nearest_on_segment

WAIT, MOVE, SERVE = 0, 1, 2


@njit(cache=True, error_model="numpy")
def _path_progress(t, duration, accel_time):  # pragma: no cover - compiled
    """(s, ds/dt) of a move ``t`` s in (``path_progress`` for one move)."""
    if not duration > 0:
        return 1.0, 0.0
    T, ta = duration, accel_time
    peak = 1.0 / (T - ta)
    acc = peak / ta
    t = min(max(t, 0.0), T)
    rising, falling = t < ta, t > T - ta
    s = 0.5 * acc * t * t if rising else 0.5 * acc * ta * ta + peak * (t - ta)
    if falling:
        s = 1.0 - 0.5 * acc * (T - t) ** 2
    ds = acc * t if rising else (acc * (T - t) if falling else peak)
    return s, ds


@njit(cache=True, error_model="numpy")
def _movej_profile(q0, q1, speed, acceleration, velocity_limits):  # pragma: no cover
    """(duration, acceleration time) of the move ``q0 -> q1`` (``movej_profiles`` for one)."""
    largest = 0.0
    v = math.inf
    for j in range(q0.shape[0]):
        distance = abs(q1[j] - q0[j])
        largest = max(largest, distance)
        if distance > 0:
            v = min(v, min(speed, velocity_limits[j]) / distance)
    if not largest > 0:
        return 0.0, 0.0
    a = acceleration / largest
    if v * v / a <= 1.0:
        return 1.0 / v + v / a, v / a
    duration = 2.0 * math.sqrt(1.0 / a)
    return duration, duration / 2


@njit(cache=True, error_model="numpy")
def _slider_setting(fraction, settings):  # pragma: no cover - compiled
    """The fastest of ``settings`` (ascending, after a 0) at or below ``fraction``."""
    count = 0
    for k in range(1, settings.shape[0]):
        if settings[k] <= fraction + 1e-12:
            count = k
    return settings[count]


@njit(cache=True, error_model="numpy")
def _protective_fraction(
    gap, toward, stop_time, human_speed, constant, reaction
):  # pragma: no cover
    v = max(toward, 0.0)
    qa = 0.5 * v * stop_time
    qb = human_speed * stop_time + v * reaction
    qc = human_speed * reaction + constant - gap
    if not qc <= 0:
        return 0.0
    disc = math.sqrt(max(qb * qb - 4 * qa * qc, 0.0))
    if qa > 1e-12:
        root = (-qb + disc) / max(2 * qa, 1e-12)
    elif qb > 1e-12:
        root = -qc / max(qb, 1e-12)
    else:
        root = math.inf
    return min(root, 1.0)


@njit(cache=True, error_model="numpy")
def run_steps(
    kind_plan, node_plan, duration_plan, accel_plan, path_plan, later,
    start, delta, slope, bend, reach, q0, dq, intervals,
    radii, hand_radius, distance_limit, approach_distance, stop_deceleration, inspection_tips,
    human_speed, constant, reaction_time, perception_latency, far,
    settings, min_fraction, moving_speed, velocity_limits, speed, acceleration,
    hands, ages, targets, known, last, clear_needed,
    now, step, resume_after, margin,
    use_separation, contact_hold, ends,
):  # pragma: no cover - compiled  # fmt: skip
    """Step every candidate (rows of the ``*_plan`` schedules) from ``now`` as
    :func:`~forehand.hrc.planning.rollout.rollout` describes; returns (finish, stops, paused,
    slowed) per candidate and fills ``ends`` (C, S), each segment's end time. ``hands``
    (T, H, 3) lifted (NaN unseen), ``ages`` (T, H), ``targets`` (T, n) the target checks'
    margins, ``known`` (T,) whether any hand is there.

    The safety mode (:class:`~forehand.hrc.safety.clearance.ArmClearance`): without
    ``use_separation`` (PFL) no separation stops or slowing; ``contact_hold`` > 0 (PFL): an arm
    within ``distance_limit`` of a hand while it moves is a contact, held ``contact_hold`` s
    (the reset) rather than ``resume_after`` after the hand leaves (PFL's reduced speed in the
    collaborative zone is in the schedules' move times). Strict and SSM: (True, 0)."""
    count, segments = kind_plan.shape
    points_per_chain = start.shape[1]
    hand_count = hands.shape[1]
    time = now
    # The segment under way and its timing (``elapsed``: trajectory seconds into a move).
    segment = np.zeros(count, dtype=np.int64)
    kind = kind_plan[:, 0].copy()
    node = node_plan[:, 0].copy()
    path = path_plan[:, 0].copy()
    duration = duration_plan[:, 0].copy()
    accel = accel_plan[:, 0].copy()
    elapsed = np.zeros(count)
    s_from = np.zeros(count)
    done = np.zeros(count, dtype=np.bool_)
    finish = np.full(count, np.nan)
    # The supervisor's state.
    held = np.zeros(count, dtype=np.bool_)
    fraction = np.ones(count)
    raise_since = np.full(count, math.inf)
    last_danger = np.full(count, -math.inf)
    held_rate = np.zeros(count)
    stops = np.zeros(count, dtype=np.int64)
    paused = np.zeros(count)
    slowed = np.zeros(count)
    hand = np.empty((hand_count, 3))
    reaction = np.empty(hand_count)
    point = np.empty((points_per_chain, 3))
    velocity = np.empty((points_per_chain, 3))
    q_stop = np.empty(q0.shape[1])
    goal = np.empty(q0.shape[1])

    for i in range(last + clear_needed + 1):
        # -- advance ``step`` s: moves at the slider, services and waits in clock time --------
        remaining = 0
        for r in range(count):
            if done[r]:
                continue
            if held[r]:
                paused[r] += step
                if kind[r] == WAIT:
                    elapsed[r] = min(elapsed[r] + step, duration[r])
                remaining += 1
                continue
            if kind[r] == MOVE and fraction[r] < 1.0:
                slowed[r] += step
            left = step
            while left > 0:
                rate = fraction[r] if kind[r] == MOVE else 1.0
                need = (duration[r] - elapsed[r]) / rate
                if not need <= left:
                    elapsed[r] = elapsed[r] + left * rate
                    break
                left = left - need
                ends[r, segment[r]] = time + step - left
                segment[r] += 1
                if segment[r] >= segments:
                    done[r] = True
                    finish[r] = time + step - left
                    break
                seg = segment[r]
                kind[r], node[r], path[r] = kind_plan[r, seg], node_plan[r, seg], path_plan[r, seg]
                duration[r], accel[r] = duration_plan[r, seg], accel_plan[r, seg]
                elapsed[r], s_from[r] = 0.0, 0.0
            if not done[r]:
                remaining += 1
        time += step
        if remaining == 0:
            break
        t = time
        deciding = i < last and known[i]
        if deciding:
            for h in range(hand_count):
                for x in range(3):
                    value = hands[i, h, x]
                    hand[h, x] = value if math.isfinite(value) else far
                # an older report adds its age beyond the perception latency to the reaction
                reaction[h] = reaction_time + max(0.0, ages[i, h] - perception_latency)
        # -- decide as the supervisor would ---------------------------------------------------
        for r in range(count):
            danger, allowed, s, nominal = False, 1.0, 0.0, 0.0
            if deciding:
                on_move = kind[r] == MOVE
                if on_move:
                    s, rate = _path_progress(elapsed[r], duration[r], accel[r])
                    s = s_from[r] + (1.0 - s_from[r]) * s
                    rate = 0.0 if held[r] else (1.0 - s_from[r]) * rate
                else:
                    s, rate = (1.0 if kind[r] == SERVE else 0.0), 0.0
                nominal = held_rate[r] if held[r] else rate  # the move judged at full slider
                # The chain and its velocity (PathChains.at).
                x_s = min(max(s, 0.0), 1.0) * intervals
                k = min(int(x_s), intervals - 1)
                row = path[r] * intervals + k
                w = x_s - k
                for p in range(points_per_chain):
                    for x in range(3):
                        point[p, x] = start[row, p, x] + w * delta[row, p, x]
                        velocity[p, x] = (slope[row, p, x] + w * bend[row, p, x]) * nominal
                top_speed = reach[path[r]] * nominal
                stop_time = top_speed / stop_deceleration
                # The supervisor's arm checks (ArmClearance.protective_fractions).
                gap_min, fraction_min = math.inf, math.inf
                for h in range(hand_count):
                    for c in range(points_per_chain - 1):
                        a, b = point[c], point[c + 1]
                        u, o0, o1, o2, dist = nearest_on_segment(
                            hand[h, 0], hand[h, 1], hand[h, 2], a[0], a[1], a[2], b[0], b[1], b[2]
                        )
                        gap = dist - radii[c] - hand_radius - margin
                        v0 = velocity[c, 0] + u * (velocity[c + 1, 0] - velocity[c, 0])
                        v1 = velocity[c, 1] + u * (velocity[c + 1, 1] - velocity[c, 1])
                        v2 = velocity[c, 2] + u * (velocity[c + 1, 2] - velocity[c, 2])
                        if use_separation:  # (PFL has none: skip its quadratic)
                            toward = (v0 * o0 + v1 * o1 + v2 * o2) / max(dist, 1e-9)
                            f = _protective_fraction(gap, toward, stop_time, human_speed,
                                                     constant, reaction[h])  # fmt: skip
                            fraction_min = min(fraction_min, f)
                        if not gap > far / 2:
                            gap_min = min(gap_min, gap)
                if use_separation and top_speed > moving_speed:
                    allowed = _slider_setting(fraction_min, settings)
                touching = gap_min < distance_limit
                if contact_hold > 0:  # PFL: only a moving arm's touch is a contact
                    touching = touching and on_move and nominal > 0 and not held[r]
                    if touching:  # held through the person's reset
                        last_danger[r] = max(last_danger[r], t + contact_hold - resume_after)
                danger = touching or (use_separation and allowed < min_fraction)
                serving = kind[r] == SERVE
                if (on_move or serving) and node[r] > 0:
                    workpiece = node[r] - 1
                    tip = points_per_chain - 1
                    t0 = point[tip, 0] - inspection_tips[workpiece, 0]
                    t1 = point[tip, 1] - inspection_tips[workpiece, 1]
                    t2 = point[tip, 2] - inspection_tips[workpiece, 2]
                    near = math.sqrt(t0 * t0 + t1 * t1 + t2 * t2)
                    final = serving or near <= approach_distance
                    if final and targets[i, workpiece] < margin:
                        danger = True
                danger = danger and not done[r]
            # -- the supervisor's pause / resume and slider rules --------------------------------
            onset = danger and not held[r]
            if danger:
                last_danger[r] = max(last_danger[r], t)
            if onset:
                stops[r] += 1
                held_rate[r] = nominal
                if kind[r] == MOVE:  # the arm stops here; it will re-plan the rest of the path
                    p = path[r]
                    for j in range(q0.shape[1]):
                        q_stop[j] = q0[p, j] + s * dq[p, j]
                        goal[j] = q0[p, j] + dq[p, j]
                    duration[r], accel[r] = _movej_profile(q_stop, goal, speed, acceleration,
                                                           velocity_limits)  # fmt: skip
                    s_from[r], elapsed[r] = s, 0.0
            release = held[r] and not danger and t - last_danger[r] >= resume_after - 1e-9
            held[r] = (held[r] or onset) and not release
            if release:
                fraction[r] = allowed
            if not held[r]:
                lower = allowed < fraction[r]
                higher = allowed > fraction[r]
                since = t if (higher and not raise_since[r] <= t) else raise_since[r]
                up = higher and t - since >= resume_after - 1e-9
                if lower or up:
                    fraction[r] = allowed
                raise_since[r] = math.inf if not (higher and not up) else since
    # -- the tail: nobody in the way from ``time`` on ---------------------------------------
    for r in range(count):
        if done[r]:
            continue
        rate = fraction[r] if kind[r] == MOVE else 1.0
        end = time + (duration[r] - elapsed[r]) / rate
        ends[r, segment[r]] = end
        for k in range(segment[r] + 1, segments):
            end += duration_plan[r, k]
            ends[r, k] = end
        finish[r] = time + (duration[r] - elapsed[r]) / rate + later[r, segment[r]]
    return finish, stops, paused, slowed
