"""The official FHP metric against cases worked out by hand, and evaluate_predictions' checks."""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pytest

from forehand.forecasting.annotations import (
    annotation_document,
    keyframe_record,
    parse_annotations,
    read_annotations,
    write_annotations,
)
from forehand.forecasting.fhp_format import coordinate_index
from forehand.forecasting.metric import (
    FHPMetrics,
    PredictionWarning,
    evaluate_predictions,
    fhp_metrics,
)
from forehand.forecasting.predictions import PredictionRecord

OFFSETS = {"pre_45": 0, "pre_30": 15, "pre_15": 30, "pre_frame": 45, "contact_frame": 60}
NO_BOXES = "no boxes"


def frame_record(pre45: int, keyframes: dict[str, Any]) -> dict[str, Any]:
    """A frame record; ``keyframes`` maps a name to (left, right), or NO_BOXES; absent = no key."""
    record: dict[str, Any] = {}
    for name, hands in keyframes.items():
        frame = pre45 + OFFSETS[name]
        if hands == NO_BOXES:
            record[name] = keyframe_record(frame, frame - 50)
        else:
            record[name] = keyframe_record(frame, frame - 50, left=hands[0], right=hands[1])
    return record


def document(*records: dict[str, Any]) -> dict[str, Any]:
    clip = {"clip_id": 1, "clip_uid": "c-1", "video_uid": "v-1", "frames": list(records)}
    return annotation_document("val", [clip])


def point_row(points: dict[tuple[int, int], tuple[float, float]]) -> np.ndarray:
    """A (21,) row with (keyframe, hand) -> (x, y); all other points (0, 0)."""
    row = np.zeros(21)
    for (k, h), xy in points.items():
        ix = coordinate_index(k, h, 0)
        row[ix : ix + 2] = xy
    return row


# Sample A ("1_99"): every way a hand goes missing within one sample.
SAMPLE_A = frame_record(
    100,
    {
        "pre_45": ((100, 100), (300, 400)),
        "pre_30": ((110, 100), None),  # right hand absent from boxes
        "pre_15": NO_BOXES,  # keyframe without boxes
        "pre_frame": ((120, 100), (320, 100)),
        "contact_frame": ((130, 100), (330, 100)),
    },
)
# Sample B ("1_499"): pre_30 and contact_frame keys absent, pre_frame without boxes, no right hand.
SAMPLE_B = frame_record(
    500,
    {"pre_45": ((50, 50), None), "pre_15": ((60, 50), None), "pre_frame": NO_BOXES},
)
PREDICTIONS = {
    "1_99": point_row(
        {
            (0, 0): (103, 104),  # GT (100, 100): 3-4-5 -> 5
            (1, 0): (116, 108),  # GT (110, 100): 6-8-10 -> 10
            (2, 0): (999, 999),  # GT missing (no boxes): ignored
            (3, 0): (120, 100),  # GT (120, 100): 0
            (4, 0): (135, 112),  # GT (130, 100): 5-12-13 -> 13
            (0, 1): (0, 0),  # GT (300, 400): a (0, 0) prediction counts in full -> 500
            (1, 1): (5, 5),  # GT missing (absent from boxes): ignored
            (2, 1): (7, 7),  # GT missing (no boxes): ignored
            (3, 1): (328, 115),  # GT (320, 100): 8-15-17 -> 17
            (4, 1): (350, 121),  # GT (330, 100): 20-21-29 -> 29
        }
    ),
    "1_499": point_row(
        {
            (0, 0): (59, 62),  # GT (50, 50): 9-12-15 -> 15
            (1, 0): (1, 2),  # GT missing (key absent): ignored
            (2, 0): (67, 74),  # GT (60, 50): 7-24-25 -> 25
            (3, 0): (8, 9),  # GT missing (no boxes): ignored
            (4, 0): (3, 3),  # GT missing (contact key absent): ignored
            (0, 1): (40, 40),  # GT missing (no right hand in B): ignored
        }
    ),
}


@pytest.fixture
def annotations():
    return parse_annotations(document(SAMPLE_A, SAMPLE_B))


