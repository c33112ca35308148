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

# What was searched for a real photograph of hands shipped by a package on this machine:
# `find / -iname '*hand*.jpg' -o -iname '*hand*.png' -o -iname '*palm*.jpg' -o -iname
# '*finger*.jpg' -o -iname '*gesture*.jpg'` and all *.jpg / *.jpeg files; the only hits are
# matplotlib's hand.png (a 24-pixel cursor icon), GNOME's drag-handle icons and, among the JPEGs,
# a portrait (matplotlib's grace_hopper.jpg, hands not in view) and documentation figures. The
# mediapipe wheel ships no test images (its tests read testdata/hands.jpg from the source tree).
NO_PHOTO = (
    "no package on this machine ships a real photograph of hands (searched *hand*/*palm*/"
    "*finger*/*gesture* images and every .jpg: only icons, a portrait and figures)"
)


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


@pytest.mark.skip(reason=NO_PHOTO)
def test_hands_in_a_real_photograph():
    """Two hands in a real photograph are found with landmarks on them (no photo here)."""
