"""Hand tracks on the table: a forecast's key points as sampled paths in time.

Per hand, the *usable* key points are those whose existence probability is at least
``probability_threshold`` and whose position is finite (NaN positions are unknown: skipped with a
warning). The hand is assumed to move along the straight segment from one usable key point to
the next usable one (skipping, i.e. bridging, unusable key points in between) at constant speed,
position and time interpolated linearly, taking at most ``max_move_seconds`` (a human reach): over
a longer gap (in practice the one before a contact seconds away) the hand waits at the earlier key
point for ``persist_seconds``, its whereabouts are then unknown, and it reaches the later point in
the last ``max_move_seconds`` before it (an unknown stretch occupies nothing). After the contact
key point (if usable) it stays at the contact point for ``hold_after_contact`` seconds, and after
the last usable key point (or the hold) for ``persist_seconds``; before the first usable key
point and after that nothing is assumed. This track is sampled at most ``sample_spacing`` metres
and ``sample_interval`` seconds apart (key points are always samples).

Forecast positions are table-plane metres (``positions_m``, or ``positions_px`` back-projected
through the camera); :func:`anchor_to_observed` shifts each forecast hand onto the hand seen now.
"""

from __future__ import annotations

import math
import warnings

import numpy as np

from forehand.forecasting.forecast import HandForecast
from forehand.hrc.cell.camera import Camera
from forehand.hrc.planning.occupancy_config import OccupancyConfig

CONTACT_KEY = 4
NUM_KEYS = 5

Track = tuple[np.ndarray, np.ndarray]  # (times (m,), table-plane points (m, 2)); NaN = unknown


def _check_frame(forecast: HandForecast, camera: Camera) -> None:
    forecast_size = tuple(int(v) for v in forecast.frame_size)
    if forecast_size != tuple(camera.size):
        raise ValueError(
            f"forecast frame_size {forecast_size} (height, width) does not match the camera's "
            f"image size {tuple(camera.size)}"
        )


def hand_points_m(forecast: HandForecast, camera: Camera, height: float = 0.0) -> np.ndarray:
    """(2, 5, 2) table-plane points (metres, world x, y) of both hands at the five key times.

    Uses ``forecast.positions_m`` when present; otherwise back-projects ``positions_px`` through
    ``camera`` onto the plane z = ``height``, which needs the forecast's ``frame_size`` to be the
    camera's image size (ValueError naming both otherwise). Unknown points are NaN.
    """
    if forecast.positions_m is not None:
        points = np.asarray(forecast.positions_m, dtype=np.float64)
        if points.shape != (2, NUM_KEYS, 2):
            raise ValueError(f"forecast positions_m must have shape (2, 5, 2), got {points.shape}")
        return points.copy()
    _check_frame(forecast, camera)
    pixels = np.asarray(forecast.positions_px, dtype=np.float64)
    if pixels.shape != (2, NUM_KEYS, 2):
        raise ValueError(f"forecast positions_px must have shape (2, 5, 2), got {pixels.shape}")
    with np.errstate(invalid="ignore"):
        world = camera.pixel_to_plane(pixels, height)
    return world[..., :2]


def anchor_to_observed(
    forecast: HandForecast, hands_now_m: np.ndarray, camera: Camera, threshold: float = 0.5
) -> HandForecast:
    """The forecast with each hand's key points shifted so that its first key point (p3, one
    frame after the observation) lies on the hand seen now: the forecaster is kept for where
    the hand *goes*, the perception (which the safety supervisor needs anyway, and which is
    far more precise) for where it *is*. A hand not seen now (NaN row), or whose p3 is unlikely
    or unknown, is left as forecast. ``hands_now_m``: (2, 3) or (2, 2) metres."""
    points = hand_points_m(forecast, camera)  # (2, 5, 2)
    now = np.asarray(hands_now_m, dtype=np.float64).reshape(2, -1)[:, :2]
    existence = np.asarray(forecast.existence, dtype=np.float64)
    for hand in range(2):
        seen = np.isfinite(now[hand]).all()
        first = points[hand, 0]
        if seen and np.isfinite(first).all() and existence[hand, 0] >= threshold:
            points[hand] += now[hand] - first
    return forecast.with_table_positions(points)


def key_times(forecast: HandForecast) -> np.ndarray:
    """(5,) absolute key times (s): ``t0`` plus the key offsets, checked finite and ordered."""
    offsets = np.asarray(forecast.key_offsets, dtype=np.float64)
    if offsets.shape != (NUM_KEYS,) or not np.isfinite(offsets).all():
        raise ValueError(f"forecast key_offsets must be 5 finite numbers, got {offsets}")
    if (np.diff(offsets) < 0).any():
        raise ValueError(f"forecast key_offsets must be non-decreasing, got {offsets}")
    if not math.isfinite(float(forecast.t0)):
        raise ValueError(f"forecast t0 must be finite, got {forecast.t0}")
    return float(forecast.t0) + offsets


def usable_keys(forecast: HandForecast, points: np.ndarray, threshold: float) -> np.ndarray:
    """(2, 5) mask of key points to use; warns about NaN points that pass the threshold."""
    existence = np.asarray(forecast.existence, dtype=np.float64)
    if existence.shape != (2, NUM_KEYS):
        raise ValueError(f"forecast existence must have shape (2, 5), got {existence.shape}")
    finite = np.isfinite(points).all(axis=-1)
    likely = np.nan_to_num(existence, nan=0.0) >= threshold
    unknown = likely & ~finite
    if unknown.any():
        names = ("left", "right")
        where = ", ".join(f"{names[h]} hand at key {k}" for h, k in np.argwhere(unknown))
        warnings.warn(
            f"hand forecast has no finite position for the {where}; skipped as unknown",
            RuntimeWarning,
            stacklevel=3,
        )
    return likely & finite


