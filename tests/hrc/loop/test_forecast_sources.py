"""The learned forecaster fed by rendered frames in simulation time."""

import dataclasses

import numpy as np
import pytest

from forehand.hrc.loop.forecast_sources import learned_forecast_fn, render_episode
from forehand.hrc.sim.people import generate_episode
from forehand.hrc.cell.workcell import Workcell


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
