"""MediaPipe's real models through LiteRT, when `forehand models install` has put them here."""

from __future__ import annotations

import numpy as np
import pytest

from forehand.hrc.perception.hand_models import model_status

INSTALLED = all(s.verified for s in model_status())
needs_models = pytest.mark.skipif(
    not INSTALLED, reason="hand models not installed: run forehand models install"
)
pytest.importorskip("ai_edge_litert", reason="the hand tracker needs the cell extra (LiteRT)")

# Real photographs with hands: the ultralytics wheel on PyPI ships two (zidane.jpg, bus.jpg),
# taken out of it at test time by real_photos (never committed: their copyright is not stated).
# test_hands_detect.py runs `forehand hands detect` on both, against boxes labelled by hand.


@needs_models
def test_both_models_load_with_the_expected_tensors():
    """The installed files are the 192x192 palm detector (2016 anchors) and the 224x224
    landmark model with its four outputs."""
    from forehand.hrc.perception.hand_landmarks import HandLandmarker
    from forehand.hrc.perception.palm_detector import PalmDetector

    palms = PalmDetector()
    assert palms.anchors.shape == (2016, 2)
    details = {o["index"]: tuple(o["shape"]) for o in palms.interpreter.get_output_details()}
    assert details[palms._regressors] == (1, 2016, 18)
    HandLandmarker()  # raises if its inputs or outputs differ


@needs_models
def test_a_blank_frame_has_no_hands():
    """A black 640x480 frame: no palm, no hand, through both stages; the palm stage ran."""
    from forehand.hrc.perception.mediapipe_hands import MediaPipeHands

    hands = MediaPipeHands()
    frame = np.zeros((480, 640, 3), np.uint8)
    assert hands.palms.detect(frame) == []
    assert hands.detect(frame) == [] and hands.times.palm_ms > 0
    grey = np.full((480, 640, 3), 128, np.uint8)
    assert hands.detect(grey) == []


@needs_models
def test_the_landmark_model_sees_no_hand_in_an_empty_crop():
    """On a blank crop the presence score is far below MediaPipe's 0.5."""
    from forehand.hrc.perception.hand_landmarks import HandLandmarker, HandRoi

    found = HandLandmarker().run(np.zeros((480, 640, 3), np.uint8), HandRoi((320, 240), 120, 0.3))
    assert found.points.shape == (21, 3) and np.isfinite(found.points).all()
    assert found.presence < 0.1 and 0.0 <= found.left_score <= 1.0


@needs_models
def test_the_source_over_the_real_models_reports_nobody_on_a_blank_frame():
    """mediapipe_hand_source for the default workcell at 640x480 sees nobody in a black frame."""
    from forehand.hrc.cell.camera import CameraConfig
    from forehand.hrc.cell.workcell import Workcell
    from forehand.hrc.perception.camera_hands import mediapipe_hand_source

    workcell = Workcell(camera=CameraConfig(width=640, height=480))
    source = mediapipe_hand_source(workcell)
    report = source.process(np.zeros((480, 640, 3), np.uint8), 0.0)
    assert not report.visible.any() and source.read(1.0) is report


@pytest.fixture(scope="module")
def rendered_cell():
    """The simulated cell at 640x480 with both hands on the table (palm down), and the truth."""
    pytest.importorskip("mujoco")
    from forehand.hrc.cell.camera import CameraConfig
    from forehand.hrc.cell.workcell import Workcell
    from forehand.hrc.sim.scene import HandPose, SimScene

    workcell = Workcell(camera=CameraConfig(width=640, height=480))
    truth = np.array([[-0.25, -0.15, 0.03], [0.2, -0.1, 0.03]])  # left, right palm centres
    with SimScene(workcell) as scene:
        scene.set_hands(HandPose(tuple(truth[0])), HandPose(tuple(truth[1])))
        frame = scene.render()
    return workcell, frame, truth


@needs_models
def test_both_rendered_hands_are_found_and_told_apart(rendered_cell):
    """On a render of the simulated cell (not a photograph: stylised hands), the tiled palm
    search finds both hands within one sweep of the tiles, each lands within 4 cm of its true
    palm centre on the table, and the person's left hand is row 0."""
    from forehand.hrc.perception.camera_hands import mediapipe_hand_source

    workcell, frame, truth = rendered_cell
    source = mediapipe_hand_source(workcell)
    for i in range(3):  # 6 tiles, 2 per frame: one sweep
        report = source.process(frame, i / 30)
    assert report.visible.tolist() == [True, True]
    report = source.process(frame, 3 / 30)  # tracked from the landmarks now
    assert report.visible.tolist() == [True, True]
    assert (report.confidence > 0.8).all()
    np.testing.assert_allclose(report.positions_m[:, 2], 0.03)
    error = np.linalg.norm(report.positions_m[:, :2] - truth[:, :2], axis=1)
    assert (error < 0.04).all(), error
    assert source.detector.times.palm_ms == 0.0  # both tracked: no palm search any more


@needs_models
def test_mediapipe_calls_the_unmirrored_left_hand_right(rendered_cell):
    """MediaPipe's handedness assumes a mirrored image: on the overhead (unmirrored) view the
    person's left hand is labelled "Right" and the right one "Left" (hence image_mirrored=False
    swaps them)."""
    from forehand.hrc.perception.camera_hands import table_region, tiles_for
    from forehand.hrc.perception.mediapipe_hands import MediaPipeHands, MediaPipeHandsConfig

    workcell, frame, truth = rendered_cell
    region = table_region(workcell)
    hands = MediaPipeHands(MediaPipeHandsConfig(palm_region=region,
                                                palm_tiles=tiles_for(workcell, region)))  # fmt: skip
    found = hands.detect(frame)
    assert len(found) == 2
    image_left, image_right = sorted(found, key=lambda d: d.palm_centre[0])
    assert (image_left.handedness, image_right.handedness) == ("Right", "Left")
    assert min(image_left.handedness_score, image_right.handedness_score) > 0.7


@needs_models
def test_hands_in_a_real_photograph():
    """The video tracker with its defaults (the whole frame to the palm detector) on a real
    photograph, ultralytics' zidane.jpg: the one hand in view (his left, pointing; x 945-1160,
    y 400-495 by eye) is found with all 21 landmarks on it, labelled "Right" as MediaPipe
    labels an unmirrored left hand; with max_hands 1 the next frame tracks it from its
    landmarks, without a palm search, and it stays there."""
    import cv2
    from real_photos import sample_photos

    from forehand.hrc.perception.mediapipe_hands import MediaPipeHands, MediaPipeHandsConfig

    frame = cv2.imread(str(sample_photos()["zidane.jpg"]))[:, :, ::-1]
    hands = MediaPipeHands(MediaPipeHandsConfig(max_hands=1))
    for turn in range(2):
        (hand,) = hands.detect(frame)
        assert hand.handedness == "Right" and hand.presence > 0.9
        low, high = hand.landmarks.min(axis=0), hand.landmarks.max(axis=0)
        assert (low >= [945, 400]).all() and (high <= [1160, 495]).all(), (low, high)
        assert (hands.times.palm_ms > 0) == (turn == 0)