def track_samples(
    points: np.ndarray, times: np.ndarray, usable: np.ndarray, hold: bool, config: OccupancyConfig
) -> Track:
    """Samples (times (m,), points (m, 2)) of one hand's track through its usable key points
    (the rule in the module docstring; ``hold``: the contact hold and the persistence)."""
    keys = np.flatnonzero(usable)
    if keys.size == 0:
        return np.empty(0), np.empty((0, 2))
    knots_t = [float(times[k]) for k in keys]
    knots_p = [points[k] for k in keys]
    if hold and keys[-1] == CONTACT_KEY and config.hold_after_contact > 0:
        knots_t.append(knots_t[-1] + config.hold_after_contact)
        knots_p.append(knots_p[-1])
    if hold and config.persist_seconds > 0:
        knots_t.append(knots_t[-1] + config.persist_seconds)
        knots_p.append(knots_p[-1])
    unknown = np.full(2, np.nan)  # a break: the hand's whereabouts are not known in between
    waits_t, waits_p = [knots_t[0]], [knots_p[0]]
    for t, p in zip(knots_t[1:], knots_p[1:]):
        gap = t - waits_t[-1]
        if gap > config.max_move_seconds and np.any(p != waits_p[-1]):
            # Wait at the earlier point, then move in the last max_move_seconds; over a gap much
            # longer than a reach, the hand is known to wait only for persist_seconds.
            if gap > config.max_move_seconds + config.persist_seconds + 1e-9:
                waits_t += [waits_t[-1] + config.persist_seconds, math.nan]
                waits_p += [waits_p[-1], unknown]
            waits_t.append(t - config.max_move_seconds)
            waits_p.append(waits_p[-2] if np.isnan(waits_p[-1]).any() else waits_p[-1])
        waits_t.append(t)
        waits_p.append(p)
    knots_t, knots_p = waits_t, waits_p
    sample_t = [np.array([knots_t[0]])]
    sample_p = [knots_p[0][None, :]]
    for i in range(len(knots_t) - 1):
        if np.isnan(knots_p[i]).any() or np.isnan(knots_p[i + 1]).any():
            if np.isnan(knots_p[i + 1]).any():  # one NaN sample breaks the busy runs
                sample_t.append(np.array([knots_t[i]]))
                sample_p.append(unknown[None, :])
            else:
                sample_t.append(np.array([knots_t[i + 1]]))
                sample_p.append(knots_p[i + 1][None, :])
            continue
        length = float(np.linalg.norm(knots_p[i + 1] - knots_p[i]))
        duration = knots_t[i + 1] - knots_t[i]
        steps = max(
            1,
            math.ceil(length / config.sample_spacing),
            math.ceil(duration / config.sample_interval),
        )
        u = np.arange(1, steps + 1) / steps  # the segment's end, not its start (already sampled)
        sample_t.append(knots_t[i] + u * duration)
        sample_p.append(knots_p[i] + u[:, None] * (knots_p[i + 1] - knots_p[i]))
    return np.concatenate(sample_t), np.concatenate(sample_p)


def hand_tracks(
    forecast: HandForecast, camera: Camera, config: OccupancyConfig | None = None,
    height: float = 0.0,
) -> list[Track]:  # fmt: skip
    """Both hands' sampled tracks (the rule in the module docstring), absolute seconds."""
    config = config or OccupancyConfig()
    times = key_times(forecast)
    points = hand_points_m(forecast, camera, height)
    usable = usable_keys(forecast, points, config.probability_threshold)
    return [track_samples(points[h], times, usable[h], True, config) for h in range(2)]


def track_at(track: Track, times: np.ndarray, max_gap: float) -> np.ndarray:
    """(len(times), 2) points of ``track`` at ``times``, linearly interpolated between samples
    at most ``max_gap`` s apart; NaN outside the track, across its breaks and wider gaps."""
    sample_t, sample_p = track
    times = np.asarray(times, dtype=np.float64)
    out = np.full((len(times), 2), np.nan)
    if len(sample_t) == 0:
        return out
    right = np.clip(np.searchsorted(sample_t, times, side="left"), 1, max(len(sample_t) - 1, 1))
    left = right - 1
    if len(sample_t) == 1:
        exact = np.isclose(times, sample_t[0])
        out[exact] = sample_p[0]
        return out
    t_a, t_b = sample_t[left], sample_t[right]
    inside = (times >= t_a - 1e-9) & (times <= t_b + 1e-9) & (t_b - t_a <= max_gap + 1e-9)
    u = np.where(t_b > t_a, (times - t_a) / np.maximum(t_b - t_a, 1e-12), 0.0)
    points = sample_p[left] + u[:, None] * (sample_p[right] - sample_p[left])
    out[inside] = points[inside]
    return out


def tracks_at(tracks: list[Track], times: np.ndarray, max_gap: float) -> np.ndarray:
    """(len(times), H, 2) points of every track at ``times`` (:func:`track_at`)."""
    return np.stack([track_at(track, times, max_gap) for track in tracks], axis=1)


def tracks_end(tracks: list[Track]) -> float:
    """The last sample time (s) of any track (-inf without samples): nothing is known after."""
    ends = [float(np.nanmax(times)) for times, _ in tracks if np.isfinite(times).any()]
    return max(ends, default=-math.inf)
