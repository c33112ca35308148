"""The palm detector's numpy half: anchors, decoding, scores, weighted NMS, letterboxing."""

from __future__ import annotations

import numpy as np
import pytest
from hand_fakes import FakeInterpreter

from forehand.hrc.perception.palm_detector import (
    AnchorOptions,
    Letterbox,
    PalmDetector,
    decode_boxes,
    iou,
    letterbox,
    sigmoid_scores,
    ssd_anchors,
    weighted_nms,
)


def test_anchor_count_and_first_and_last_anchors():
    """2016 anchors: 24x24 cells x 2 at stride 8, then 12x12 cells x 6 (three stride-16 layers)."""
    anchors = ssd_anchors()
    assert anchors.shape == (2016, 2)
    np.testing.assert_allclose(anchors[:2], [[0.5 / 24, 0.5 / 24]] * 2, rtol=0, atol=1e-15)
    np.testing.assert_allclose(anchors[2], [1.5 / 24, 0.5 / 24], rtol=0, atol=1e-15)
    np.testing.assert_allclose(anchors[1151], [23.5 / 24, 23.5 / 24], rtol=0, atol=1e-15)
    np.testing.assert_allclose(anchors[1152:1158], [[0.5 / 12, 0.5 / 12]] * 6, atol=1e-15)
    np.testing.assert_allclose(anchors[1158], [1.5 / 12, 0.5 / 12], rtol=0, atol=1e-15)
    np.testing.assert_allclose(anchors[-1], [11.5 / 12, 11.5 / 12], rtol=0, atol=1e-15)


def test_anchor_options_must_match_layers():
    """A stride list of the wrong length is refused, naming the field."""
    with pytest.raises(ValueError, match="AnchorOptions.strides must have num_layers"):
        AnchorOptions(num_layers=3)


def test_decoding_is_relative_to_the_anchor_in_input_pixels():
    """Offsets and sizes are input pixels / 192; keypoints are offsets from the anchor centre."""
    anchors = np.array([[0.25, 0.5], [0.75, 0.75]])
    raw = np.zeros((2, 18))
    raw[0, :4] = [19.2, -9.6, 38.4, 19.2]  # centre +0.1, -0.05; size 0.2 x 0.1
    raw[0, 4:6] = [9.6, 0.0]  # keypoint 0 at the anchor + (0.05, 0)
    raw[0, 16:18] = [0.0, -19.2]  # keypoint 6 at the anchor + (0, -0.1)
    boxes, keypoints = decode_boxes(raw, anchors)
    np.testing.assert_allclose(boxes[0], [0.25, 0.4, 0.45, 0.5], atol=1e-12)
    np.testing.assert_allclose(boxes[1], [0.75, 0.75, 0.75, 0.75], atol=1e-12)
    np.testing.assert_allclose(keypoints[0, 0], [0.3, 0.5], atol=1e-12)
    np.testing.assert_allclose(keypoints[0, 6], [0.25, 0.4], atol=1e-12)
    np.testing.assert_allclose(keypoints[1], np.tile([0.75, 0.75], (7, 1)), atol=1e-12)


def test_scores_are_clipped_sigmoids():
    """sigmoid(0) = 0.5; logits beyond +-100 count as +-100 (no overflow, no exact 0)."""
    scores = sigmoid_scores(np.array([0.0, 1e6, -1e6, -100.0]))
    assert scores[0] == 0.5 and scores[1] == 1.0
    assert scores[2] == scores[3] == pytest.approx(1.0 / (1.0 + np.exp(100.0)), rel=1e-12)
    assert scores[2] > 0


def test_iou_of_hand_built_boxes():
    """Two 2x2 squares overlapping in a unit square: IoU 1/7; disjoint ones: 0."""
    boxes = np.array([[1.0, 1.0, 3.0, 3.0], [5.0, 5.0, 6.0, 6.0], [0.0, 0.0, 2.0, 2.0]])
    np.testing.assert_allclose(iou(np.array([0.0, 0.0, 2.0, 2.0]), boxes), [1 / 7, 0.0, 1.0])


