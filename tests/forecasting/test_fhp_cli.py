"""The forecaster end to end through the CLI and the Forecaster object, on the tiny dataset."""

import json
import subprocess
import sys

import numpy as np
import pytest

from forehand.forecasting.evaluate import split_annotations
from forehand.forecasting.predictor import Forecaster
from forehand.forecasting.video import read_clip


def forehand(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "forehand.cli.main", *args], capture_output=True, text=True
    )


@pytest.fixture(scope="module")
def trained_run(synthetic_dataset, tmp_path_factory):
    """One epoch of XXS at 64 px through `forehand fhp train`."""
    run = tmp_path_factory.mktemp("fhp_run") / "run"
    out = forehand(
        "fhp",
        "train",
        "--data",
        str(synthetic_dataset.root),
        "--out",
        str(run),
        "--set",
        'model.preset="XXS"',
        "--set",
        "model.normalise_targets=true",
        "--set",
        "optim.epochs=1",
        "--set",
        "optim.warmup_epochs=0",
        "--set",
        "optim.batch_size=4",
        "--set",
        "transform.input_size=64",
        "--set",
        "transform.short_side=64",
        "--set",
        "data.num_frames=4",
    )
    assert out.returncode == 0, out.stderr
    assert "1 epochs" in out.stdout
    return run


def test_predict_writes_predictions_and_submission_and_scores(
    trained_run, synthetic_dataset, tmp_path
):
    """`fhp predict` on the test split writes both JSON files and prints the metric table."""
    predictions, submission = tmp_path / "pred.json", tmp_path / "sub.json"
    out = forehand(
        "fhp",
        "predict",
        "--checkpoint",
        str(trained_run / "best.pt"),
        "--data",
        str(synthetic_dataset.root),
        "--split",
        "test",
        "--views",
        "2",
        "--crops",
        "3",
        "--out",
        str(predictions),
        "--submission",
        str(submission),
    )
    assert out.returncode == 0, out.stderr
    assert "2 views x 3 crops" in out.stdout and "M.Disp" in out.stdout
    document = json.loads(predictions.read_text())
    ids = {s.sample_id for s in split_annotations(synthetic_dataset.root, "test").samples}
    assert set(document["predictions"]) == ids
    sub = json.loads(submission.read_text())
    sid = next(iter(ids))
    np.testing.assert_allclose(
        np.array(sub[sid]) / 30.0, document["predictions"][sid]["regression"][:20], rtol=1e-9
    )


def test_evaluate_scores_a_submission_like_the_predictions(
    trained_run, synthetic_dataset, tmp_path
):
    """`fhp evaluate` gives the same Total for the predictions file and its x30 submission."""
    predictions, submission = tmp_path / "pred.json", tmp_path / "sub.json"
    forehand(
        "fhp",
        "predict",
        "--checkpoint",
        str(trained_run / "best.pt"),
        "--data",
        str(synthetic_dataset.root),
        "--split",
        "val",
        "--out",
        str(predictions),
        "--submission",
        str(submission),
    )
    annotations = synthetic_dataset.root / "annotations" / "fho_hands_val.json"
    totals = []
    for path in (predictions, submission):
        out = forehand(
            "fhp",
            "evaluate",
            "--annotations",
            str(annotations),
            "--predictions",
            str(path),
            "--json",
        )
        assert out.returncode == 0, out.stderr
        totals.append(json.loads(out.stdout)["Total"])
    assert totals[0] == pytest.approx(totals[1], rel=1e-9)


def test_evaluate_names_a_missing_sample(synthetic_dataset, tmp_path):
    """A predictions file without some samples is an error that says how many are missing."""
    annotations = synthetic_dataset.root / "annotations" / "fho_hands_val.json"
    path = tmp_path / "partial.json"
    path.write_text(json.dumps({"1_2": [1.0] * 20}))
    out = forehand("fhp", "evaluate", "--annotations", str(annotations), "--predictions", str(path))
    assert out.returncode == 2
    count = synthetic_dataset.num_samples["val"]
    assert f"{count} of {count} samples have no prediction, e.g. " in out.stderr


def test_baselines_command_prints_both(synthetic_dataset):
    """`fhp baselines` scores mean-position and no-motion on a split."""
    out = forehand(
        "fhp", "baselines", "--data", str(synthetic_dataset.root), "--split", "val", "--json"
    )
    assert out.returncode == 0, out.stderr
    assert set(json.loads(out.stdout)) == {"mean_position", "no_motion"}


def test_forecaster_predicts_a_hand_forecast_in_frame_pixels(trained_run, synthetic_dataset):
    """Forecaster.predict on 60 frames equals the dataset path and gives a HandForecast."""
    forecaster = Forecaster.from_checkpoint(trained_run / "best.pt", num_views=2, device="cpu")
    sample = split_annotations(synthetic_dataset.root, "val").samples[0]
    frames = read_clip(synthetic_dataset.root / "cropped_videos_ant" / sample.clip_name)
    forecast = forecaster.predict(frames, t0=5.0)
    assert forecast.positions_px.shape == (2, 5, 2) and forecast.existence.shape == (2, 5)
    assert np.all((forecast.existence >= 0) & (forecast.existence <= 1))
    assert forecast.frame_size == frames.shape[1:3]
    assert forecast.key_times[0] == pytest.approx(5.0 + 1 / 30)

    from forehand.forecasting.dataset import FHPClipDataset
    from forehand.forecasting.inference import predict_dataset
    from forehand.forecasting.sampling import EvenViewSampler

    dataset = FHPClipDataset(
        [sample],
        synthetic_dataset.root / "cropped_videos_ant",
        EvenViewSampler(num_frames=forecaster.num_frames, num_views=2),
        forecaster.transforms,
        train=False,
    )
    regression, _ = predict_dataset(forecaster.model, dataset)[sample.sample_id]
    np.testing.assert_allclose(
        forecaster.predict_outputs(frames)[0], regression, rtol=1e-5, atol=1e-3
    )


def test_forecaster_rejects_frames_that_are_not_rgb(trained_run):
    """Frames of the wrong shape or type are refused with the shape in the message."""
    forecaster = Forecaster.from_checkpoint(trained_run / "best.pt", device="cpu")
    with pytest.raises(ValueError, match="shape"):
        forecaster.predict(np.zeros((60, 96, 128), np.uint8), t0=0.0)
    with pytest.raises(ValueError, match="uint8"):
        forecaster.predict(np.zeros((60, 96, 128, 3), np.float32), t0=0.0)
