"""The learned forecaster fed by rendered frames in simulation time."""

import dataclasses
from importlib import resources
from pathlib import Path

import numpy as np
import pytest

from forehand.hrc.cell.workcell import Workcell
from forehand.hrc.scenario.episode_frames import EpisodeFrames
from forehand.hrc.scenario.forecast_sources import (
    learned_forecast_fn,
    render_episode,
    sampled_frames,
)
from forehand.hrc.sim.people import cue_schedule, generate_episode


class _Recorder:
    """A stand-in Forecaster: remembers its input, forecasts the image centre."""

    def __init__(self):
        self.clips = []

    def predict(self, frames, t0):
        from forehand.forecasting.forecast import HandForecast

        self.clips.append(frames)
        h, w = frames.shape[1:3]
        regression = np.tile([w / 2, h / 2], 10).tolist() + [50.0]
        return HandForecast.from_outputs(np.array(regression), np.ones(21), t0, (h, w))


@pytest.fixture(scope="module")
def small_cell():
    cell = Workcell()
    return dataclasses.replace(cell, camera=dataclasses.replace(cell.camera, width=96, height=72))


def test_forecasts_use_the_last_two_seconds_and_back_project(small_cell):
    """At t the forecaster sees frames t-59..t; its pixels land on the table via the camera."""
    episode = generate_episode(small_cell, duration_s=3.0, rng=1)
    frames = render_episode(small_cell, episode)
    recorder = _Recorder()
    forecast_fn = learned_forecast_fn(small_cell, frames, recorder)
    assert forecast_fn(1.0) is None  # under 2 s of video yet
    forecast = forecast_fn(2.5)
    assert np.array_equal(recorder.clips[-1], frames[16:76])
    np.testing.assert_allclose(forecast.positions_m, 0.0, atol=0.02)  # centre -> look-at point
    assert forecast.t0 == 2.5


def test_frames_of_another_size_are_refused(small_cell):
    """Frames that do not match the workcell camera are an error naming both sizes."""
    with pytest.raises(ValueError, match="96x72"):
        learned_forecast_fn(small_cell, np.zeros((60, 120, 160, 3), np.uint8), _Recorder())


def test_a_forecaster_that_does_not_say_how_it_samples_gets_every_frame():
    assert np.array_equal(sampled_frames(_Recorder()), np.arange(60))


@pytest.fixture(scope="module")
def default_forecaster():
    from forehand.forecasting.predictor import Forecaster

    path = Path(str(resources.files("forehand") / "data" / "forecaster_sim_xxs.pt"))
    if not path.is_file():
        pytest.skip(f"no default forecaster at {path}")
    return lambda views=1: Forecaster.from_checkpoint(path, num_views=views, device="cpu")


def test_the_default_forecaster_samples_8_frames_at_a_stride_of_7_5(default_forecaster):
    assert sampled_frames(default_forecaster()).tolist() == [0, 7, 15, 22, 30, 37, 45, 52]
    two_views = sampled_frames(default_forecaster(views=2)).tolist()  # view 1 starts 3.75 later
    assert two_views == [0, 3, 7, 11, 15, 18, 22, 26, 30, 33, 37, 41, 45, 48, 52, 56]


@pytest.fixture(scope="module")
def forecaster_cell():
    """The workcell seen at the 160 x 120 the default forecaster was trained on."""
    cell = Workcell()
    return dataclasses.replace(cell, camera=dataclasses.replace(cell.camera, width=160, height=120))


@pytest.fixture(scope="module")
def rendered(forecaster_cell):
    """A 4 s episode with two contacts (the cue lights up), rendered in full."""
    episode = generate_episode(forecaster_cell, duration_s=4.0, rng=3)
    return episode, render_episode(forecaster_cell, episode)


def test_frames_rendered_on_demand_are_the_frames_of_the_whole_episode(forecaster_cell, rendered):
    """Any frames, in any order, repeated or not: the same pixels as the full rendering, each
    frame rendered once."""
    episode, full = rendered
    assert cue_schedule(episode).max() >= 0  # some frames show a lit workpiece
    with EpisodeFrames(forecaster_cell, episode) as frames:
        assert frames.shape == full.shape and len(frames) == len(full)
        picked = [100, 3, 100, 57, -1]
        assert np.array_equal(frames[picked], full[picked])
        assert frames.rendered == 4
        assert np.array_equal(frames[57], full[57]) and np.array_equal(frames[50:60], full[50:60])
        assert frames.rendered == 4 + 9  # 50..59 less 57, already kept
        assert np.array_equal(frames.render([7, 8]), full[7:9]) and frames.rendered == 15


def test_frames_outside_the_episode_and_a_wrong_robot_path_are_named(forecaster_cell, rendered):
    episode, _ = rendered
    frames = EpisodeFrames(forecaster_cell, episode)
    with pytest.raises(IndexError, match="frame 120 is outside the episode's 120 frames"):
        frames[[5, 120]]
    with pytest.raises(ValueError, match=r"robot_path must be \(120, 6\)"):
        EpisodeFrames(forecaster_cell, episode, robot_path=np.zeros((119, 6)))


@pytest.mark.parametrize("views", [1, 2])
def test_forecasts_from_lazily_rendered_frames_equal_those_from_the_whole_clip(
    forecaster_cell, rendered, default_forecaster, views
):
    """The default forecaster on the frames it samples, rendered on demand, forecasts exactly
    what it forecasts on every frame of the window; windows 1 s apart share half their
    frames, so two forecasts render 12 frames, not 120."""
    episode, full = rendered
    forecaster = default_forecaster(views)
    everything = learned_forecast_fn(forecaster_cell, full, forecaster)
    with EpisodeFrames(forecaster_cell, episode) as frames:
        lazy = learned_forecast_fn(forecaster_cell, frames, forecaster)
        for time in (2.5, 3.5, 3.9):
            mine, theirs = lazy(time), everything(time)
            for name in ("positions_px", "existence", "key_offsets", "positions_m"):
                assert np.array_equal(getattr(mine, name), getattr(theirs, name)), (time, name)
            if views == 1 and time == 3.5:
                assert frames.rendered == 12
        assert frames.rendered <= 3 * len(sampled_frames(forecaster))
    assert lazy.last_seconds > 0
