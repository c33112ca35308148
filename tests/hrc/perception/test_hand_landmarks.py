"""The rotated hand crop, the landmark model's outputs in the frame, and tracking between frames."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hand_fakes import FakeInterpreter

from forehand.hrc.perception.hand_landmarks import (
    HandLandmarker,
    HandRoi,
    Landmarks,
    crop,
    roi_from_landmarks,
    roi_from_palm,
    upright_rotation,
)
from forehand.hrc.perception.mediapipe_hands import (
    MediaPipeHands,
    MediaPipeHandsConfig,
    associate,
    distinct_palms,
    palm_tiles,
)
from forehand.hrc.perception.palm_detector import PalmDetection

# An upright right hand (as seen from above, fingers up the image), frame pixels: wrist at the
# bottom, MCPs in a row above it, fingers further up.
UPRIGHT = np.array(
    [[0, 40], [-14, 30], [-20, 18], [-24, 8], [-27, 0],  # wrist, thumb
     [-12, 0], [-13, -14], [-13, -24], [-13, -32],  # index
     [0, -2], [0, -18], [0, -29], [0, -38],  # middle
     [11, 0], [12, -14], [12, -24], [12, -31],  # ring
     [21, 4], [23, -6], [24, -14], [24, -20]],  # pinky
    dtype=np.float64,
)  # fmt: skip


def rotate(points: np.ndarray, angle: float, about=(0.0, 0.0)) -> np.ndarray:
    """Rotate (N, 2) frame points by ``angle`` (clockwise on screen, y down)."""
    c, s = math.cos(angle), math.sin(angle)
    d = points - about
    return np.stack([c * d[:, 0] - s * d[:, 1], s * d[:, 0] + c * d[:, 1]], axis=-1) + about


def test_upright_rotation_of_the_four_directions():
    """Up the image needs no rotation, right a quarter turn, left minus one, down a half."""
    origin = np.zeros(2)
    assert upright_rotation(origin, np.array([0.0, -1.0])) == pytest.approx(0.0)
    assert upright_rotation(origin, np.array([1.0, 0.0])) == pytest.approx(math.pi / 2)
    assert upright_rotation(origin, np.array([-1.0, 0.0])) == pytest.approx(-math.pi / 2)
    assert abs(upright_rotation(origin, np.array([0.0, 1.0]))) == pytest.approx(math.pi)


def test_palm_crop_scale_shift_and_rotation():
    """The palm box is scaled 2.6 and moved half its height towards the fingers."""
    box = np.array([90.0, 90.0, 110.0, 110.0])
    up = np.zeros((7, 2))
    up[0], up[2] = [100, 110], [100, 90]  # wrist below the middle MCP
    roi = roi_from_palm(PalmDetection(0.9, box, up))
    assert roi.rotation == pytest.approx(0.0)
    np.testing.assert_allclose(roi.center, [100.0, 90.0])
    assert roi.size == pytest.approx(52.0)
    right = np.zeros((7, 2))
    right[0], right[2] = [90, 100], [110, 100]  # fingers pointing right
    roi = roi_from_palm(PalmDetection(0.9, box, right))
    assert roi.rotation == pytest.approx(math.pi / 2)
    np.testing.assert_allclose(roi.center, [110.0, 100.0], atol=1e-9)


@pytest.mark.parametrize("angle", [0.0, 0.7, -2.0, 3.0])
def test_tracking_crop_turns_with_the_hand(angle):
    """Rotating the landmarks about a point rotates the crop with them: same size, the centre
    carried along, the rotation changed by the same angle."""
    about = np.array([300.0, 200.0])
    upright = roi_from_landmarks(UPRIGHT + about)
    turned = roi_from_landmarks(rotate(UPRIGHT + about, angle, about))
    assert turned.size == pytest.approx(upright.size, rel=1e-9)
    expected = rotate(np.array([upright.center]), angle, about)[0]
    np.testing.assert_allclose(turned.center, expected, atol=1e-9)
    delta = (turned.rotation - upright.rotation - angle + math.pi) % (2 * math.pi) - math.pi
    assert delta == pytest.approx(0.0, abs=1e-9)


def test_tracking_crop_of_an_upright_hand():
    """Upright landmarks give rotation ~0 and a square twice the subset's long side, shifted up."""
    roi = roi_from_landmarks(UPRIGHT + [100.0, 100.0])
    subset = UPRIGHT[[0, 1, 2, 3, 5, 6, 9, 10, 13, 14, 17, 18]]
    rotation = upright_rotation(UPRIGHT[0], ((UPRIGHT[5] + UPRIGHT[13]) / 2 + UPRIGHT[9]) / 2)
    assert roi.rotation == pytest.approx(rotation)
    assert abs(roi.rotation) < 0.05
    width, height = subset.max(axis=0) - subset.min(axis=0)
    assert roi.size == pytest.approx(2.0 * max(width, height), rel=0.05)
    assert roi.center[1] < 100 + (subset[:, 1].max() + subset[:, 1].min()) / 2  # moved up