def test_weighted_nms_averages_the_suppressed_by_score():
    """Overlapping boxes merge into their score-weighted mean (keypoints too), keeping the best
    score; a box apart stays as it is; results come best first."""
    boxes = np.array([[0.0, 0.0, 1.0, 1.0], [0.1, 0.0, 1.1, 1.0], [3.0, 3.0, 4.0, 4.0]])
    keypoints = np.stack([np.full((7, 2), v) for v in (0.0, 1.0, 9.0)])
    scores = np.array([0.6, 0.9, 0.7])
    kept = weighted_nms(boxes, keypoints, scores, threshold=0.3)
    assert [k[0] for k in kept] == [0.9, 0.7]
    np.testing.assert_allclose(kept[0][1], (0.9 * boxes[1] + 0.6 * boxes[0]) / 1.5)
    np.testing.assert_allclose(kept[0][2], np.full((7, 2), 0.9 / 1.5))
    np.testing.assert_allclose(kept[1][1], boxes[2])
    assert len(weighted_nms(boxes, keypoints, scores, threshold=0.95)) == 3


def test_letterbox_centres_the_frame_and_maps_back():
    """640x480 fits as 192x144 with 24 rows of zeros above and below; normalised input points
    map back to the frame's pixels."""
    frame = np.zeros((480, 640, 3), np.uint8)
    frame[200:280, 300:340] = 255  # a bright block around (320, 240)
    tensor, box = letterbox(frame)
    assert tensor.shape == (192, 192, 3) and tensor.dtype == np.float32
    assert box == Letterbox(0.3, 0.0, 24.0)
    assert tensor[:24].max() == 0 and tensor[-24:].max() == 0
    rows, cols = np.nonzero(tensor[..., 0] > 0.5)
    np.testing.assert_allclose(box.to_frame(np.array([cols.mean() + 0.5, rows.mean() + 0.5]) / 192),
                               [320, 240], atol=1.0)  # fmt: skip
    np.testing.assert_allclose(box.to_frame(np.array([[0.0, 24 / 192], [1.0, 168 / 192]])),
                               [[0, 0], [640, 480]], atol=1e-9)  # fmt: skip


def test_detector_decodes_and_unpads_a_hand_built_output():
    """One anchor with a high logit and its near twin merge into one palm in frame pixels."""
    anchors = ssd_anchors()
    regressors = np.zeros((1, 2016, 18), np.float32)
    logits = np.full((1, 2016, 1), -50.0, np.float32)
    target = 1152 + 6 * (6 * 12 + 6)  # stride 16 cell (6, 6): centre (6.5/12, 6.5/12)
    regressors[0, target, :4] = [0.0, 0.0, 24.0, 24.0]
    regressors[0, target, 4:6] = [0.0, 12.0]  # wrist below the centre
    regressors[0, target + 1, :4] = [0.0, 0.0, 24.0, 24.0]
    logits[0, target] = 5.0
    logits[0, target + 1] = 3.0
    fake = FakeInterpreter([(1, 192, 192, 3)], {"Identity": regressors, "Identity_1": logits})
    detector = PalmDetector(interpreter=fake)
    palms = detector.detect(np.zeros((480, 640, 3), np.uint8))
    assert len(palms) == 1
    centre_in = anchors[target] * 192  # input pixels
    centre = (centre_in - [0.0, 24.0]) / 0.3
    np.testing.assert_allclose((palms[0].box[:2] + palms[0].box[2:]) / 2, centre, atol=1e-4)
    np.testing.assert_allclose(palms[0].box[2:] - palms[0].box[:2], [80.0, 80.0], atol=1e-4)
    w = sigmoid_scores(np.array([5.0, 3.0]))
    expected_wrist = centre + [0.0, 40.0 * w[0] / w.sum()]  # the twin's keypoints sit at centre
    np.testing.assert_allclose(palms[0].keypoints[0], expected_wrist, atol=1e-4)
    assert palms[0].score == pytest.approx(float(sigmoid_scores(np.array(5.0))))
    assert fake.given[0].shape == (1, 192, 192, 3)
