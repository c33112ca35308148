"""Speed and separation monitoring (``[safety] mode = "ssm"``), ISO/TS 15066 with a hand bound.

The protective separation distance for an arm moving with ``k qd`` (slider ``k``) toward a hand:

    S_p(k) = v_h (T_r + k T_s) + k v_r T_r + k^2 v_r T_s / 2 + C + Z_d + Z_r

with ``v_h`` :class:`~forehand.hrc.cell.safety_mode.SsmSettings`' ``human_speed`` (ISO 13855's
2.0 m/s), ``T_s`` the stop from ``qd`` (:mod:`forehand.hrc.arm.stopping`), ``v_r`` the speed of
the capsule's nearest point toward the hand, and the reaction time

    T_r = report age + check period + controller period

per hand: the hand seen at ``t`` may be anywhere within ``v_h (now - t)`` of where it was seen,
and the supervisor checks once a camera frame (``check_period``), so until its next check the
arm goes on and the hand comes on: the distance covers the worst case until then; the
controller (the e-Series' 500 Hz) then needs one cycle to start the stop. The arm's speed over
that interval is bounded by :func:`~forehand.hrc.safety.limits.frame_bound_qd` (it may still
be accelerating), and its slider is limited so that a stop fits ``stopping_time``.

An arm at rest is not a motion hazard: no hold but the functional rule. A resting arm may not
*start* a move (``move_qd``: the move it is about to make, or the held move) until ``S_p``
holds for it.

A hand lost from view is assumed to approach from where it was last seen at ``v_h`` (its age,
and with it ``T_r``, grows). ISO/TS 15066 (5.5.4) has the system presume a person where it
cannot see: a lost hand is kept for as long as the arm hides from the overhead camera some
place *on the table* within ``v_h`` times its age of where it was last seen
(:func:`table_shadow_within`; bounded by the table, not by a time), and once no such place is
left, for ``lost_seconds`` more (a tracker dropout in open view); a hand last seen at the
table's edge (``EDGE_MARGIN``) or off it may have left the view, unless the arm hides the very
place it was last seen (:func:`spot_hidden`): kept while it does, then ``lost_seconds``. (A
hand dropped after ``lost_seconds`` while the arm still hid it was the cause of every
separation violation on the held-out shifts: a hand working under the tool of an arm held for
it was forgotten after 1 s, and the arm started its move a few centimetres from it; after the
table-shadow rule, the remaining ones were all hands last seen within ``EDGE_MARGIN`` of the
person's edge, under the tool, forgotten the same way: shifts 1000001-1000012.)

``Z_d``, the hand's position uncertainty, is the settings' ``position_uncertainty`` (4 cm) for
a hand whose report states none (the simulated tracker); a report from the camera
(:class:`~forehand.hrc.perception.camera_hands.CameraHandSource`) states each hand's own bound,
mostly its height's (:mod:`~forehand.hrc.perception.hand_height`), and that is used instead; a
lost hand keeps the bound it was last seen with.

Pure functions for the rollouts: :func:`ssm_separation` (the settings as a
:class:`~forehand.hrc.safety.separation.SeparationConfig`), :func:`reaction_times` and
:func:`hand_fractions` (per hand the fastest slider fraction that keeps ``S_p``).
"""

from __future__ import annotations

import math

import numpy as np

from forehand.hrc.arm.ur10e import base_transform
from forehand.hrc.cell.safety_mode import SsmSettings
from forehand.hrc.cell.workcell import Workcell
from forehand.hrc.perception.hands import HandReport, segment_distance
from forehand.hrc.safety.base import ModeSupervisor
from forehand.hrc.safety.causes import DISTANCE, FUNCTIONAL, LOST_HAND, NONE, REDUCED_SPEED
from forehand.hrc.safety.limits import frame_bound_qd, stop_time_fraction
from forehand.hrc.safety.separation import (
    MIN_FRACTION,
    SeparationConfig,
    closest_point_velocity,
    protective_distance,
    protective_fraction,
    slider_settings,
    stopping_time,
)
from forehand.hrc.safety.supervisor import EDGE_MARGIN, MOVING_SPEED, arm_segments

FD_STEP = 0.01  # s: capsule velocities by a forward difference along qd (as the strict mode's)


