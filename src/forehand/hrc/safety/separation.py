"""Speed and separation monitoring (ISO/TS 15066): the protective separation distance.

While the arm moves, the separation between the person and the arm must never fall below the
protective separation distance

    S_p = S_h + S_r + S_s + C + Z_d + Z_r

* ``S_h = v_h (T_r + T_s)``: how far the hand can come while the system reacts (``T_r``) and the
  arm stops (``T_s``), at the approach speed ``v_h`` (1.6 m/s, ISO 13855's walking speed, as
  ISO/TS 15066 uses it by default);
* ``S_r = v_r T_r``: how far the arm comes toward the hand while the system reacts, at ``v_r``,
  the speed of the arm's nearest point toward the hand;
* ``S_s``: how far it comes while stopping: at a constant deceleration over ``T_s`` it covers
  ``v_r T_s / 2``;
* ``C``: intrusion (fingers beyond the tracked palm sphere), ``Z_d``: the hand's position
  uncertainty (perception), ``Z_r``: the arm's position uncertainty.

``T_r`` is the perception latency (the hand the supervisor sees is that old) plus one
supervisor period plus the robot controller's command latency; ``T_s`` comes from the arm's
joint speeds and the stop's joint deceleration (a ``stopJ``: the fastest joint sets the time).

Once a stop has been commanded the reaction has happened: at a later instant the arm still
needs ``v_h T_s' + S_s' + C + Z_d + Z_r`` with the *remaining* stopping time and distance (and the
part of ``T_r`` not yet elapsed). :func:`protective_distance` takes that as ``reaction_left``; a
*separation violation* is the true separation falling below it while the arm moves.

A robot at rest is not a hazard of motion: the supervisor keeps only its static clearance then
(:class:`~forehand.hrc.safety.supervisor.SafetyConfig`). A held arm resumes when the separation
would be protective for it moving as it moved when it was stopped, or at a half, a quarter or a
tenth of that speed (the loop then re-sends the move at that speed): near a hand the arm goes on
slowly instead of stopping again as soon as it is up to speed.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields

import numpy as np

from forehand.hrc.arm.stopping import stopping_time  # noqa: F401  (the separation's T_s)

# The speed slider's settings (fractions of the planned speed) the supervisor uses; below the
# slowest, the arm stops.
SLIDER_STEPS = (1.0, 0.8, 0.6, 0.45, 0.35, 0.25, 0.18, 0.12, 0.08)
MIN_FRACTION = SLIDER_STEPS[-1]
# The settings slowest first, after a 0 for "stop": slider_settings looks them up.
SLIDER_SETTINGS = np.concatenate([[0.0], np.sort(np.asarray(SLIDER_STEPS, dtype=np.float64))])
SLIDER_SETTINGS.setflags(write=False)


@dataclass(frozen=True)
class SeparationConfig:
    """Speed and separation monitoring settings (metres, seconds, m/s)."""

    human_speed: float = 1.6  # v_h, ISO 13855 / ISO/TS 15066 default approach speed
    # T_r = perception_latency + supervisor_period + robot_latency
    perception_latency: float = 0.05  # camera exposure + tracking: the hand seen is this old
    supervisor_period: float = 1.0 / 30.0  # one camera frame
    robot_latency: float = 0.008  # one UR controller cycle (125 Hz)
    intrusion: float = 0.05  # C: fingers reach about 5 cm beyond the palm sphere
    # Z_d: the hand position error of perception: the simulated tracker's 1 cm per axis is a
    # 3D error under 4 cm 99.7 % of the time
    position_uncertainty: float = 0.04
    robot_uncertainty: float = 0.005  # Z_r: the arm's position error
    # A hand seen and then lost (occluded by the arm, a tracker dropout) is assumed where it was
    # last seen for this long, its report ageing (so coming closer at the human speed).
    hold_unseen: float = 0.5
    # ... and up to this long while the arm hides that spot from the overhead camera (a hand
    # under the arm is not gone because it is not seen; bounded, so a person who really left
    # does not hold the arm forever).
    hold_occluded: float = 15.0

    def __post_init__(self) -> None:
        for f in fields(self):
            value = getattr(self, f.name)
            if isinstance(value, bool) or not isinstance(value, int | float):
                raise ValueError(f"SeparationConfig.{f.name} must be a number, got {value!r}")
            if not (math.isfinite(value) and value >= 0):
                raise ValueError(f"SeparationConfig.{f.name} must be finite and >= 0, got {value}")

    @property
    def reaction_time(self) -> float:
        """T_r (s): from the hand's motion to the arm starting to stop."""
        return self.perception_latency + self.supervisor_period + self.robot_latency

    @property
    def constant(self) -> float:
        """C + Z_d + Z_r (m)."""
        return self.intrusion + self.position_uncertainty + self.robot_uncertainty


