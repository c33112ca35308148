"""Predictions files, challenge submissions and the existence gate."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from forehand.forecasting.metric import PredictionWarning
from forehand.forecasting.predictions import (
    PREDICTIONS_FORMAT,
    PredictionFormatError,
    PredictionRecord,
    gate_by_existence,
    make_submission,
    read_predictions,
    write_predictions,
)

RNG = np.random.default_rng(7)
REGRESSION = {sid: RNG.uniform(1.0, 400.0, 21) for sid in ("611_24025", "3_99", "12_7")}
EXISTENCE = {sid: RNG.uniform(0.0, 1.0, 21) for sid in REGRESSION}


def write_json(path: Path, text: str) -> Path:
    path.write_text(text, encoding="utf-8")
    return path


def forehand_document(regression: list, existence: list, tag: str = PREDICTIONS_FORMAT) -> dict:
    return {
        "format": tag,
        "num_views": 2,
        "predictions": {"3_99": {"regression": regression, "existence": existence}},
    }


# ---------------------------------------------------------------------------------------------
# forehand's format


def test_write_read_round_trip(tmp_path):
    """Records written by write_predictions read back exactly, with existence."""
    preds = {sid: PredictionRecord(REGRESSION[sid], EXISTENCE[sid]) for sid in REGRESSION}
    path = write_predictions(tmp_path / "preds.json", preds, num_views=2)
    records = read_predictions(path)
    assert list(records) == list(REGRESSION)
    for sid, record in records.items():
        np.testing.assert_array_equal(record.regression, REGRESSION[sid])
        np.testing.assert_array_equal(record.existence, EXISTENCE[sid])
        assert record.contact_delay == REGRESSION[sid][20]
    document = json.loads(path.read_text())
    assert document["format"] == PREDICTIONS_FORMAT and document["num_views"] == 2


def test_write_accepts_pairs_and_refuses_overwrite(tmp_path):
    """(regression, existence) pairs are accepted; an existing file is kept unless overwrite."""
    preds = {sid: (REGRESSION[sid], EXISTENCE[sid]) for sid in REGRESSION}
    path = write_predictions(tmp_path / "preds.json", preds, num_views=1)
    with pytest.raises(FileExistsError, match="preds.json already exists"):
        write_predictions(path, preds, num_views=1)
    write_predictions(path, {"3_99": preds["3_99"]}, num_views=1, overwrite=True)
    assert list(read_predictions(path)) == ["3_99"]


@pytest.mark.parametrize(
    ("value", "message"),
    [
        ((np.zeros(20), np.zeros(21)), r"sample 3_99: regression: expected 21 numbers"),
        ((np.zeros(21), np.zeros(42)), r"sample 3_99: existence: expected 21 numbers"),
        ((np.full(21, np.nan), np.zeros(21)), r"sample 3_99: regression\[0\]: value is nan"),
        ((np.zeros(21), np.full(21, 1.5)), r"sample 3_99: existence\[0\]: probability 1.5"),
        (np.zeros(21), r"sample 3_99: an existence vector is required"),
    ],
)
def test_write_refuses_bad_records(tmp_path, value, message):
    """Bad records are refused before anything is written, naming the sample and field."""
    path = tmp_path / "preds.json"
    with pytest.raises(ValueError, match=message):
        write_predictions(path, {"3_99": value}, num_views=1)
    assert not path.exists()


def test_write_refuses_bad_num_views(tmp_path):
    """num_views must be a positive integer."""
    with pytest.raises(ValueError, match="num_views"):
        write_predictions(tmp_path / "p.json", {}, num_views=0)


@pytest.mark.parametrize(
    ("document", "message"),
    [
        (forehand_document([0.0] * 21, [0.5] * 21, tag="forehand/0"), r"unknown format tag"),
        (forehand_document([0.0] * 20, [0.5] * 21), r"'3_99'\]\.regression: expected 21"),
        (forehand_document([0.0] * 21, [0.5] * 20 + [1.01]), r"'3_99'\]\.existence\[20\]"),
        (forehand_document([0.0] * 21, [-0.1] + [0.5] * 20), r"outside \[0, 1\]"),
        (forehand_document(["NaN"] + [0.0] * 20, [0.5] * 21), r"regression\[0\]: .* 'NaN'"),
        ({"format": PREDICTIONS_FORMAT, "num_views": 2}, r"predictions: expected an object"),
        ({"format": PREDICTIONS_FORMAT, "predictions": {}}, r"num_views: expected a positive"),
        (
            {"format": PREDICTIONS_FORMAT, "num_views": 1, "predictions": {"3_99": {}}},
            r"'3_99'\]: missing field 'regression'",
        ),
    ],
)
def test_read_forehand_format_errors(tmp_path, document, message):
    """Every malformed forehand file names the file, the sample id and the field."""
    path = write_json(tmp_path / "bad.json", json.dumps(document))
    with pytest.raises(PredictionFormatError, match=message) as error:
        read_predictions(path)
    assert "bad.json" in str(error.value)


# ---------------------------------------------------------------------------------------------
# Submissions and plain list files


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("[1, 2, 3]", r"top level must be a JSON object, got list"),
        ('"predictions"', r"top level must be a JSON object, got str"),
        ('{"3_99": [NaN' + ", 0" * 19 + "]}", r"sample '3_99'\[0\]: value is nan"),
        ('{"3_99": [0' + ", 0" * 18 + ", Infinity]}", r"sample '3_99'\[19\]: value is inf"),
        (
            '{"3_99": ["NaN"' + ", 0" * 19 + "]}",
            r"sample '3_99'\[0\]: expected a number, got 'NaN'",
        ),
        ('{"3_99": [0' + ", 0" * 19 + ', "Infinity"]}', r"sample '3_99'\[20\]: .* 'Infinity'"),
        ('{"3_99": [0' + ", 0" * 18 + "]}", r"sample '3_99': expected 20 or 21 numbers"),
        ('{"3_99": [0' + ", 0" * 21 + "]}", r"sample '3_99': expected 20 or 21 numbers"),
        ('{"3_99": {"x": 1}}', r"sample '3_99': expected a list of 20 or 21 numbers"),
        ('{"3_99": [true' + ", 0" * 19 + "]}", r"sample '3_99'\[0\]: expected a number"),
        ('{"3_99": [0, 0,', r"line 1: not valid JSON"),
    ],
)
def test_read_list_file_errors(tmp_path, text, message):
    """Every malformed submission names the file and the sample id (and entry) at fault."""
    path = write_json(tmp_path / "submission.json", text)
    with pytest.raises(PredictionFormatError, match=message) as error:
        read_predictions(path)
    assert "submission.json" in str(error.value)


def test_submission_round_trip(tmp_path):
    """make_submission (x 30) then read_predictions (/ 30) gives back the 20 coordinates."""
    path = make_submission(REGRESSION, list(REGRESSION), tmp_path / "submission.json")
    records = read_predictions(path)
    for sid, record in records.items():
        assert record.regression.shape == (20,) and record.existence is None
        assert record.contact_delay is None
        np.testing.assert_allclose(record.regression, REGRESSION[sid][:20], rtol=1e-12)


def test_submission_values_are_scaled_and_ordered(tmp_path):
    """The file holds 20 values x 30 per sample, keyed in the order of sample_ids."""
    order = ["12_7", "611_24025", "3_99"]
    path = make_submission(REGRESSION, order, tmp_path / "submission.json")
    document = json.loads(path.read_text())
    assert list(document) == order
    for sid in order:
        np.testing.assert_allclose(document[sid], 30.0 * REGRESSION[sid][:20], rtol=1e-12)


def test_plain_pixel_file_with_scale_one(tmp_path):
    """A {sid: [21 floats]} file in pixels reads unchanged with submission_scale=1."""
    text = json.dumps({"3_99": list(range(21)), "4_5": [1.5] * 20})
    records = read_predictions(write_json(tmp_path / "plain.json", text), submission_scale=1)
    np.testing.assert_array_equal(records["3_99"].regression, np.arange(21.0))
    assert records["3_99"].contact_delay == 20.0
    np.testing.assert_array_equal(records["4_5"].regression, np.full(20, 1.5))


def test_make_submission_missing_id(tmp_path):
    """A sample id without a prediction is an error naming it; nothing is written."""
    path = tmp_path / "submission.json"
    with pytest.raises(ValueError, match=r"1 of 2 samples have no prediction, e\.g\. 5_5"):
        make_submission(REGRESSION, ["3_99", "5_5"], path)
    assert not path.exists()


def test_make_submission_refuses_nan_and_overwrite(tmp_path):
    """A NaN is an error naming the sample; an existing file is kept unless overwrite."""
    path = tmp_path / "submission.json"
    with pytest.raises(ValueError, match=r"sample 3_99: regression\[0\]: value is nan"):
        make_submission({"3_99": np.full(21, np.nan)}, ["3_99"], path)
    one = {"3_99": REGRESSION["3_99"]}
    make_submission(one, ["3_99"], path)
    with pytest.raises(FileExistsError):
        make_submission(one, ["3_99"], path)
    make_submission({"12_7": REGRESSION["12_7"]}, ["12_7"], path, overwrite=True)
    assert list(json.loads(path.read_text())) == ["12_7"]


def test_make_submission_warns_on_extra_and_refuses_duplicates(tmp_path):
    """Predictions not asked for are left out with a warning; repeated sample ids are refused."""
    with pytest.warns(PredictionWarning, match=r"2 predictions .* left out"):
        path = make_submission(REGRESSION, ["3_99"], tmp_path / "submission.json")
    assert list(json.loads(path.read_text())) == ["3_99"]
    with pytest.raises(ValueError, match="same id twice"):
        make_submission(REGRESSION, ["3_99", "3_99"], tmp_path / "other.json")


def test_make_submission_with_threshold_gates(tmp_path):
    """With a threshold, points whose existence is below it are written as (0, 0)."""
    existence = np.ones(21)
    existence[4:6] = 0.1  # p2 left
    preds = {"3_99": PredictionRecord(REGRESSION["3_99"], existence)}
    path = make_submission(preds, ["3_99"], tmp_path / "submission.json", threshold=0.5)
    values = np.asarray(json.loads(path.read_text())["3_99"])
    assert values[4] == values[5] == 0.0
    np.testing.assert_allclose(values[:4], 30.0 * REGRESSION["3_99"][:4], rtol=1e-12)
    with pytest.raises(ValueError, match="sample 3_99: gating needs an existence vector"):
        make_submission(
            {"3_99": REGRESSION["3_99"]}, ["3_99"], tmp_path / "other.json", threshold=0.5
        )


# ---------------------------------------------------------------------------------------------
# Existence gate


def test_gate_uses_mean_of_x_and_y_probabilities():
    """A point is gated off iff the mean of its x and y probabilities is below the threshold."""
    regression = np.arange(1.0, 22.0)
    existence = np.ones(21)
    existence[0:2] = (0.9, 0.9)  # mean 0.9: kept
    existence[2:4] = (0.2, 0.4)  # mean 0.3: gated
    existence[4:6] = (0.6, 0.3)  # mean 0.45: gated although x is above 0.5
    existence[6:8] = (0.7, 0.4)  # mean 0.55: kept although y is below 0.5
    existence[8:10] = (0.5, 0.5)  # mean 0.5 equals the threshold: kept
    existence[20] = 0.0  # the contact delay is never gated
    gated = gate_by_existence(regression, existence, 0.5)
    expected = regression.copy()
    expected[2:6] = 0.0
    np.testing.assert_array_equal(gated, expected)
    assert regression[2] == 3.0  # the input is not modified


def test_gate_batches():
    """(N, 21) inputs are gated row by row; threshold 0 keeps all, threshold 1 drops all below 1."""
    regression = RNG.uniform(1, 100, (4, 21))
    existence = RNG.uniform(0.01, 0.99, (4, 21))
    np.testing.assert_array_equal(gate_by_existence(regression, existence, 0.0), regression)
    dropped = gate_by_existence(regression, existence, 1.0)
    assert (dropped[:, :20] == 0).all()
    np.testing.assert_array_equal(dropped[:, 20], regression[:, 20])
    rows = [gate_by_existence(r, e, 0.5) for r, e in zip(regression, existence, strict=True)]
    np.testing.assert_array_equal(gate_by_existence(regression, existence, 0.5), np.stack(rows))


@pytest.mark.parametrize(
    ("shapes", "threshold", "message"),
    [
        (((21,), (21,)), 1.5, r"threshold must be a probability"),
        (((21,), (21,)), -0.1, r"threshold must be a probability"),
        (((2, 21), (2, 20)), 0.5, r"must have the same shape"),
        (((3,), (3,)), 0.5, r"must have the same shape"),
    ],
)
def test_gate_rejects_bad_input(shapes, threshold, message):
    """A threshold outside [0, 1] or mismatched shapes raise ValueError."""
    with pytest.raises(ValueError, match=message):
        gate_by_existence(np.zeros(shapes[0]), np.zeros(shapes[1]), threshold)
