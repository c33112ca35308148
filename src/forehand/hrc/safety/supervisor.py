"""The safety supervisor under every planner: pause the robot while a hand is too close.

The arm is a chain of capsules around the segments between successive DH frame origins (base ->
shoulder -> ... -> flange, radii :data:`~forehand.hrc.arm.ur10e.LINK_RADII`) plus the tool, a
capsule of ``TOOL_LENGTH`` along the flange's z axis. A hand is a sphere of ``hand_radius``
around its palm centre. The robot must be paused while an observed hand is

* within ``distance`` of the arm or the tool (surface to surface), or
* within ``target_distance`` (in the table plane, from the hand's sphere to the square
  footprint) of the workpiece the robot is moving to or dwelling at, once the robot is on its
  *final approach* there: its tool tip within ``approach_distance`` of the tool tip's position
  in that workpiece's inspection pose (always while it dwells there),

and may resume once no hand has been too close for ``resume_after`` seconds (hysteresis, so a
hand hovering at the boundary does not make the robot stutter). Unseen hands (NaN rows) are
ignored: the supervisor acts on what the camera sees.

Why the target check is limited to the final approach: the person is protected by the arm check
everywhere; the target check keeps the robot from *arriving* where a hand works (from coming down
over a hand that the arm check would only catch at its last few centimetres). A robot that is at
home or still crossing the cell towards a busy workpiece endangers nobody there, and stopping it
far away only freezes it (and, for a planner that knows the hand will have left by the time the
robot arrives, defeats the plan). ``approach_distance = inf`` restores the check everywhere.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields

import numpy as np

from forehand.hrc.arm.ik import inspection_joints
from forehand.hrc.arm.recent_poses import RecentPoses, pose_key
from forehand.hrc.arm.ur10e import LINK_RADII, base_transform, forward_kinematics, link_frames
from forehand.hrc.cell.workcell import Workcell
from forehand.hrc.perception.hands import HandReport
from forehand.hrc.safety.causes import DISTANCE, FUNCTIONAL, LOST_HAND, NONE
from forehand.hrc.safety.separation import (  # noqa: F401  (SLIDER_STEPS: the tests' and planners')
    MIN_FRACTION,
    SLIDER_STEPS,
    SeparationConfig,
    closest_point_velocity,
    protective_distance,
    protective_fraction,
    slider_settings,
    stopping_time,
)

TOOL_LENGTH = 0.06  # m, the inspection camera along the flange's z axis
TOOL_RADIUS = 0.04  # m
MOVING_SPEED = 1e-3  # rad/s: slower than this on every joint, the arm is at rest
EDGE_MARGIN = 0.06  # m: a hand lost this close to the table's edge (or off it) has left the view


@dataclass(frozen=True)
class SafetyConfig:
    """Distances in metres, times in seconds (see the module docstring)."""

    distance: float = 0.20  # hand sphere to any arm link capsule or the tool
    target_distance: float = 0.10  # hand sphere to the target workpiece's footprint (xy)
    # The target check applies while the tool tip is this close to its inspection position (the
    # final approach and the dwell); inf = wherever the robot is.
    approach_distance: float = 0.30
    resume_after: float = 0.3  # hands clear for this long before the robot resumes
    hand_radius: float = 0.05

    def __post_init__(self) -> None:
        for f in fields(self):
            value = getattr(self, f.name)
            if isinstance(value, bool) or not isinstance(value, int | float):
                raise ValueError(f"SafetyConfig.{f.name} must be a number, got {value!r}")
            finite = math.isfinite(value) or (f.name == "approach_distance" and value > 0)
            if not (finite and value >= 0):
                raise ValueError(f"SafetyConfig.{f.name} must be finite and >= 0, got {value}")


_RECENT_SEGMENTS = RecentPoses(4)


def arm_segments(q: np.ndarray, base: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Capsules of the arm and tool at ``q`` (..., 6): starts (..., 7, 3), ends (..., 7, 3) and
    radii (7,) in the world frame. The last few single poses' results are remembered: within
    one loop step the supervisor, the tracker's occlusion test and the distances ask for the
    same two or three poses."""
    q = np.asarray(q, dtype=np.float64)
    if q.shape != (6,):
        return _arm_segments(q, base)
    hit = _RECENT_SEGMENTS.get(pose_key(q, base),
                               lambda: tuple(a.copy() for a in _arm_segments(q, base)))
    return tuple(a.copy() for a in hit)