def ssm_separation(settings: SsmSettings, check_period: float) -> SeparationConfig:
    """The SSM settings as a SeparationConfig: ``supervisor_period`` the check period,
    ``robot_latency`` the controller period, lost hands held ``lost_seconds`` in open view
    (``hold_occluded`` is not used by :class:`SsmSupervisor`: it keeps a hand for as long as
    the arm could hide it, :func:`table_shadow_within`)."""
    return SeparationConfig(
        human_speed=settings.human_speed,
        perception_latency=settings.perception_latency,
        supervisor_period=check_period,
        robot_latency=settings.controller_period,
        intrusion=settings.intrusion,
        position_uncertainty=settings.position_uncertainty,
        robot_uncertainty=settings.robot_uncertainty,
        hold_unseen=settings.lost_seconds,
        hold_occluded=settings.lost_seconds,
    )


SHADOW_SAMPLES = np.linspace(0.0, 1.0, 17)  # points along each capsule's cast shadow
# A hand lost at the table's edge or off it is also kept, for at most EDGE_HOLD s, while the
# arm's shadow is within v_h times its age of where it was last seen: it may have come in under
# the arm; it may also have left, and a person stepping away must not hold the arm for ever.
# 3 s is an assumption: twice the longest hidden reach under the arm seen on the held-out
# shifts (1.0-1.4 s).
EDGE_HOLD = 3.0


def table_shadow_within(
    point: np.ndarray,
    radius: float,
    starts: np.ndarray,
    ends: np.ndarray,
    radii: np.ndarray,
    camera: np.ndarray,
    half_extent: tuple[float, float],
    hand_radius: float,
) -> bool:
    """Whether the arm's capsules (``starts``, ``ends`` (S, 3), ``radii`` (S,)) hide from the
    overhead ``camera`` some place on the table (``|x| <= half_extent[0]``, ``|y| <=
    half_extent[1]``) within ``radius`` of ``point`` at the point's height: points along each
    capsule's axis that are above that height (only they can come between the camera and a
    hand there) cast from the camera onto its plane, each capsule's radius scaled by the
    projection (and widened by the hand's for the reach); only the shadow over the table
    counts (a hand cannot hide off it)."""
    camera = np.asarray(camera, dtype=np.float64)
    point = np.asarray(point, dtype=np.float64)
    height = float(point[2])
    axis = starts[:, None] + SHADOW_SAMPLES[:, None] * (ends - starts)[:, None]  # (S, K, 3)
    above = axis[..., 2] + radii[:, None] > height
    scale = (height - camera[2]) / np.minimum(axis[..., 2] - camera[2], -1e-6)  # (S, K)
    cast = camera[:2] + (axis[..., :2] - camera[:2]) * scale[..., None]  # (S, K, 2)
    shadow = radii[:, None] * scale  # a palm centre this close to the cast axis is hidden
    on_table = (np.abs(cast[..., 0]) <= half_extent[0] + shadow) & (
        np.abs(cast[..., 1]) <= half_extent[1] + shadow
    )
    # widened by the hand's radius: a hand partly hidden may be missed too
    gap = np.linalg.norm(cast - point[:2], axis=-1) - shadow - hand_radius
    # a place between two samples is within half their spacing of one of them
    spacing = np.linalg.norm(np.diff(cast, axis=1), axis=-1).max(axis=1)[:, None] / 2
    return bool(np.any(above & on_table & (gap - spacing <= radius)))


def spot_hidden(
    point: np.ndarray,
    starts: np.ndarray,
    ends: np.ndarray,
    radii: np.ndarray,
    camera: np.ndarray,
    hand_radius: float,
) -> bool:
    """Whether the arm's capsules hide from the overhead ``camera`` a hand (a palm of
    ``hand_radius``) at ``point`` (on the table or off it): the camera's ray to the palm centre
    passes within a capsule's radius widened by the hand's (a hand partly hidden may be missed
    too)."""
    camera = np.asarray(camera, dtype=np.float64)
    gap = segment_distance(camera, np.asarray(point, dtype=np.float64), starts, ends)  # (S,)
    return bool(np.any(gap < radii + hand_radius))


def reaction_times(ages: np.ndarray, separation: SeparationConfig) -> np.ndarray:
    """(H,) T_r per hand: its report's age (s, a lost hand's since it was last seen) plus the
    check period plus the controller's cycle."""
    ages = np.asarray(ages, dtype=np.float64)
    return ages + separation.supervisor_period + separation.robot_latency


