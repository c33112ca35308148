import csv
import json
from pathlib import Path

import numpy as np
import pytest
import torch

from forehand.forecasting.model import make_model
from forehand.forecasting.train import CHECKPOINT_FORMAT
from forehand.forecasting.train_config import TrainConfig
from forehand.hrc.bench.suite import run_suite
from forehand.hrc.cell.workcell import Workcell
from forehand.hrc.reports.demo import DemoConfig, run_demo
from forehand.hrc.reports.demo_shifts import shipped_modes
from forehand.hrc.runtime.metrics import aggregate
from forehand.hrc.runtime.specs import load_forecaster
from forehand.hrc.scenario.splits import split_of
from forehand.settings import to_toml


@pytest.fixture(scope="module")
def report(tmp_path_factory):
    """One short demo with perfect forecasts (fast): the report folder and its summary."""
    out = tmp_path_factory.mktemp("demo") / "report"
    config = DemoConfig(episodes=2, seconds=8.0, forecaster="perfect", video_seconds=4.0,
                        video_size=(160, 120), keyframes=2, shift_units=1,
                        shift_planners=("reactive", "proactive:knowable"))  # fmt: skip
    summary = run_demo(out, config, progress=False)
    return out, summary


def test_demo_writes_every_part_of_the_report(report):
    out, summary = report
    planners = ("static", "reactive", "paper", "proactive", "oracle")
    expected = {"summary.json", "summary.csv", "comparison.md", "episode.mp4", "keyframes.png"}
    expected |= {f"gantt_{p}.png" for p in planners}
    assert expected <= {p.name for p in out.iterdir()}
    for name in expected - {"summary.json", "summary.csv", "comparison.md"}:
        assert (out / name).stat().st_size > 1000, name
    saved = json.loads((out / "summary.json").read_text())
    assert saved["seeds"] == [0, 1] and set(saved["aggregates"]) == set(planners)
    assert saved["loop_step_ms"]["count"] > 0


def test_demo_shows_a_held_out_shift_per_planner_and_the_gain_per_safety_mode(report):
    out, summary = report
    shift = summary["shift"]
    assert split_of(shift["seed"]) == "heldout"
    assert set(shift["metrics"]) == {"reactive", "proactive:knowable"}
    for metrics in shift["metrics"].values():
        assert metrics["finished"] and metrics["inspections"] == 2  # 1 unit: two inspections
    assert (out / "shift_gantt.png").stat().st_size > 1000
    text = (out / "shift_comparison.md").read_text()
    assert "| proactive:knowable |" in text and "safety mode pfl" in text  # the default cell's
    modes = shipped_modes()
    assert modes is not None, "the package ships the real-cells benchmark's gains"
    assert set(modes["modes"]) == {"pfl", "ssm", "strict"}
    assert (out / "safety_mode_gain.png").stat().st_size > 1000


def test_demo_csv_rows_agree_with_the_json_aggregates(report):
    """summary.csv has one row per planner and episode; their mean makespan is the JSON's."""
    out, summary = report
    with open(out / "summary.csv") as handle:
        rows = list(csv.DictReader(handle))
    assert len(rows) == 2 * 5
    for planner, values in summary["aggregates"].items():
        mine = [float(r["makespan"]) for r in rows if r["planner"] == planner]
        assert np.mean(mine) == pytest.approx(values["makespan_mean"])


def test_the_video_shows_its_seconds_at_its_frame_rate(report):
    """4 s at the default 15 fps: 60 frames of 160 x 120, every other frame of the episode."""
    import av

    out, summary = report
    assert summary["config"]["video_fps"] == 15
    with av.open(str(out / "episode.mp4")) as container:
        stream = container.streams.video[0]
        frames = [frame.to_ndarray(format="rgb24") for frame in container.decode(stream)]
        assert stream.average_rate == 15
    assert len(frames) == 60 and frames[0].shape == (120, 160, 3)


def test_demo_says_where_its_time_went(report):
    """summary.json splits the wall time into render, forecast, plan, report and other; the
    parts add up to it, and each part that ran took time."""
    out, summary = report
    saved = json.loads((out / "summary.json").read_text())
    parts = saved["time"]
    assert list(parts) == ["render", "forecast", "plan", "report", "other"]
    assert sum(p["seconds"] for p in parts.values()) == pytest.approx(saved["wall_seconds"])
    assert sum(p["percent"] for p in parts.values()) == pytest.approx(100.0)
    for name in ("render", "forecast", "plan", "report"):  # video frames; perfect forecasts
        assert parts[name]["seconds"] > 0, name
    assert parts["other"]["seconds"] >= 0