def test_hand_made_case_every_missing_kind(annotations):
    """Each displacement equals the hand-computed pooled mean over the valid GT points only."""
    metrics = evaluate_predictions(annotations, PREDICTIONS)
    # left M: A gives 5, 10, 0, 13; B gives 15, 25 -> 68 / 6
    assert metrics.l_mdisp == pytest.approx(68 / 6, abs=1e-6)
    assert metrics.l_mdisp_count == 6
    # left C: only A has a contact frame -> 13
    assert metrics.l_cdisp == pytest.approx(13.0, abs=1e-6)
    assert metrics.l_cdisp_count == 1
    # right M: A gives 500, 17, 29 -> 546 / 3 = 182
    assert metrics.r_mdisp == pytest.approx(182.0, abs=1e-6)
    assert metrics.r_mdisp_count == 3
    # right C: 29
    assert metrics.r_cdisp == pytest.approx(29.0, abs=1e-6)
    assert metrics.r_cdisp_count == 1
    assert metrics.num_samples == 2


def test_pooled_not_mean_of_sample_means(annotations):
    """M.Disp pools points over samples: 68 / 6, not the mean of A's 7 and B's 20 (13.5)."""
    metrics = evaluate_predictions(annotations, PREDICTIONS)
    assert metrics.l_mdisp == pytest.approx(11.333333333333334, abs=1e-6)
    assert abs(metrics.l_mdisp - 13.5) > 1.0


def test_pooling_on_arrays():
    """Sample 1 has one point at 10, sample 2 three at 2: pooled (10 + 6) / 4 = 4, not 6."""
    truth = np.stack(
        [
            point_row({(0, 0): (10, 10)}),
            point_row({(0, 0): (20, 20), (1, 0): (20, 20), (2, 0): (20, 20)}),
        ]
    )
    predicted = truth.copy()
    predicted[0, 0] += 10.0  # 10 along x
    predicted[1, [0, 4, 8]] += 2.0  # 2 along x at three keyframes
    metrics = fhp_metrics(predicted, truth)
    assert metrics.l_mdisp == pytest.approx(4.0, abs=1e-6)
    assert metrics.l_mdisp_count == 4


def test_total_is_sum_of_four(annotations):
    """Total = L_MDisp + R_MDisp + L_CDisp + R_CDisp = 68/6 + 182 + 13 + 29."""
    metrics = evaluate_predictions(annotations, PREDICTIONS)
    assert metrics.total == pytest.approx(68 / 6 + 182 + 13 + 29, abs=1e-6)
    challenge = metrics.as_challenge_dict()
    assert list(challenge) == ["L_MDisp", "R_MDisp", "L_CDisp", "R_CDisp", "Total"]
    assert challenge["Total"] == pytest.approx(235.33333333333334, abs=1e-6)
    assert challenge["R_MDisp"] == pytest.approx(182.0, abs=1e-6)


def test_hand_without_any_ground_truth_is_nan():
    """A hand never annotated gets NaN with a count of 0, and Total is NaN."""
    annotations = parse_annotations(document(SAMPLE_B))
    metrics = evaluate_predictions(annotations, {"1_499": PREDICTIONS["1_499"]})
    assert math.isnan(metrics.r_mdisp) and metrics.r_mdisp_count == 0
    assert math.isnan(metrics.r_cdisp) and metrics.r_cdisp_count == 0
    assert math.isnan(metrics.l_cdisp) and metrics.l_cdisp_count == 0  # no contact frame in B
    assert metrics.l_mdisp == pytest.approx(20.0, abs=1e-6)  # (15 + 25) / 2
    assert math.isnan(metrics.total)
    assert "n/a" in metrics.format_table()


def test_point_with_one_zero_coordinate_is_valid():
    """Only x == 0 and y == 0 together mark a missing point: GT (0, 40) vs (30, 0) counts 50."""
    truth = point_row({(4, 1): (0, 40)})[None]
    predicted = point_row({(4, 1): (30, 0)})[None]  # 30-40-50
    metrics = fhp_metrics(predicted, truth)
    assert metrics.r_cdisp == pytest.approx(50.0, abs=1e-6)
    assert metrics.r_mdisp == pytest.approx(50.0, abs=1e-6)
    assert metrics.r_cdisp_count == metrics.r_mdisp_count == 1


def test_widths_20_and_21_and_delay_ignored():
    """Predictions (N, 21) score against GT (N, 20); entry 20 (contact delay) plays no part."""
    truth = point_row({(0, 0): (10, 10)})[None, :20]
    predicted = point_row({(0, 0): (13, 14)})[None]  # 3-4-5
    predicted[0, 20] = 1e6
    assert fhp_metrics(predicted, truth).l_mdisp == pytest.approx(5.0, abs=1e-6)


def test_empty_set():
    """No samples at all: every metric NaN, every count 0."""
    metrics = fhp_metrics(np.zeros((0, 20)), np.zeros((0, 21)))
    assert metrics.num_samples == 0 and metrics.l_mdisp_count == 0
    assert math.isnan(metrics.l_mdisp)