def test_crop_and_crop_to_frame_agree():
    """A bright dot in the frame appears in the rotated crop where crop_to_frame says it is."""
    frame = np.zeros((240, 320, 3), np.uint8)
    frame[118:121, 198:201] = 255  # dot centred on frame point (199.5, 119.5)
    roi = HandRoi((180.0, 110.0), 80.0, 0.6)
    patch = crop(frame, roi)
    assert patch.shape == (224, 224, 3) and patch.max() <= 1.0
    weights = patch[..., 0]
    rows, cols = np.indices(weights.shape)
    centroid = np.array([(cols * weights).sum(), (rows * weights).sum()]) / weights.sum() + 0.5
    np.testing.assert_allclose(roi.crop_to_frame(centroid), [199.5, 119.5], atol=0.3)


def test_landmarker_maps_model_outputs_into_the_frame():
    """Crop pixel (112, 112) is the crop's centre; presence and handedness pass through."""
    raw = np.zeros((1, 63), np.float32)
    raw[0, 0:3] = [112.0, 112.0, 22.4]  # landmark 0 at the centre, z = 0.1 crop widths * 2.5
    raw[0, 3:5] = [224.0, 112.0]  # landmark 1 at the right edge's middle
    fake = FakeInterpreter([(1, 224, 224, 3)], {
        "Identity": raw, "Identity_1": np.array([[0.8]], np.float32),
        "Identity_2": np.array([[0.3]], np.float32), "Identity_3": np.zeros((1, 63), np.float32),
    })  # fmt: skip
    roi = HandRoi((50.0, 60.0), 40.0, math.pi / 2)
    found = HandLandmarker(interpreter=fake).run(np.zeros((120, 160, 3), np.uint8), roi)
    np.testing.assert_allclose(found.points[0], [50.0, 60.0, 40.0 * 0.1 / 0.4], atol=1e-5)
    np.testing.assert_allclose(found.points[1, :2], [50.0, 80.0], atol=1e-5)  # crop x -> frame y
    assert found.presence == pytest.approx(0.8) and found.left_score == pytest.approx(0.3)


class ScriptedPalms:
    def __init__(self, palms):
        self.palms, self.calls = palms, 0

    def detect(self, frame):
        self.calls += 1
        return list(self.palms)


class ScriptedLandmarker:
    """Returns the upright hand template inside whatever crop it is given, with a presence."""

    def __init__(self, presence=0.9):
        self.presence, self.rois = presence, []

    def run(self, frame, roi):
        self.rois.append(roi)
        points = np.zeros((21, 3))
        points[:, :2] = UPRIGHT + roi.center
        return Landmarks(points, self.presence, 0.2, np.zeros((21, 3)), roi)


def palm_at(x: float, y: float) -> PalmDetection:
    keypoints = np.tile([x, y], (7, 1)).astype(float)
    keypoints[0], keypoints[2] = [x, y + 10], [x, y - 10]
    return PalmDetection(0.9, np.array([x - 15, y - 15, x + 15, y + 15]), keypoints)


def test_tracked_hands_skip_palm_detection():
    """Two tracked hands: the next frame runs no palm detection; losing presence brings it back."""
    palms = ScriptedPalms([palm_at(80, 100), palm_at(240, 100)])
    landmarker = ScriptedLandmarker()
    hands = MediaPipeHands(MediaPipeHandsConfig(), palms=palms, landmarker=landmarker)
    frame = np.zeros((240, 320, 3), np.uint8)
    first = hands.detect(frame)
    assert len(first) == 2 and palms.calls == 1
    assert first[0].handedness == "Right" and first[0].handedness_score == pytest.approx(0.8)
    hands.detect(frame)
    assert palms.calls == 1 and hands.times.palm_ms == 0.0
    landmarker.presence = 0.3  # below min_tracking_confidence: dropped, not tracked
    assert hands.detect(frame) == [] and hands.tracked == []
    hands.detect(frame)
    assert palms.calls == 2


