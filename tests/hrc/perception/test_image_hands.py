"""Hands in a still image, on stand-in stages: the windows searched, refinement, duplicates."""

from __future__ import annotations

import numpy as np
import pytest

from forehand.hrc.perception.hand_landmarks import HandRoi, Landmarks
from forehand.hrc.perception.image_hands import (
    ImageHand,
    ImageHands,
    ImageHandsConfig,
    distinct_hands,
)
from forehand.hrc.perception.mediapipe_hands import as_detection
from forehand.hrc.perception.palm_detector import PalmDetection

pytest.importorskip("cv2", reason="the hand pipeline needs OpenCV (the cell extra)")


def _hand_at(x: float, y: float, size: float, presence: float) -> Landmarks:
    """21 landmarks spread over a size x size square at (x, y), the wrist at its bottom."""
    grid = np.stack(np.meshgrid(np.linspace(0, 1, 7), np.linspace(0, 1, 3)), -1).reshape(-1, 2)
    points = np.zeros((21, 3))
    points[:, :2] = [x, y] + grid * size
    points[0, :2] = [x + size / 2, y + size]
    return Landmarks(points, presence, 0.9, np.zeros((21, 3)), HandRoi((x, y), size, 0.0))


class FakePalms:
    """Finds one palm (score 0.9) in the top-left 40 x 40 of every window it is given."""

    def __init__(self):
        self.windows = []

    def detect(self, window):
        self.windows.append(window.shape[:2])
        box = np.array([0.0, 0.0, 40.0, 40.0])
        keypoints = np.array([[20.0, 40.0], [10, 10], [20, 10], [30, 10], [35, 15], [5, 30],
                              [8, 25]])  # fmt: skip
        return [PalmDetection(0.9, box, keypoints)]


class FakeLandmarker:
    """Answers ``presences`` in turn (then the last one), a hand at the crop's centre."""

    def __init__(self, presences):
        self.presences, self.calls = list(presences), 0

    def run(self, frame, roi):
        presence = self.presences[min(self.calls, len(self.presences) - 1)]
        self.calls += 1
        x, y = roi.center
        return _hand_at(x - 20, y - 20, 40, presence)


def test_tiles_add_to_the_whole_image_and_palms_land_in_frame_pixels():
    """3 x 2 tiles (columns, rows) of a 300 x 200 image: the whole image first, then 6 tiles of
    120 x 114 (neighbours sharing 0.25 of a side), each palm shifted by its tile's corner; the
    palm found at (0, 0) in the whole image and in the first tile counts once."""
    palms = FakePalms()
    config = ImageHandsConfig(palm_tiles=(3, 2))
    finder = ImageHands(config, palms=palms, landmarker=FakeLandmarker([0.9]))
    found = finder.find_palms(np.zeros((200, 300, 3), np.uint8))
    assert palms.windows[0] == (200, 300) and len(palms.windows) == 7
    assert set(palms.windows[1:]) == {(114, 120)}
    corners = sorted(tuple(int(v) for v in p.box[:2].round()) for p in found)
    assert corners == [(0, 0), (0, 86), (90, 0), (90, 86), (180, 0), (180, 86)]


def test_whole_image_only_without_tiles():
    palms = FakePalms()
    finder = ImageHands(ImageHandsConfig(), palms=palms, landmarker=FakeLandmarker([0.9]))
    finder.find(np.zeros((100, 100, 3), np.uint8))
    assert palms.windows == [(100, 100)]


def test_each_hand_is_refined_and_must_stay_present():
    """A palm's first answer below min_presence is dropped unrefined (1 run); a present one
    gets refine_passes more runs, and counts only if the last one is still present."""
    image = np.zeros((100, 100, 3), np.uint8)
    kept = FakeLandmarker([0.9, 0.8, 0.7])
    assert len(ImageHands(ImageHandsConfig(), FakePalms(), kept).find(image)) == 1
    assert kept.calls == 3
    rejected = FakeLandmarker([0.3])
    assert ImageHands(ImageHandsConfig(), FakePalms(), rejected).find(image) == []
    assert rejected.calls == 1
    lost = FakeLandmarker([0.9, 0.6, 0.4])
    assert ImageHands(ImageHandsConfig(), FakePalms(), lost).find(image) == []
    assert lost.calls == 3


def _image_hand(x, y, size, presence):
    palm = PalmDetection(0.9, np.array([x, y, x + 10, y + 10.0]), np.zeros((7, 2)))
    return ImageHand(palm, as_detection(_hand_at(x, y, size, presence)))


def test_one_hand_reached_twice_is_kept_once_the_more_present():
    """Landmark boxes sharing 0.81 of the smaller (> 0.5): one hand, the more present kept;
    0.4 and 0.45: two hands; a hand's box wholly inside another's (IoU only 0.16: a fist
    inside the pointing hand) is that hand again; the answer ordered by presence."""
    a, b = _image_hand(0, 0, 100, 0.8), _image_hand(10, 10, 100, 0.95)  # 8100 of 10000
    assert distinct_hands([a, b]) == [b]
    c = _image_hand(60, 0, 100, 0.7)  # with a: 4000 of 10000, with b: 4500
    assert distinct_hands([c, a]) == [a, c]
    assert distinct_hands([a, b, c]) == [b, c]
    fist = _image_hand(20, 20, 40, 0.99)
    assert distinct_hands([a, fist]) == [fist]


@pytest.mark.parametrize(
    "settings, message",
    [
        ({"palm_tiles": (0, 2)}, "palm_tiles must be two positive integers"),
        ({"max_hands": 0}, "max_hands must be a positive integer"),
        ({"min_presence": 1.5}, "min_presence must be in"),
        ({"refine_passes": -1}, "refine_passes must be an integer >= 0"),
        ({"tile_overlap": 1.0}, "tile_overlap must be in"),
    ],
)
def test_bad_settings_name_the_field(settings, message):
    with pytest.raises(ValueError, match=message):
        ImageHandsConfig(**settings)


def test_an_image_that_is_not_rgb_uint8_is_refused():
    finder = ImageHands(ImageHandsConfig(), FakePalms(), FakeLandmarker([0.9]))
    with pytest.raises(ValueError, match=r"\(H, W, 3\) uint8 RGB image, got \(10, 10\)"):
        finder.find(np.zeros((10, 10), np.uint8))