def test_demo_refuses_to_overwrite_a_report(report):
    out, _ = report
    with pytest.raises(FileExistsError, match="--overwrite"):
        run_demo(out, DemoConfig(episodes=1, seconds=2.0, forecaster="perfect"), progress=False)


def test_suite_runs_every_planner_on_the_same_episodes():
    """Same seeds for all planners; the supervisor holds: no planner touches a hand."""
    run = run_suite(Workcell(), episodes=2, seconds=10.0, first_seed=5)
    assert run.seeds == (5, 6)
    for planner, rows in run.metrics.items():
        assert len(rows) == 2
        assert aggregate(rows)["min_hand_robot_distance_min"] > 0, planner


@pytest.mark.parametrize(
    "changes, field",
    [({"episodes": 0}, "episodes"), ({"planners": ("proactive", "clairvoyant")}, "planners"),
     ({"video_size": (321, 240)}, "video_size"), ({"seconds": -1.0}, "seconds"),
     ({"video_shadows": "yes"}, "video_shadows"), ({"video_fps": 60}, "video_fps")],
)  # fmt: skip
def test_bad_demo_settings_name_the_field(changes, field):
    with pytest.raises(ValueError, match=f"demo.{field}"):
        DemoConfig(**changes)


def test_missing_checkpoint_is_named(tmp_path):
    with pytest.raises(FileNotFoundError, match="nowhere.pt"):
        load_forecaster(str(tmp_path / "nowhere.pt"))


def test_a_file_that_is_not_a_checkpoint_is_refused(tmp_path):
    junk = tmp_path / "junk.pt"
    junk.write_bytes(b"not a checkpoint at all")
    with pytest.raises(ValueError, match="junk.pt: not a forehand forecaster checkpoint"):
        load_forecaster(str(junk))


def test_weights_that_do_not_match_their_config_are_refused(tmp_path):
    """A checkpoint whose config says XXS but whose weights are XS: named, with the preset."""
    config = TrainConfig.from_toml(Path(__file__).parents[3] / "configs" / "fhp_sim.toml")
    state = {"format": CHECKPOINT_FORMAT, "config": to_toml(config),
             "model": make_model("XS").state_dict()}  # fmt: skip
    path = tmp_path / "mismatch.pt"
    torch.save(state, path)
    with pytest.raises(ValueError, match="mismatch.pt: the weights do not match.*'XXS'"):
        load_forecaster(str(path))


def test_a_workcell_without_four_workpieces_leaves_the_paper_planner_out(tmp_path):
    """The paper's mapping has 4 image regions: with 3 workpieces the demo warns and runs the
    other planners."""
    import dataclasses

    cell = Workcell()
    three = dataclasses.replace(cell, workpieces=cell.workpieces[:3])
    config = DemoConfig(episodes=1, seconds=4.0, forecaster="perfect", video_seconds=2.0,
                        video_size=(160, 120), keyframes=1, shift_units=1,
                        shift_planners=("reactive",))  # fmt: skip
    with pytest.warns(RuntimeWarning, match="paper planner is left out"):
        summary = run_demo(tmp_path / "three", config, three, progress=False)
    assert set(summary["aggregates"]) == {"static", "reactive", "proactive", "oracle"}


def test_the_video_in_stretches_is_the_video_in_one_go():
    """The demo renders its video in two workers' stretches: each frame must come out as it
    does when the whole video is rendered at once (no renderer state carried between frames)."""
    from forehand.hrc.reports.report import _video_frames, _video_stretch
    from forehand.hrc.scenario.episode_frames import with_image_size

    workcell = Workcell()
    run = run_suite(workcell, episodes=1, seconds=3.0, first_seed=2, planners=("proactive",),
                    keep=[2])  # fmt: skip
    episode, log = run.episodes[2], run.logs[("proactive", 2)]
    history = run.forecasts[("proactive", 2)]
    cell = with_image_size(workcell, (160, 120))
    shown = np.arange(0, 60, 4)
    whole = np.stack(list(_video_frames(cell, episode, log, history, shown, False, None)))
    halves = [_video_stretch((cell, episode, log, tuple(history), part, False))
              for part in np.array_split(shown, 2)]  # fmt: skip
    assert whole.shape == (15, 120, 160, 3)
    assert np.array_equal(np.concatenate(halves), whole)
    assert len({frame.tobytes() for frame in whole}) > 1  # the episode moves: frames differ
