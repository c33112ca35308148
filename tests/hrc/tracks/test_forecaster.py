"""The track forecaster in a cell: recording, training, forecasts, refusals, and the loop."""

import os

import numpy as np
import pytest
from tracks_cases import FAMILY, SHORT, TINY

from forehand.forecasting.track_data import TrackDataError, load_records
from forehand.forecasting.track_model import GRID, OCCUPANCY_BINS
from forehand.forecasting.track_train import TrackCheckpointError
from forehand.hrc.bench.shift_metrics import shift_metrics
from forehand.hrc.cell.layouts import make_layout
from forehand.hrc.cell.workcell import Table, Workcell
from forehand.hrc.runtime.specs import is_track_forecaster, is_video_forecaster
from forehand.hrc.scenario.shift import run_shift
from forehand.hrc.tracks.forecaster import TrackForecaster
from forehand.hrc.tracks.record import record_dataset
from forehand.hrc.tracks.train import train_from_folder


def test_recorded_shifts_hold_consistent_samples_and_resume_without_remaking(recorded):
    files = sorted(recorded.glob("shift_*.npz"))
    assert [f.name for f in files] == ["shift_8.npz", "shift_9.npz"]
    stamp = [f.stat().st_mtime_ns for f in files]
    record_dataset(recorded, [8, 9], shift=SHORT, family=FAMILY, progress=False)
    assert [f.stat().st_mtime_ns for f in files] == stamp  # finished shifts are kept
    records = load_records(files, TINY.model)
    n = len(records["history"])
    assert n > 50 and records["truth"].shape == (n, 2, len(GRID), 3)
    assert records["occupied"].shape == (n, 4, OCCUPANCY_BINS)
    assert set(np.unique(records["seed"])) == {8, 9}
    # the first grid time is one frame after the snapshot: the truth barely moved from the
    # hand's last report (tracker noise 1 cm, latency 50 ms)
    seen = np.isfinite(records["truth"][:, 0, 0, 0])
    gap = np.linalg.norm(
        records["truth"][seen, 0, 0, :2] - records["anchors"][seen, 0, :2], axis=-1
    )
    assert np.median(gap) < 0.05


def test_shift_files_of_the_wrong_shape_are_refused_by_name(recorded, tmp_path):
    bad = tmp_path / "shift_1.npz"
    with np.load(recorded / "shift_8.npz") as f:
        arrays = {k: f[k] for k in f.files}
    arrays["history"] = arrays["history"][:, :10]
    np.savez(bad, **arrays)
    with pytest.raises(TrackDataError, match=r"shift_1.npz: array 'history' has shape .*x40x18"):
        load_records([bad], TINY.model)


def test_training_refuses_held_out_shifts(recorded, tmp_path):
    held = tmp_path / "held"
    held.mkdir()
    os.link(recorded / "shift_8.npz", held / "shift_1000008.npz")
    with pytest.raises(ValueError, match="held out"):
        train_from_folder(held, tmp_path / "run", TINY, progress=False)


def test_a_forecast_has_key_points_spread_occupancy_and_dense_futures(tiny_checkpoint):
    from forehand.hrc.tracks.features import ObservationBuilder
    from forehand.hrc.tracks.work_state import WorkState

    cell = make_layout(8, FAMILY)
    forecaster = TrackForecaster(tiny_checkpoint, cell)
    builder = ObservationBuilder(cell, forecaster.history_seconds)
    from forehand.hrc.perception.hands import HandReport

    for k in range(60):
        pos = np.array([[-0.2 + 0.002 * k, -0.3, 0.03], [0.2, -0.3, 0.03]])
        builder.observe(HandReport(k / 30, pos, np.ones(2, bool), np.ones(2)), np.zeros(3))
    prediction = forecaster.predict(builder.observation(2.0, WorkState.idle(4)))
    f = prediction.forecast
    assert f.t0 == 2.0 and f.key_offsets[0] == pytest.approx(1 / 30)
    assert f.occupancy.probabilities.shape == (4, OCCUPANCY_BINS)
    assert f.uncertainty_m.shape == (2, 5) and (f.uncertainty_m > 0).all()
    world = np.concatenate([f.positions_m, np.full((2, 5, 1), 0.03)], axis=-1)
    assert np.allclose(f.positions_px, forecaster.camera.project(world))
    assert prediction.weights.sum() == pytest.approx(1.0)
    points, times = prediction.dense()
    assert points.shape == (80, 2, 3) and times[0] == pytest.approx(2.1)