def protective_distance(
    toward_speed: np.ndarray | float,
    stop_seconds: np.ndarray | float,
    config: SeparationConfig,
    reaction_left: np.ndarray | float | None = None,
    constant: np.ndarray | float | None = None,
) -> np.ndarray:
    """S_p (m) for an arm approaching at ``toward_speed`` (m/s, clipped at 0) that needs
    ``stop_seconds`` to stop; ``reaction_left`` (s) replaces T_r once the reaction is under way
    (0 after the stop was commanded); ``constant`` (m, broadcast) replaces C + Z_d + Z_r (a
    hand whose report states its own Z_d)."""
    v_r = np.maximum(np.asarray(toward_speed, dtype=np.float64), 0.0)
    t_s = np.maximum(np.asarray(stop_seconds, dtype=np.float64), 0.0)
    t_r = config.reaction_time if reaction_left is None else np.maximum(reaction_left, 0.0)
    s_h = config.human_speed * (t_r + t_s)
    s_r = v_r * t_r
    s_s = 0.5 * v_r * t_s
    return s_h + s_r + s_s + (config.constant if constant is None else constant)


def slider_settings(fraction: np.ndarray) -> np.ndarray:
    """(...) the fastest of ``SLIDER_STEPS`` at or below each ``fraction`` (...); 0 below the
    slowest (the arm must stop)."""
    fraction = np.asarray(fraction, dtype=np.float64)
    count = np.searchsorted(SLIDER_SETTINGS[1:], fraction + 1e-12, side="right")
    return SLIDER_SETTINGS[count]


def protective_fraction(
    gap: np.ndarray,
    toward: np.ndarray,
    stop_time: np.ndarray,
    separation: SeparationConfig,
    reaction_time: float | np.ndarray | None = None,
    constant: float | np.ndarray | None = None,
) -> np.ndarray:
    """(...) the largest slider fraction ``k`` in [0, 1] at which a capsule ``gap`` m from a
    hand (surface to surface), whose nearest point comes toward it at ``toward`` m/s and which
    needs ``stop_time`` s to stop at full slider, keeps the protective separation distance
    S_p(k) = v_h (T_r + k T_s) + k v T_r + k^2 v T_s / 2 + C + Z_d + Z_r (broadcast): the speed
    toward the hand and the stopping time both scale with ``k``. 0 when even at rest it would
    not. ``constant`` (m, broadcast) replaces C + Z_d + Z_r."""
    t_r = separation.reaction_time if reaction_time is None else reaction_time
    v, t_s = np.maximum(toward, 0.0), stop_time
    qa = 0.5 * v * t_s
    qb = separation.human_speed * t_s + v * t_r
    qc = separation.human_speed * t_r - gap
    qc = qc + (separation.constant if constant is None else constant)
    disc = np.sqrt(np.maximum(qb * qb - 4 * qa * qc, 0.0))
    with np.errstate(divide="ignore", invalid="ignore"):
        root = np.where(qa > 1e-12, (-qb + disc) / np.maximum(2 * qa, 1e-12),
                        np.where(qb > 1e-12, -qc / np.maximum(qb, 1e-12), np.inf))  # fmt: skip
    return np.where(qc <= 0, np.minimum(root, 1.0), 0.0)


def closest_point_velocity(
    starts: np.ndarray,
    ends: np.ndarray,
    starts_next: np.ndarray,
    ends_next: np.ndarray,
    dt: float,
    point: np.ndarray,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """For each capsule axis (..., 3) and ``point`` (..., 3) (broadcast): the velocity (..., 3)
    of the axis point nearest ``point``, from the axes now and ``dt`` later, the unit direction
    (..., 3) from it to ``point`` and the distance (...) between them."""
    d = ends - starts
    length2 = np.maximum(np.sum(d * d, axis=-1), 1e-18)
    t = np.clip(np.sum((point - starts) * d, axis=-1) / length2, 0.0, 1.0)
    here = starts + t[..., None] * d
    there = starts_next + t[..., None] * (ends_next - starts_next)
    offset = point - here
    distance = np.linalg.norm(offset, axis=-1)
    return (there - here) / dt, offset / np.maximum(distance, 1e-9)[..., None], distance