@pytest.mark.parametrize(
    ("predicted", "truth", "message"),
    [
        (np.zeros((2, 19)), np.zeros((2, 20)), r"predictions must have shape"),
        (np.zeros(20), np.zeros((1, 20)), r"predictions must have shape"),
        (np.zeros((2, 20)), np.zeros((3, 20)), r"2 rows but ground_truth has 3"),
        (np.array([[0.0] * 19 + [np.nan]]), np.zeros((1, 20)), r"predictions row 0"),
        (np.zeros((1, 20)), np.array([[np.inf] + [0.0] * 19]), r"ground_truth row 0"),
    ],
)
def test_fhp_metrics_rejects_bad_arrays(predicted, truth, message):
    """Wrong shapes, mismatched rows and non-finite values raise a ValueError saying which."""
    with pytest.raises(ValueError, match=message):
        fhp_metrics(predicted, truth)


def test_missing_sample_ids(annotations):
    """A sample without a prediction is an error naming how many and which."""
    with pytest.raises(ValueError, match=r"1 of 2 samples have no prediction, e\.g\. 1_499"):
        evaluate_predictions(annotations, {"1_99": PREDICTIONS["1_99"]})


def test_missing_sample_ids_lists_only_a_few():
    """With many missing ids the message gives the count and the first five, then '...'."""
    records = [frame_record(100 * i, {"pre_45": ((1, 1), None)}) for i in range(1, 8)]
    annotations = parse_annotations(document(*records))
    with pytest.raises(ValueError, match=r"7 of 7 .* 1_99, 1_199, 1_299, 1_399, 1_499, \.\.\."):
        evaluate_predictions(annotations, {})


def test_extra_sample_ids_warn(annotations):
    """Predictions for unknown ids are ignored with a PredictionWarning naming them."""
    predictions = dict(PREDICTIONS, **{"9_1": np.zeros(21), "9_2": np.zeros(20)})
    with pytest.warns(PredictionWarning, match=r"2 predictions .* e\.g\. 9_1, 9_2"):
        metrics = evaluate_predictions(annotations, predictions)
    assert metrics.l_mdisp == pytest.approx(68 / 6, abs=1e-6)


@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
def test_non_finite_prediction_names_sample(annotations, bad):
    """A NaN or infinite prediction is an error naming the sample id."""
    predictions = dict(PREDICTIONS)
    predictions["1_499"] = PREDICTIONS["1_499"].copy()
    predictions["1_499"][20] = bad
    with pytest.raises(ValueError, match=r"sample 1_499: prediction holds a NaN or infinite"):
        evaluate_predictions(annotations, predictions)


@pytest.mark.parametrize("length", [0, 19, 22, 42])
def test_wrong_length_names_sample_and_length(annotations, length):
    """A prediction of the wrong length is an error naming the sample id and its length."""
    predictions = dict(PREDICTIONS, **{"1_99": np.zeros(length)})
    with pytest.raises(ValueError, match=rf"sample 1_99: .* got shape \({length},\)"):
        evaluate_predictions(annotations, predictions)


def test_non_numeric_prediction_names_sample(annotations):
    """A prediction that is not numbers is an error naming the sample id."""
    predictions = dict(PREDICTIONS, **{"1_99": ["a"] * 21})
    with pytest.raises(ValueError, match=r"sample 1_99"):
        evaluate_predictions(annotations, predictions)


def test_records_and_file_round_trip(annotations, tmp_path):
    """Records, (regression, existence) pairs and annotations read from disk: same numbers."""
    path = write_annotations(tmp_path / "fho_hands_val.json", document(SAMPLE_A, SAMPLE_B))
    records = {sid: PredictionRecord(row, np.ones(21)) for sid, row in PREDICTIONS.items()}
    from_file = evaluate_predictions(read_annotations(path), records)
    assert from_file == evaluate_predictions(annotations, PREDICTIONS)
    pairs = {sid: (row, np.ones(21)) for sid, row in PREDICTIONS.items()}
    assert evaluate_predictions(annotations, pairs) == from_file


def test_format_table_lists_both_hands(annotations):
    """The table shows both hands' displacements and point counts, and the total."""
    table = evaluate_predictions(annotations, PREDICTIONS).format_table()
    assert "left" in table and "right" in table
    assert "11.333" in table and "182.000" in table and "235.333" in table
    assert isinstance(FHPMetrics.total, property)