def test_checkpoints_for_another_table_and_observations_of_the_wrong_shape_are_refused(
    tiny_checkpoint, tmp_path
):
    import torch

    from forehand.forecasting.track_train import FEATURE_VERSION
    from forehand.hrc.perception.hands import HandReport
    from forehand.hrc.tracks.features import ObservationBuilder
    from forehand.hrc.tracks.work_state import WorkState

    table = make_layout(8, FAMILY).table
    length, width = table.length, table.width
    other = Workcell(table=Table(length=length - 0.3))
    # a checkpoint of the old features (positions over the table's half sizes, no "features"
    # in its cell record) fits only its own table: refused for another, naming its table...
    state = torch.load(tiny_checkpoint, weights_only=True)
    assert state["cell"]["features"] == FEATURE_VERSION == 2
    old = dict(state, cell={k: v for k, v in state["cell"].items() if k != "features"})
    torch.save(old, tmp_path / "old.pt")
    with pytest.raises(TrackCheckpointError,
                       match=rf"made for a table of \[{length}, {width}\] m"):  # fmt: skip
        TrackForecaster(tmp_path / "old.pt", other)
    # ...and on its own table too: this forehand no longer makes its features
    with pytest.raises(TrackCheckpointError, match="features of version 1"):
        TrackForecaster(tmp_path / "old.pt", make_layout(8, FAMILY))
    # a checkpoint of the person's-frame features serves a table of another size
    assert (round(other.table.length, 4), other.table.width) != (round(length, 4), width)
    forecaster = TrackForecaster(tiny_checkpoint, other)
    builder = ObservationBuilder(other)
    for k in range(60):
        t = k / 30
        hands = np.array([[-0.2 + 0.05 * t, -0.3, 0.03], [0.2, -0.3, 0.03]])
        builder.observe(HandReport(t, hands, np.ones(2, bool), np.ones(2)), np.zeros(3) + 0.3)
    prediction = forecaster.predict(builder.observation(2.0, WorkState.idle(4)))
    assert prediction.modes.shape == (TINY.model.modes, 2, len(GRID), 2)
    assert np.isfinite(prediction.modes).all() and np.isclose(prediction.weights.sum(), 1.0)
    assert prediction.forecast.occupancy.probabilities.shape[0] == len(other.workpieces)
    # observations of the wrong shape are refused
    forecaster = TrackForecaster(tiny_checkpoint, make_layout(8, FAMILY))
    obs = ObservationBuilder(make_layout(8, FAMILY), 2.0).observation(0.0, WorkState.idle(4))
    with pytest.raises(
        ValueError, match=r"history has shape \(20, 18\), the forecaster .* \(40, 18\)"
    ):
        forecaster.predict(obs)


def test_the_probabilistic_planner_on_the_track_forecaster_runs_a_shift(tiny_checkpoint):
    spec = f"proactive:{tiny_checkpoint}"
    assert is_track_forecaster(str(tiny_checkpoint)) and not is_video_forecaster(
        str(tiny_checkpoint)
    )
    cell = make_layout(8, FAMILY)
    run = run_shift(cell, 8, spec, SHORT)
    assert run.log.finished and shift_metrics(run).inspections == 4
    planned = [d for t, d in run.log.decisions if t > 0]
    assert planned and all("fallback" not in d.extras for d in planned)  # it planned on forecasts