def _arm_segments(q: np.ndarray, base: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    frames = link_frames(q, base)  # (..., 7, 4, 4)
    origins = frames[..., :3, 3]
    flange, tool_axis = origins[..., -1, :], frames[..., -1, :3, 2]
    starts = np.concatenate([origins[..., :-1, :], flange[..., None, :]], axis=-2)
    ends = np.concatenate(
        [origins[..., 1:, :], (flange + TOOL_LENGTH * tool_axis)[..., None, :]], axis=-2
    )
    return starts, ends, np.append(LINK_RADII, TOOL_RADIUS)


def hand_arm_distance(
    q: np.ndarray, hands_m: np.ndarray, workcell: Workcell, hand_radius: float = 0.05
) -> np.ndarray:
    """Surface distance (m) from the nearest seen hand to the arm or tool: ``q`` (..., 6), hands
    (..., H, 3) with NaN rows for unseen hands; ``inf`` where no hand is seen; negative when
    they overlap."""
    starts, ends, radii = arm_segments(q, base_transform(workcell.robot))
    hands = np.asarray(hands_m, dtype=np.float64)
    p = hands[..., :, None, :]  # (..., H, 1, 3)
    a, d = starts[..., None, :, :], (ends - starts)[..., None, :, :]  # (..., 1, S, 3)
    length2 = np.maximum(np.sum(d * d, axis=-1), 1e-18)
    t = np.clip(np.sum((p - a) * d, axis=-1) / length2, 0.0, 1.0)
    gap = np.linalg.norm(p - (a + t[..., None] * d), axis=-1) - radii - hand_radius  # (..., H, S)
    gap = np.where(np.isnan(gap), np.inf, gap)
    return gap.min(axis=(-2, -1))


def footprint_distance(
    points_xy: np.ndarray, footprint: tuple[float, float, float, float]
) -> np.ndarray:
    """(m,) table-plane distance of points (m, 2) to a square footprint ``(x0, y0, x1, y1)``;
    0 inside it, NaN for NaN points."""
    x0, y0, x1, y1 = footprint
    dx = np.maximum(np.maximum(x0 - points_xy[:, 0], points_xy[:, 0] - x1), 0.0)
    dy = np.maximum(np.maximum(y0 - points_xy[:, 1], points_xy[:, 1] - y1), 0.0)
    return np.hypot(dx, dy)


def hand_footprint_distance(
    hands_m: np.ndarray, footprint: tuple[float, float, float, float], hand_radius: float = 0.05
) -> float:
    """Table-plane distance (m) from the nearest seen hand's sphere to a square footprint
    ``(x0, y0, x1, y1)``; ``inf`` when no hand is seen."""
    hands = np.asarray(hands_m, dtype=np.float64).reshape(-1, 3)
    gap = footprint_distance(hands[:, :2], footprint) - hand_radius
    gap = gap[np.isfinite(gap)]
    return float(gap.min()) if len(gap) else math.inf


class SupervisorClock:
    """What every mode's supervisor does the same way with time: counting the paused seconds
    between updates (refusing a clock that goes backwards) and the slider's hysteresis (slow
    down at once, speed up only after ``config.resume_after`` s of room for it, so a hand at a
    boundary does not make the arm surge and brake). Needs ``_last_time``, ``paused``,
    ``paused_seconds``, ``speed_fraction``, ``_raise_since`` and ``config.resume_after``."""

    def _clock(self, time: float) -> None:
        if self._last_time is not None:
            if time < self._last_time:
                raise ValueError(f"time went backwards: {time} after {self._last_time}")
            if self.paused:
                self.paused_seconds += time - self._last_time
        self._last_time = time

    def _set_speed(self, time: float, allowed: float) -> None:
        if allowed < self.speed_fraction:
            self.speed_fraction, self._raise_since = allowed, math.inf
        elif allowed > self.speed_fraction:
            if not math.isfinite(self._raise_since) or self._raise_since > time:
                self._raise_since = time
            if time - self._raise_since >= self.config.resume_after - 1e-9:
                self.speed_fraction, self._raise_since = allowed, math.inf
        else:
            self._raise_since = math.inf


class SafetySupervisor(SupervisorClock):
    """Decides every step whether the robot must be paused, and keeps the run's counters:
    ``safety_stops`` (pause onsets), ``paused_seconds`` and ``min_distance`` (reported hand to
    arm).

    Two rules, whichever is stricter (module docstring): the static clearances of
    :class:`SafetyConfig` always, and while the arm moves the protective separation distance of
    speed and separation monitoring (:mod:`forehand.hrc.safety.separation`), from the arm's
    joint speeds ``qd``, its stop deceleration and the age of the hand report. A hand that was
    seen and is no longer (occluded by the arm, a tracker dropout) is assumed where it was last
    seen for ``SeparationConfig``'s ``hold_unseen`` seconds, coming closer at the human speed.
    """

    def __init__(
        self,
        workcell: Workcell,
        config: SafetyConfig | None = None,
        separation: SeparationConfig | None = None,
        stop_deceleration: float | None = None,
    ) -> None:
        self.workcell = workcell
        self.config = config or SafetyConfig()
        self.separation = separation or SeparationConfig()
        self.stop_deceleration = float(stop_deceleration or workcell.robot.stop_deceleration)
        self._footprints = [piece.footprint() for piece in workcell.workpieces]
        self._base = base_transform(workcell.robot)
        self._inspection_tips = np.array(
            [self.tool_tip(q) for q in inspection_joints(workcell)]
        ).reshape(-1, 3)
        self.paused = False
        self.safety_stops = 0
        self.paused_seconds = 0.0
        self.min_distance = math.inf
        self.last_distance = math.inf  # hand to arm at the latest update
        self.last_required = self.config.distance  # the separation the arm needed then
        self.last_target_distance = math.inf
        self.last_approach_distance = math.inf  # tool tip to the target's inspection tip
        self._last_time: float | None = None
        self._last_danger = -math.inf
        self._last_seen = np.full((2, 3), np.nan)  # where each hand was last seen
        self._last_seen_time = np.full(2, -math.inf)
        self._camera = np.asarray(workcell.camera.position, dtype=np.float64)
        self._pause_qd = np.zeros(6)  # full-slider joint speeds when the current pause began
        # Speed and separation monitoring by the speed slider: the arm near a hand moves slowly
        # where it could not move fast, and stops only where even MIN_FRACTION is too fast.
        self.allowed_fraction = 1.0  # the fastest protective setting at the latest update
        self.speed_fraction = 1.0  # what the arm must run at now
        self._raise_since = -math.inf
        # Where the time goes (forehand.hrc.safety.causes): the cause of the latest hold or
        # slow-down; strict has no contact sensing.
        self.last_cause = NONE
        self._hold_cause = DISTANCE
        self.contacts = 0

    def tool_tip(self, q: np.ndarray) -> np.ndarray:
        """(3,) world position of the tool's tip at joint pose ``q``."""
        flange = forward_kinematics(np.asarray(q, dtype=np.float64), self._base)
        return flange[:3, 3] + TOOL_LENGTH * flange[:3, 2]

    def danger(
        self,
        q: np.ndarray,
        target_workpiece: int | None,
        hands_m: np.ndarray,
        qd: np.ndarray | None = None,
        report_age: float | np.ndarray = 0.0,
    ) -> bool:
        """Whether the arm must stop now (no hysteresis; updates ``last_*`` and
        ``allowed_fraction``).

        ``qd`` (6,): the joint speeds the arm moves (or would move) with at full slider; None or
        0: at rest, only the static clearances apply. ``report_age``: how old the hands are (s,
        one or per hand). The arm must stop when a static clearance is violated, or when even
        at the slowest slider setting (``MIN_FRACTION``) the protective separation distance is
        not kept; otherwise ``allowed_fraction`` is the fastest slider setting that keeps it.
        ``last_target_distance`` is the hand-to-target distance while the target check applies
        (on the final approach, module docstring), else inf."""
        c = self.config
        hands = np.asarray(hands_m, dtype=np.float64).reshape(-1, 3)
        self.last_distance = float(hand_arm_distance(q, hands, self.workcell, c.hand_radius))
        self.last_required = c.distance
        self.allowed_fraction = 1.0
        too_close = self.last_distance < c.distance
        moving = qd is not None and float(np.max(np.abs(qd))) > MOVING_SPEED
        if moving and np.isfinite(hands).all(axis=1).any():
            fraction, required = self._fastest_protective(q, np.asarray(qd, float), hands,
                                                          report_age)  # fmt: skip
            self.last_required = max(c.distance, required)
            self.allowed_fraction = float(slider_settings(fraction))
            too_close |= self.allowed_fraction < MIN_FRACTION
        self.last_target_distance = math.inf
        self.last_approach_distance = math.inf
        if target_workpiece is not None:
            if not 0 <= target_workpiece < len(self._footprints):
                raise ValueError(
                    f"target_workpiece {target_workpiece} is not one of the workcell's "
                    f"{len(self._footprints)} workpieces"
                )
            tip = self._inspection_tips[target_workpiece]
            self.last_approach_distance = float(np.linalg.norm(self.tool_tip(q) - tip))
            if self.last_approach_distance <= c.approach_distance:
                footprint = self._footprints[target_workpiece]
                self.last_target_distance = hand_footprint_distance(hands, footprint, c.hand_radius)
        return too_close or self.last_target_distance < c.target_distance

    def _fastest_protective(self, q, qd, hands, report_age) -> tuple[float, float]:
        """The largest slider fraction ``k`` in [0, 1] at which every seen hand keeps the
        protective separation distance from every arm capsule, for the arm moving with ``k qd``,
        and the distance that needs at the binding capsule (m).

        At fraction ``k`` the speed toward the hand and the stopping time both scale with ``k``:
        S_p(k) = v_h (T_r + k T_s) + k v T_r + k^2 v T_s / 2 + C + Z_d + Z_r, a quadratic in
        ``k``; the gap must be at least that."""
        sep = self.separation
        starts, ends, radii = arm_segments(q, self._base)
        h = 0.01  # s: capsule velocities by a forward difference along qd
        starts2, ends2, _ = arm_segments(q + h * qd, self._base)
        stop = float(stopping_time(qd, self.stop_deceleration))
        ages = np.broadcast_to(np.asarray(report_age, dtype=np.float64), (len(hands),))
        best, required = 1.0, self.config.distance
        for point, age in zip(hands, ages):
            if not np.isfinite(point).all():
                continue
            t_r = sep.reaction_time + max(0.0, float(age) - sep.perception_latency)
            velocity, direction, distance = closest_point_velocity(
                starts, ends, starts2, ends2, h, point
            )
            v = np.maximum(np.sum(velocity * direction, axis=-1), 0.0)  # (S,) toward the hand
            gap = distance - radii - self.config.hand_radius
            k = protective_fraction(gap, v, stop, sep, t_r)
            i = int(np.argmin(k))
            if k[i] < best or required == self.config.distance:
                best = min(best, float(k[i]))
                kk = max(float(k[i]), 0.0)
                required = float(protective_distance(kk * v[i], kk * stop, sep, t_r))
        return best, required

    def motion_changed(self) -> None:
        """The held arm's interrupted move was dropped (a new target): a resume is judged at
        the static clearances from here on, not at the old move's speed and direction."""
        self._pause_qd = np.zeros(6)

    def _remembered(self, time: float, hands: np.ndarray, q: np.ndarray) -> np.ndarray:
        """The seen hands, plus lost hands at their last position, their reports ageing (so the
        separation they need grows at the human speed): for ``hold_unseen`` s, and beyond that
        up to ``hold_occluded`` s while the hand could be where the arm hides the table from the
        camera (a place within ``v_h`` times its age of where it was last seen). A hand last seen
        at the table's edge or off it has left the view: it is held ``hold_unseen`` only."""
        seen = np.isfinite(hands).all(axis=1)
        self._last_seen[seen] = hands[seen]
        self._last_seen_time[seen] = time
        age = time - self._last_seen_time
        lost = ~seen & (age <= self.separation.hold_occluded)
        for h in np.flatnonzero(lost & (age > self.separation.hold_unseen)):
            # Judged again every step: the arm may come to hide where the hand could be.
            point = self._last_seen[h]
            lost[h] = not self._at_edge(point) and self._could_hide(
                point, self.separation.human_speed * age[h], q
            )
        out = hands.copy()
        out[lost] = self._last_seen[lost]
        return out, np.where(lost, age, 0.0)

    def _at_edge(self, point: np.ndarray) -> bool:
        table = self.workcell.table
        return bool(abs(point[0]) > table.length / 2 - EDGE_MARGIN
                    or abs(point[1]) > table.width / 2 - EDGE_MARGIN)  # fmt: skip

    def _could_hide(self, point: np.ndarray, radius: float, q: np.ndarray) -> bool:
        """Whether the arm at ``q`` hides from the overhead camera some place within ``radius``
        of ``point`` at the point's height: the distance from ``point`` to the arm's shadow cast
        from the camera onto that plane (each capsule's axis projected, its radius scaled by the
        projection and widened by the hand's), at most ``radius``."""
        starts, ends, radii = arm_segments(q, self._base)
        camera, height = self._camera, float(point[2])

        def cast(p):  # onto z = height, along the ray from the camera
            scale = (height - camera[2]) / np.minimum(p[:, 2] - camera[2], -1e-6)
            return camera[:2] + (p[:, :2] - camera[:2]) * scale[:, None], scale

        a, scale_a = cast(starts)
        b, scale_b = cast(ends)
        d = b - a
        t = np.clip(np.sum((point[:2] - a) * d, axis=1) / np.maximum(np.sum(d * d, axis=1), 1e-18),
                    0.0, 1.0)  # fmt: skip
        gap = np.linalg.norm(point[:2] - (a + t[:, None] * d), axis=1)
        width = radii * np.maximum(scale_a, scale_b) + self.config.hand_radius
        return bool(np.any(gap - width <= min(radius, 1.0)))

    def update(
        self,
        time: float,
        q: np.ndarray,
        target_workpiece: int | None,
        hands_m: np.ndarray | HandReport,
        qd: np.ndarray | None = None,
        speed_fraction: float = 1.0,
        *,
        move_qd: np.ndarray | None = None,
        true_hands: np.ndarray | None = None,
    ) -> bool:
        """Observe the hands at ``time`` (s): a :class:`HandReport` (its age counts in the
        reaction time) or (2, 3) positions seen now; ``qd`` the arm's joint speeds (None: at
        rest) under the slider ``speed_fraction``. ``move_qd`` and ``true_hands`` (the other
        modes') are ignored: the strict rules are today's. Returns True while the robot must be paused;
        otherwise :attr:`speed_fraction` is the slider setting the arm must run at (slowed at
        once, sped up again only after ``resume_after`` s of room for the faster setting)."""
        self._clock(time)
        if isinstance(hands_m, HandReport):
            age, hands = max(0.0, time - hands_m.time), hands_m.positions_m
        else:
            age, hands = 0.0, np.asarray(hands_m, dtype=np.float64).reshape(-1, 3)
        seen_hands, lost_for = hands, None
        if hands.shape == (2, 3):  # one report of both hands: remember the lost ones
            hands, lost_for = self._remembered(time - age, hands, q)
            age = age + lost_for
        # Judge the move at full slider: the speeds now divided by the slider, or, while held,
        # the move as it was when the pause began.
        if self.paused:
            nominal = self._pause_qd
        elif qd is None:
            nominal = None
        else:
            nominal = np.asarray(qd, dtype=np.float64) / max(speed_fraction, 1e-9)
        too_close = self.danger(q, target_workpiece, hands, nominal, age)
        self.min_distance = min(self.min_distance, self.last_distance)
        if too_close:
            self._hold_cause = self._cause(q, target_workpiece, seen_hands, nominal, age,
                                           lost_for)  # fmt: skip
            self._last_danger = time
            if not self.paused:
                self.paused = True
                self.safety_stops += 1
                self._pause_qd = np.zeros(6) if nominal is None else nominal
        elif self.paused and time - self._last_danger >= self.config.resume_after - 1e-9:
            self.paused = False
            self.speed_fraction = self.allowed_fraction
            self._raise_since = time
        if not self.paused:
            self._set_speed(time, self.allowed_fraction)
        slowed = DISTANCE if self.speed_fraction < 1.0 else NONE  # the slider is SSM's
        self.last_cause = self._hold_cause if self.paused else slowed
        return self.paused

    def _cause(self, q, target_workpiece, seen_hands, nominal, age, lost_for) -> int:
        """Why the arm is stopped now (forehand.hrc.safety.causes): the target rule, a seen
        hand too close, or only a lost hand's assumed place (judged again without it)."""
        if self.last_target_distance < self.config.target_distance:
            return FUNCTIONAL
        if lost_for is None or not np.any(lost_for > 0):
            return DISTANCE
        saved = (self.last_distance, self.last_required, self.allowed_fraction,
                 self.last_target_distance, self.last_approach_distance)  # fmt: skip
        seen_only = self.danger(q, target_workpiece, seen_hands, nominal, age - lost_for)
        (self.last_distance, self.last_required, self.allowed_fraction,
         self.last_target_distance, self.last_approach_distance) = saved  # fmt: skip
        return DISTANCE if seen_only else LOST_HAND
