"""Mean-position and no-motion baselines on tiny hand-made annotation sets."""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest

from forehand.forecasting.annotations import (
    annotation_document,
    keyframe_record,
    parse_annotations,
)
from forehand.forecasting.baselines import (
    DEFAULT_CONTACT_DELAY,
    MeanPositionBaseline,
    NoMotionBaseline,
    evaluate_baselines,
)

OFFSETS = {"pre_45": 0, "pre_30": 15, "pre_15": 30, "pre_frame": 45, "contact_frame": 60}


def frame_record(pre45: int, keyframes: dict[str, Any]) -> dict[str, Any]:
    """A frame record; ``keyframes`` maps a keyframe name to (left, right) or None (no boxes)."""
    record: dict[str, Any] = {}
    for name, hands in keyframes.items():
        frame = pre45 + OFFSETS[name]
        left, right = hands if hands is not None else (None, None)
        record[name] = keyframe_record(frame, frame - 50, left=left, right=right)
    return record


def annotations(split: str, *records: dict[str, Any]):
    clip = {"clip_id": 1, "clip_uid": "c-1", "video_uid": "v-1", "frames": list(records)}
    return parse_annotations(annotation_document(split, [clip]))


TRAIN = annotations(
    "train",
    frame_record(100, {"pre_45": ((10, 20), (100, 200)), "pre_30": ((24, 36), None)}),
    frame_record(
        500, {"pre_45": ((30, 40), None), "pre_30": None, "contact_frame": ((50, 60), None)}
    ),
)
# Per entry: left p3 ((10+30)/2, (20+40)/2) = (20, 30); left p2 (24, 36); left p1 and p have no
# value -> all left values pooled: x (10+30+24+50)/4 = 28.5, y (20+40+36+60)/4 = 39; left c
# (50, 60); right p3 (100, 200) and, pooled from it, every other right keyframe; delay 60.
TRAIN_MEAN = np.array(
    [20, 30, 100, 200, 24, 36, 100, 200, 28.5, 39, 100, 200, 28.5, 39, 100, 200, 50, 60, 100, 200]
    + [60],
    dtype=np.float64,
)
EVALUATION = annotations(
    "val",
    # left p3 (29, 42); right hand unseen at p3; contact: left (50, 42), right (160, 280)
    frame_record(1000, {"pre_45": ((29, 42), None), "contact_frame": ((50, 42), (160, 280))}),
    frame_record(2000, {"pre_45": None}),  # nothing annotated at all
)


def test_mean_position_hand_computed():
    """Each entry is the masked training mean; empty entries use the hand's pooled mean."""
    baseline = MeanPositionBaseline().fit(TRAIN)
    np.testing.assert_allclose(baseline.mean_, TRAIN_MEAN, rtol=0, atol=1e-12)
    predictions = baseline.predict(EVALUATION)
    assert list(predictions) == ["1_999", "1_1999"]
    for prediction in predictions.values():
        np.testing.assert_allclose(prediction, TRAIN_MEAN, rtol=0, atol=1e-12)


def test_mean_position_falls_back_to_zero_and_default_delay():
    """A hand never seen in training predicts 0; no contact frame gives the default delay."""
    train = annotations("train", frame_record(100, {"pre_45": ((10, 20), None)}))
    mean = MeanPositionBaseline().fit(train).mean_
    np.testing.assert_array_equal(mean[0:20:4], np.full(5, 10.0))  # left x: pooled from p3
    np.testing.assert_array_equal(mean[1:20:4], np.full(5, 20.0))  # left y
    np.testing.assert_array_equal(mean[2:20:4], np.zeros(5))  # right x
    np.testing.assert_array_equal(mean[3:20:4], np.zeros(5))  # right y
    assert mean[20] == DEFAULT_CONTACT_DELAY == 45.0


def test_no_motion_copies_p3():
    """Where p3 exists a hand stays at its p3 label; elsewhere the mean baseline is used."""
    baseline = NoMotionBaseline().fit(TRAIN)
    predictions = baseline.predict(EVALUATION.samples)  # an iterable of samples works too
    first = predictions["1_999"]
    np.testing.assert_array_equal(first[0:20:4], np.full(5, 29.0))  # left x at p3 .. c
    np.testing.assert_array_equal(first[1:20:4], np.full(5, 42.0))  # left y
    np.testing.assert_array_equal(first[2:20:4], TRAIN_MEAN[2:20:4])  # right: p3 unseen
    np.testing.assert_array_equal(first[3:20:4], TRAIN_MEAN[3:20:4])
    assert first[20] == 60.0  # contact delay from the mean baseline
    np.testing.assert_array_equal(predictions["1_1999"], TRAIN_MEAN)


def test_evaluate_baselines_hand_computed():
    """Both baselines are scored by the FHP metric with the hand-computed displacements."""
    results = evaluate_baselines(TRAIN, EVALUATION)
    assert list(results) == ["mean_position", "no_motion"]
    mean, still = results["mean_position"], results["no_motion"]
    # mean: left p3 (29, 42) vs (20, 30) -> 9-12-15; left c (50, 42) vs (50, 60) -> 18
    assert mean.l_mdisp == pytest.approx((15 + 18) / 2, abs=1e-6)
    assert mean.l_cdisp == pytest.approx(18.0, abs=1e-6)
    # no motion: left p3 exact -> 0; left c (50, 42) vs (29, 42) -> 21
    assert still.l_mdisp == pytest.approx((0 + 21) / 2, abs=1e-6)
    assert still.l_cdisp == pytest.approx(21.0, abs=1e-6)
    # both: right c (160, 280) vs the mean (100, 200) -> 60-80-100
    for metrics in (mean, still):
        assert metrics.r_mdisp == pytest.approx(100.0, abs=1e-6)
        assert metrics.r_cdisp == pytest.approx(100.0, abs=1e-6)
        assert metrics.l_mdisp_count == 2 and metrics.r_mdisp_count == 1


def test_no_motion_is_exact_at_p3():
    """Scored on its own training set, no motion has zero displacement wherever only p3 is set."""
    train = annotations("train", frame_record(100, {"pre_45": ((10, 20), (30, 40))}))
    results = evaluate_baselines(train, train)
    assert results["no_motion"].l_mdisp == 0.0 and results["no_motion"].r_mdisp == 0.0


def test_fit_errors():
    """Fitting needs samples with ground truth; predicting needs a fit."""
    with pytest.raises(ValueError, match="no training samples"):
        MeanPositionBaseline().fit(annotations("train"))
    with pytest.raises(ValueError, match="no ground truth"):
        NoMotionBaseline().fit(annotations("test_unannotated", frame_record(100, {"pre_45": None})))
    with pytest.raises(RuntimeError, match="not fitted"):
        MeanPositionBaseline().predict(EVALUATION)
    with pytest.raises(RuntimeError, match="not fitted"):
        NoMotionBaseline().predict(EVALUATION)
