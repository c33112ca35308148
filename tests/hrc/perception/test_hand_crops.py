"""The landmark stage's second look at a failed palm crop, several crops per hand, and the hand's
size (knuckle span) and bound from them (issue 26)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from forehand.hrc.cell.camera import CameraConfig
from forehand.hrc.cell.workcell import Workcell
from forehand.hrc.perception.camera_hands import HandDetection, locate_hand
from forehand.hrc.perception.hand_height import measured_span, span_on_table
from forehand.hrc.perception.hand_landmarks import HandRoi, Landmarks, roi_from_palm
from forehand.hrc.perception.mediapipe_hands import (
    RETRY_SHIFT,
    MediaPipeHands,
    MediaPipeHandsConfig,
    crop_offsets,
    toward_wrist,
)
from forehand.hrc.perception.palm_detector import PalmDetection

FRAME = np.zeros((240, 320, 3), np.uint8)
HAND = np.random.default_rng(3).uniform(-20, 20, (21, 2))  # any hand shape, around the crop


class Palms:
    def __init__(self, palms):
        self.palms = palms

    def detect(self, frame):
        return list(self.palms)


class Landmarker:
    """The hand at each crop's centre (shifted by ``offsets[k]`` on the k-th run), present
    with ``presence(roi)``."""

    def __init__(self, presence, offsets=None):
        self.presence, self.offsets, self.rois = presence, offsets, []

    def run(self, frame, roi):
        shift = 0.0 if self.offsets is None else self.offsets[len(self.rois)]
        self.rois.append(roi)
        points = np.zeros((21, 3))
        points[:, :2] = HAND + roi.center + shift
        return Landmarks(points, self.presence(roi), 0.2, np.zeros((21, 3)), roi)


def palm_at(x: float, y: float) -> PalmDetection:
    keypoints = np.tile([x, y], (7, 1)).astype(float)
    keypoints[0], keypoints[2] = [x, y + 10], [x, y - 10]  # wrist below, middle finger above
    return PalmDetection(0.9, np.array([x - 15, y - 15, x + 15, y + 15]), keypoints)


def test_a_failed_palm_crop_is_tried_once_more_towards_the_wrist():
    """The palm crop's landmarks at presence 0.3: the crop moved RETRY_SHIFT of its side down
    (towards the wrist) is run, and its hand (0.9) is reported; without the retry, none."""
    palm = palm_at(100, 100)
    first = roi_from_palm(palm)
    landmarker = Landmarker(lambda roi: 0.3 if roi == first else 0.9)
    hands = MediaPipeHands(MediaPipeHandsConfig(max_hands=1), Palms([palm]), landmarker)
    found = hands.detect(FRAME)
    assert len(found) == 1 and found[0].presence == 0.9 and found[0].crop_landmarks is None
    assert landmarker.rois == [first, toward_wrist(first, RETRY_SHIFT)]
    # upright crop: "down" is +y in the image
    assert landmarker.rois[1].center == pytest.approx(
        (first.center[0], first.center[1] + RETRY_SHIFT * first.size)
    )
    landmarker = Landmarker(lambda roi: 0.3 if roi == first else 0.9)
    config = MediaPipeHandsConfig(max_hands=1, retry_palm_crop=False)
    assert MediaPipeHands(config, Palms([palm]), landmarker).detect(FRAME) == []
    assert landmarker.rois == [first]


def test_a_tracked_crop_that_fails_is_not_retried():
    """Only palm crops get the second look: a lost tracked hand goes back to palm search."""
    landmarker = Landmarker(lambda roi: 0.3)
    hands = MediaPipeHands(MediaPipeHandsConfig(max_hands=1), Palms([]), landmarker)
    hands.tracked = [HandRoi((100.0, 100.0), 80.0, 0.0)]
    assert hands.detect(FRAME) == [] and len(landmarker.rois) == 1


def test_several_crops_give_the_median_landmarks_and_keep_each_crops():
    """landmark_crops 5: the found crop and 4 around it (moved 8 % of the side along +x, +y,
    -x, -y, same size and turn); each landmark is the median of the five, all five are kept."""
    palm = palm_at(100, 100)
    offsets = np.array([[0, 0], [3, 0], [-1, 2], [0.5, -4], [9, 9]], dtype=float)
    landmarker = Landmarker(lambda roi: 0.9, offsets)
    config = MediaPipeHandsConfig(max_hands=1, landmark_crops=5)
    found = MediaPipeHands(config, Palms([palm]), landmarker).detect(FRAME)[0]
    rois = landmarker.rois
    assert len(rois) == 5 and rois[1:] == crop_offsets(rois[0], 4)
    crops = np.stack([HAND + roi.center + shift for roi, shift in zip(rois, offsets)])
    np.testing.assert_allclose(found.crop_landmarks, crops)
    np.testing.assert_allclose(found.landmarks, np.median(crops, axis=0))
    for k, roi in enumerate(rois[1:]):
        moved = np.subtract(roi.center, rois[0].center)
        direction = [(1, 0), (0, 1), (-1, 0), (0, -1)][k]
        np.testing.assert_allclose(moved, np.multiply(direction, 0.08 * rois[0].size), atol=1e-9)
        assert (roi.size, roi.rotation) == (rois[0].size, rois[0].rotation)


def test_crop_settings_and_detections_are_validated():
    with pytest.raises(ValueError, match="hands.landmark_crops must be an integer from 1 to 9"):
        MediaPipeHandsConfig(landmark_crops=0)
    with pytest.raises(ValueError, match="hands.retry_palm_crop"):
        MediaPipeHandsConfig(retry_palm_crop=1)
    with pytest.raises(ValueError, match=r"crop_landmarks must be \(K, 21, 2\), got \(3, 21\)"):
        HandDetection(np.zeros((21, 2)), "Left", 0.9, 0.9, np.zeros((3, 21)))


def flat_hand(camera, centre, span):
    """(21, 2) pixels of a flat hand at world ``centre`` with knuckles ``span`` apart along x."""
    points = np.tile(np.asarray(centre, dtype=float), (21, 1))
    points[5, 0] -= span / 2
    points[17, 0] += span / 2
    return camera.project(points)


def test_the_span_is_the_median_over_crops_and_their_spread_widens_the_bound():
    """Five crops whose spans are 6 cm times exp(-0.02, 0, 0, 0.01, 0.3) (one wild): the span is
    their median, exactly 6 cm at that height; the spread 1.4826 times the median absolute
    log deviation (0.01); the height bound grows by it, the height does not move."""
    camera = Workcell(camera=CameraConfig(width=640, height=480)).make_camera()
    centre, table = (0.2, 0.1, 0.15), 0.06 * 1.3 / (1.3 - 0.15)
    logs = np.array([-0.02, 0.0, 0.0, 0.01, 0.3])
    crops = np.stack([flat_hand(camera, centre, 0.06 * math.exp(v)) for v in logs])
    span, spread = measured_span(crops[1], camera, crops)
    assert span == pytest.approx(table, rel=1e-9)
    assert spread == pytest.approx(1.4826 * 0.01, rel=1e-6)
    assert measured_span(crops[1], camera) == (span_on_table(crops[1], camera), 0.0)
    one = HandDetection(crops[1], "Left", 0.9, 0.9)
    five = HandDetection(crops[1], "Left", 0.9, 0.9, crops)
    alone, several = (locate_hand(d, camera, knuckle_span=0.06) for d in (one, five))
    assert several.height_m == pytest.approx(alone.height_m, abs=1e-9)
    assert several.height_m == pytest.approx(0.15, abs=1e-6)
    # the 5-crop noise (0.025) with the spread, against one crop's 0.045; learned error 0.02
    assert alone.height_uncertainty_m == pytest.approx(3 * (1.3 - 0.15) * math.hypot(0.02, 0.045))
    expected = 3 * (1.3 - 0.15) * math.sqrt(0.02**2 + 0.025**2 + spread**2)
    assert several.height_uncertainty_m == pytest.approx(expected)