def test_two_tracks_on_one_hand_count_once():
    """Two tracked crops that converged on the same hand merge, and palm search resumes."""
    palms = ScriptedPalms([])
    hands = MediaPipeHands(MediaPipeHandsConfig(), palms=palms, landmarker=ScriptedLandmarker())
    hands.tracked = [HandRoi((100.0, 100.0), 80.0, 0.0), HandRoi((102.0, 100.0), 80.0, 0.0)]
    assert len(hands.detect(np.zeros((240, 320, 3), np.uint8))) == 1
    assert palms.calls == 1 and len(hands.tracked) == 1


def test_palm_region_offsets_detections_into_the_frame():
    """Palms found in the region crop come back in full-frame pixels."""
    palms = ScriptedPalms([palm_at(20, 30)])
    landmarker = ScriptedLandmarker()
    config = MediaPipeHandsConfig(max_hands=1, palm_region=(100, 50, 300, 200))
    MediaPipeHands(config, palms=palms, landmarker=landmarker).detect(
        np.zeros((240, 320, 3), np.uint8)
    )
    np.testing.assert_allclose(landmarker.rois[0].center, [120.0, 80.0 - 15.0], atol=1e-9)


def test_tiles_cover_the_region_with_the_overlap():
    """3 x 2 tiles of the region: equal sides, neighbours sharing a quarter, the corners exact."""
    config = MediaPipeHandsConfig(palm_region=(20, 70, 620, 420), palm_tiles=(3, 2))
    tiles = np.array(palm_tiles((480, 640), config))
    assert tiles.shape == (6, 4)
    assert tiles[:, 0].min() == 20 and tiles[:, 1].min() == 70
    assert tiles[:, 2].max() == 620 and tiles[:, 3].max() == 420
    widths, heights = tiles[:, 2] - tiles[:, 0], tiles[:, 3] - tiles[:, 1]
    assert np.ptp(widths) <= 1 and np.ptp(heights) <= 1
    assert tiles[0, 2] - tiles[1, 0] == pytest.approx(0.25 * widths[0], abs=1)
    assert palm_tiles((480, 640), MediaPipeHandsConfig()) == [(0, 0, 640, 480)]


def test_tiles_are_searched_in_turn():
    """With 4 tiles and 3 per frame, frames search tiles 0-2, then 3, 0, 1, and so on."""
    seen = []

    class Recorder:
        def detect(self, tile):
            seen.append(tile.shape[:2])
            return []

    config = MediaPipeHandsConfig(palm_tiles=(2, 2), tile_overlap=0.0, tiles_per_frame=3)
    hands = MediaPipeHands(config, palms=Recorder(), landmarker=ScriptedLandmarker())
    frame = np.zeros((200, 300, 3), np.uint8)
    frame_tiles = palm_tiles(frame.shape[:2], config)
    hands.detect(frame)
    hands.detect(frame)
    assert len(seen) == 6 and hands._next_tile == 2
    assert len(frame_tiles) == 4 and all(shape == (100, 150) for shape in seen)


def test_a_palm_seen_in_two_tiles_counts_once():
    """Overlapping palms from neighbouring tiles merge into the best; distinct ones stay."""
    a, b, c = palm_at(100, 100), palm_at(104, 101), palm_at(200, 100)
    b = PalmDetection(0.95, b.box, b.keypoints)
    assert [p.score for p in distinct_palms([a, b, c])] == [0.95, 0.9]


def test_association_prefers_tracked_crops():
    """A palm crop overlapping a tracked crop is replaced by it; a separate one stays."""
    tracked = HandRoi((100.0, 100.0), 60.0, 0.1)
    same = HandRoi((104.0, 98.0), 62.0, 0.0)
    other = HandRoi((250.0, 100.0), 60.0, 0.0)
    assert associate([same, other], [tracked]) == [other, tracked]


def test_hands_config_is_validated():
    """Bad settings name the field."""
    with pytest.raises(ValueError, match="hands.max_hands"):
        MediaPipeHandsConfig(max_hands=0)
    with pytest.raises(ValueError, match="hands.min_tracking_confidence"):
        MediaPipeHandsConfig(min_tracking_confidence=1.5)
    with pytest.raises(ValueError, match="hands.palm_region"):
        MediaPipeHandsConfig(palm_region=(10, 10, 5, 20))
    with pytest.raises(ValueError, match="hands.palm_tiles"):
        MediaPipeHandsConfig(palm_tiles=(0, 2))
    with pytest.raises(ValueError, match="lies outside the 320x240 frame"):
        palm_tiles((240, 320), MediaPipeHandsConfig(palm_region=(400, 0, 500, 100)))