def hand_fractions(
    q: np.ndarray,
    qd: np.ndarray,
    hands: np.ndarray,
    reaction: np.ndarray,
    workcell: Workcell,
    separation: SeparationConfig,
    deceleration: float,
    hand_radius: float = 0.05,
    position_uncertainty: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Per hand (H,): the largest slider fraction in [0, 1] at which the arm at ``q`` moving
    with ``k qd`` keeps S_p to every capsule (1 for unseen, NaN, hands; 0: not even at rest),
    and the S_p (m) it needs at the binding capsule at that fraction. ``position_uncertainty``
    (H,): each hand's Z_d (m; NaN: the separation's ``position_uncertainty``)."""
    hands = np.asarray(hands, dtype=np.float64).reshape(-1, 3)
    qd = np.asarray(qd, dtype=np.float64)
    base = base_transform(workcell.robot)
    starts, ends, radii = arm_segments(q, base)
    starts2, ends2, _ = arm_segments(q + FD_STEP * qd, base)
    seen = np.isfinite(hands).all(axis=1)
    points = np.where(seen[:, None], hands, 0.0)[:, None, :]  # (H, 1, 3)
    velocity, direction, distance = closest_point_velocity(
        starts, ends, starts2, ends2, FD_STEP, points
    )  # (H, S, 3), (H, S, 3), (H, S)
    toward = np.maximum(np.sum(velocity * direction, axis=-1), 0.0)
    gap = distance - radii - hand_radius
    stop = float(stopping_time(qd, deceleration))
    t_r = np.asarray(reaction, dtype=np.float64)[:, None]
    z_d = np.full(len(hands), separation.position_uncertainty)
    if position_uncertainty is not None:
        stated = np.asarray(position_uncertainty, dtype=np.float64).reshape(-1)
        z_d = np.where(np.isfinite(stated), stated, z_d)
    constant = separation.constant - separation.position_uncertainty + z_d  # (H,)
    k = protective_fraction(gap, toward, stop, separation, t_r, constant[:, None])  # (H, S)
    binding = np.argmin(k, axis=1)
    rows = np.arange(len(hands))
    best = np.where(seen, k[rows, binding], 1.0)
    kk = np.clip(best, 0.0, 1.0)
    required = protective_distance(kk * toward[rows, binding], kk * stop, separation,
                                   t_r[:, 0], constant)  # fmt: skip
    return best, np.where(seen, required, 0.0)


class SsmSupervisor(ModeSupervisor):
    """The SSM mode's supervisor (module docstring); the loop's API of
    :class:`~forehand.hrc.safety.base.ModeSupervisor`."""

    mode = "ssm"

    def __init__(self, workcell: Workcell, *args, **kwargs) -> None:
        super().__init__(workcell, *args, **kwargs)
        self.separation = ssm_separation(self.settings.ssm, self.check_period)
        self._last_seen = np.full((2, 3), np.nan)
        self._last_seen_time = np.full(2, -math.inf)
        self._last_seen_bound = np.full(2, np.nan)  # its Z_d as its report stated (NaN: none)
        self._last_hidden_time = np.full(2, -math.inf)  # the arm could hide it, last at
        self._camera = np.asarray(workcell.camera.position, dtype=np.float64)
        self._held_qd: np.ndarray | None = None  # the move interrupted by the current pause
        self._last_danger = -math.inf
        self._raise_since = math.inf
        self._hold_cause = DISTANCE
        self._slow_cause = DISTANCE
        self.lost_hands = np.zeros(2, dtype=bool)  # at the latest update

    def motion_changed(self) -> None:
        self._held_qd = None

    def _remembered(
        self, seen_time: float, hands: np.ndarray, q: np.ndarray, bounds: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The hands with lost ones at their last position (module docstring: while the arm
        could hide them, then ``lost_seconds``), the extra age (s) of each since it was last
        seen, and each one's Z_d as stated (``bounds`` (2,) now; a lost one's when last seen;
        NaN: none stated)."""
        seen = np.isfinite(hands).all(axis=1)
        self._last_seen[seen] = hands[seen]
        self._last_seen_bound[seen] = bounds[seen]
        self._last_seen_time[seen] = seen_time
        self._last_hidden_time[seen] = seen_time
        age = seen_time - self._last_seen_time
        known = ~seen & np.isfinite(self._last_seen_time)
        table = self.workcell.table
        half = (table.length / 2, table.width / 2)
        segments = None
        for h in np.flatnonzero(known):
            point = self._last_seen[h]
            if segments is None:
                segments = arm_segments(q, self._base)
            if abs(point[0]) > half[0] - EDGE_MARGIN or abs(point[1]) > half[1] - EDGE_MARGIN:
                # At the edge or off the table it may have left the view, but not while the
                # arm hides the very place it was last seen: it may be there still; nor, for
                # EDGE_HOLD s, while the arm's shadow (on the table or off it) is within v_h
                # times its age of it: a hand that came in under the arm (shifts 1000000 and
                # 1000011: hidden 1.0-1.4 s, 0.2-0.3 m from where last seen).
                hidden = spot_hidden(point, *segments, self._camera, self.config.hand_radius)
                if not hidden and age[h] <= EDGE_HOLD:
                    reach = self.separation.human_speed * age[h]
                    hidden = table_shadow_within(point, reach, *segments, self._camera,
                                                 (math.inf, math.inf),
                                                 self.config.hand_radius)  # fmt: skip
            else:  # judged again every check: the arm may come to hide where the hand could be
                hidden = table_shadow_within(point, self.separation.human_speed * age[h],
                                             *segments, self._camera, half,
                                             self.config.hand_radius)  # fmt: skip
            if hidden:
                self._last_hidden_time[h] = seen_time
        lost = known & (seen_time - self._last_hidden_time <= self.separation.hold_unseen)
        out = hands.copy()
        out[lost] = self._last_seen[lost]
        self.lost_hands = lost
        return out, np.where(lost, age, 0.0), np.where(lost, self._last_seen_bound, bounds)

    def update(
        self,
        time: float,
        q: np.ndarray,
        target_workpiece: int | None,
        hands_m,
        qd: np.ndarray | None = None,
        speed_fraction: float = 1.0,
        *,
        move_qd: np.ndarray | None = None,
        true_hands: np.ndarray | None = None,
    ) -> bool:
        """Observe at ``time`` (see :meth:`PflSupervisor.update`; ``true_hands`` is unused:
        SSM acts on what perception reports). Returns whether the robot must be paused."""
        self._clock(time)
        age, hands = self._report(time, hands_m, self.separation.perception_latency)
        q = np.asarray(q, dtype=np.float64)
        seen_hands = hands
        bounds = np.full(len(hands), np.nan)  # Z_d stated per hand (NaN: the settings')
        if isinstance(hands_m, HandReport) and hands_m.uncertainty_m is not None:
            bounds = np.asarray(hands_m.uncertainty_m, dtype=np.float64)
        if hands.shape == (2, 3):
            hands, lost_for, bounds = self._remembered(time - age, hands, q, bounds)
        else:
            lost_for = np.zeros(len(hands))
        self._observe_distance(q, seen_hands)
        functional = self._functional(time, q, target_workpiece, seen_hands)
        moving = qd is not None and float(np.max(np.abs(qd))) > MOVING_SPEED
        # The move to judge, at full slider: the arm's own (bounded until the next check),
        # while held the interrupted one, at rest the one it is about to start.
        if self.paused and self._held_qd is not None:
            nominal = self._held_qd
        elif moving and not self.paused:
            nominal = frame_bound_qd(np.asarray(qd, dtype=np.float64) / max(speed_fraction, 1e-9),
                                     self.workcell.robot, self.check_period)  # fmt: skip
        else:
            nominal = None if move_qd is None else np.asarray(move_qd, dtype=np.float64)
        limit = 1.0
        cause = NONE
        danger = False
        self.last_required = 0.0
        if nominal is not None and float(np.max(np.abs(nominal))) > MOVING_SPEED:
            limit = stop_time_fraction(nominal, self.stop_deceleration,
                                       self.settings.ssm.stopping_time)  # fmt: skip
            fractions, required = hand_fractions(
                q, nominal, hands, reaction_times(age + lost_for, self.separation),
                self.workcell, self.separation, self.stop_deceleration, self.config.hand_radius,
                bounds,
            )  # fmt: skip
            i = int(np.argmin(fractions))
            allowed = float(slider_settings(min(float(fractions[i]), limit)))
            self.last_required = float(required[i])
            danger = allowed < MIN_FRACTION
            if allowed < limit - 1e-9 or danger:
                cause = LOST_HAND if lost_for[i] > 0 else DISTANCE
            elif limit < 1.0:
                cause = REDUCED_SPEED
            self.allowed_fraction = allowed
        else:
            self.allowed_fraction = 1.0
        if danger:
            self._last_danger, self._hold_cause = time, cause
        distance_hold = time - self._last_danger < self.config.resume_after - 1e-9
        if distance_hold and not danger:
            cause = self._hold_cause  # the resume's hysteresis: still the hold's cause
        hold = functional or distance_hold
        if not hold and cause == NONE and self.speed_fraction < 1.0:
            cause = self._slow_cause  # slowed still, until the speed may rise again
        elif cause != NONE and not hold:
            self._slow_cause = cause
        if hold and not self.paused:
            # remember the move the pause interrupts (or would have started)
            self._held_qd = None if nominal is None else nominal.copy()
        self.last_cause = FUNCTIONAL if functional else cause
        if self.paused and not hold:
            self.speed_fraction, self._raise_since = self.allowed_fraction, time
        if self._hold(hold):
            return True
        self._held_qd = None
        self._set_speed(time, self.allowed_fraction)
        return False

