"""A palm's height above the table from the size of the hand in the image.

The overhead camera sees a hand lifted towards it larger. The measure of size is the *knuckle
span*: the distance between the index and pinky knuckles (MediaPipe's landmarks 5 and 17), which
lie across the palm, so the hand bending at the wrist or the fingers curling does not shorten
it. Both knuckles' rays are cut with the table plane; a horizontal segment at height ``h`` of
length ``S`` seen from a camera ``C_z`` above the table lands there ``S C_z / (C_z - h)`` long
(similar triangles: exact for any horizontal segment, wherever it is in the view, through the
calibrated and distorted camera), so

    h = C_z (1 - S / span_on_table)

and the palm centre is the pixel's ray cut at that height. ``S`` is the person's own span, not
knowable from one image: :class:`SpanLearner` learns it over the session, assuming that hands
rest on the table a good part of the time (a hand is never below the table, so the spans it
shows as if resting are never below its true one; a low quantile of them is the resting one).

What was measured first (MediaPipe's own landmark model on MuJoCo renders of the cell's hand
at 0-25 cm above the table, 84 views across the table, ``benchmarks/hand_height.py``):

* MediaPipe's *world* landmarks (a metric hand shape) are no ruler here: the same rendered hand
  came out with a wrist to middle knuckle of 5-9 cm (9.5 cm true), a scale spread of 13-20 %,
  i.e. 15-25 cm of height error. They are not used.
* The knuckle span as if on the table, scaled back to the true height, spreads by 2.6-4.1 %
  (one standard deviation) over the views, at 640 x 480 and at 1280 x 960 alike: the landmark
  model sees every hand resampled to its 224-pixel crop, so its precision is relative to the
  hand's size, not to the camera's pixels. At 1.25 m that is about 3.5 cm of height (one
  sigma) from one frame.

What was measured next, on a separate set of renders (the ``dev`` grid of the benchmark: 252
views, other places and lifts, the hand also turned by +-0.35 rad), to do better:

* Other palm lengths add nothing. The lengths along the knuckle row (5-13, 9-17, a fit of all
  four knuckles) err with the knuckle span (correlation 0.87-0.91); the wrist to knuckle
  lengths (0-5, 0-9, 0-17, the palm's length) are nearly independent of it (0.1-0.3) but
  twice as noisy (6-8 %) and shortened by the lifted hand's pitch (about -2 % per 10 cm of
  lift), and an inverse-variance combination of them, or a median of several, put no more
  lifted views within 3 cm than the span alone (64-70 %, against 69 %).
* MediaPipe's relative depth (each landmark's z) and its world landmarks do not give the
  palm's pitch, which foreshortening would need: against the render's true pitch (0-30 deg)
  the z-based pitch correlates -0.38 (residual 11 deg), the world landmarks' -0.08 (25 deg).
* The span's error is heavy-tailed (standard deviation 3.9 %, median absolute deviation 2.6 %
  as a sigma): now and then the landmark model puts a knuckle far off. It depends on the crop:
  the same view in crops moved 4-8 % of their side, scaled 5-10 % or turned 0.08-0.16 rad
  gives spans 2-3 % apart (as a sigma) and one crop in twenty far off. The median of the spans
  over five crops (the found one, four moved 8 %: ``MediaPipeHandsConfig.landmark_crops``)
  puts 77 % of the lifted dev views within 3 cm (65 % with one crop), the largest error from
  17 to 13 cm. Its bound is ``crops_span_noise`` (2.5 %) with the crops' spread added
  (:func:`measured_span`); one crop's is ``span_noise``, 4.5 %: with 3.5 % (as before) two
  of the 251 dev views found lay outside it, with 4.5 % none.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from forehand.hrc.cell.camera import Camera

INDEX_KNUCKLE, PINKY_KNUCKLE = 5, 17  # MediaPipe's index and pinky MCP landmarks
BOUND_SIGMAS = 3.0  # the uncertainties reported are this many standard deviations


@dataclass(frozen=True)
class HandLocation:
    """Where a detected palm is: ``position_m`` (3,) world metres (the palm centre),
    ``height_m`` its height above the table top (world z), ``height_uncertainty_m`` a bound
    (3 sigma) on the height's error and ``uncertainty_m`` one on the 3D position's error (the
    separation distance's Z_d for this hand)."""

    position_m: np.ndarray
    height_m: float
    height_uncertainty_m: float
    uncertainty_m: float


def span_on_table(landmarks: np.ndarray, camera: Camera) -> float:
    """The knuckle span (m) of (21, 2) pixel landmarks as if the hand lay on the table plane
    (NaN where a knuckle's ray misses the plane)."""
    knuckles = np.asarray(landmarks, dtype=np.float64)[[INDEX_KNUCKLE, PINKY_KNUCKLE]]
    ends = camera.pixel_to_plane(knuckles, 0.0)
    return float(np.linalg.norm(ends[1] - ends[0]))


def measured_span(
    landmarks: np.ndarray, camera: Camera, crop_landmarks: np.ndarray | None = None
) -> tuple[float, float]:
    """(the knuckle span on the table plane, its relative spread over the crops) of a hand:
    with ``crop_landmarks`` (K, 21, 2), the detector's landmarks in each of K crops, the median
    of the K spans and their robust standard deviation (1.4826 times the median absolute
    deviation of their logarithms); without, the span of ``landmarks`` and 0."""
    if crop_landmarks is None or len(crop_landmarks) < 2:
        return span_on_table(landmarks, camera), 0.0
    spans = np.array([span_on_table(crop, camera) for crop in crop_landmarks])
    spans = spans[np.isfinite(spans) & (spans > 0)]
    if spans.size == 0:
        return math.nan, 0.0
    logs = np.log(spans)
    return float(np.exp(np.median(logs))), float(1.4826 * np.median(np.abs(logs - np.median(logs))))


def camera_height(camera: Camera) -> float:
    """The camera centre's height above the table top (m)."""
    return float(camera.config.position[2])


def resting_span(table_span: float, camera: Camera, resting_height: float) -> float:
    """The span a hand showing ``table_span`` has if it rests on the table (its palm centre at
    ``resting_height``): the sample :class:`SpanLearner` learns from."""
    top = camera_height(camera)
    return table_span * (top - resting_height) / top


def locate(
    palm: np.ndarray,
    table_span: float,
    camera: Camera,
    span: float,
    span_error: float,
    *,
    floor: float,
    ceiling: float,
    span_noise: float,
    lateral_uncertainty: float,
    spread: float = 0.0,
) -> HandLocation:
    """The palm at pixel ``palm`` (2,) whose knuckles span ``table_span`` on the table plane,
    for a hand of knuckle span ``span`` known to ``span_error`` (relative, one sigma), the
    measurement's own relative noise ``span_noise`` and its ``spread`` over the detector's
    crops (:func:`measured_span`; it adds to the noise: a hand the crops disagree on is less
    certain): its height between ``floor`` (a resting palm's height: a hand is never put below
    it) and ``ceiling``, and its uncertainties (the height's error along the palm's ray, plus
    ``lateral_uncertainty`` across it)."""
    top = camera_height(camera)
    relative = math.sqrt(span_error**2 + span_noise**2 + spread**2)
    if math.isfinite(table_span) and table_span > 0:
        height = top * (1.0 - span / table_span)
    else:  # no measurement: the floor, as uncertain as a hand anywhere up to the ceiling
        height, relative = floor, math.inf
    height = float(min(max(height, floor), ceiling))
    position = camera.pixel_to_plane(np.asarray(palm, dtype=np.float64), height)
    position[2] = height  # exactly (the ray's cut is off by rounding)
    # dh/dS = -C_z / table_span = -(C_z - h) / S: a relative span error moves the palm along its
    # ray by (C_z - h) times it in height, the ray's length per height 1 / cos(angle) in 3D.
    height_bound = min(BOUND_SIGMAS * (top - height) * relative, ceiling - floor)
    _, direction = camera.ray(np.asarray(palm, dtype=np.float64))
    vertical = max(abs(float(direction[2])), 1e-6)
    along = height_bound / vertical
    return HandLocation(
        position_m=position,
        height_m=height,
        height_uncertainty_m=float(height_bound),
        uncertainty_m=float(math.hypot(along, lateral_uncertainty)),
    )


class SpanLearner:
    """A person's knuckle span (m) learned from the resting spans their hands show: the
    ``quantile`` of the last ``window`` samples (both hands: one person), once there are
    ``min_samples``; until then ``prior`` (the error then ``prior_error``, after
    ``learned_error``, relative, one sigma).

    A hand off the table shows a resting span larger than its own, never smaller, so the
    lower part of the samples is the hand at rest; the quantile 0.25 is the middle of that
    part if the hands rest on the table half the time (the resting spans' spread,
    ``span_noise`` of :func:`locate`, then cancels). Hands that rest all the time give a span
    about 0.7 sigma small (palms some 2 cm too high), hands that rest a quarter of the time
    one about as much too large (palms floored sooner).
    """

    def __init__(
        self,
        prior: float,
        prior_error: float,
        learned_error: float,
        window: int = 900,
        min_samples: int = 60,
        quantile: float = 0.25,
    ) -> None:
        self.prior, self.prior_error, self.learned_error = prior, prior_error, learned_error
        self.min_samples, self.quantile = int(min_samples), float(quantile)
        self._samples: deque[float] = deque(maxlen=int(window))
        self._span: float | None = None

    def add(self, sample: float) -> None:
        if math.isfinite(sample) and sample > 0:
            self._samples.append(float(sample))
            self._span = None

    @property
    def learned(self) -> bool:
        return len(self._samples) >= self.min_samples

    @property
    def span(self) -> float:
        if not self.learned:
            return self.prior
        if self._span is None:
            self._span = float(np.quantile(np.fromiter(self._samples, float), self.quantile))
        return self._span

    @property
    def error(self) -> float:
        return self.learned_error if self.learned else self.prior_error
