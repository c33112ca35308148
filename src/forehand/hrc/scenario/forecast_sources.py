"""The learned forecaster in the loop: camera frames -> ``Forecaster`` -> HandForecast.

The executor asks ``forecast_fn(time)`` at every planning instant. Here that hands the
forecaster the last 2 s of overhead frames ending at ``time`` and fills the forecast's
table-plane positions from its pixels through the calibrated camera. The frames are an
:class:`~forehand.hrc.scenario.episode_frames.EpisodeFrames` (rendered in simulation time, robot
included when a joint path is given) or an array of every frame (:func:`render_episode`).

Only the frames the forecaster samples from the window are taken from the frames
(:func:`sampled_frames`: 8 of 60 at a stride of 7.5 for the default forecaster); the others
of the clip it is given are blank, which it never looks at, so the forecast is the one from
the whole clip, and an ``EpisodeFrames`` renders about a tenth of the episode (windows a
second apart share half their sampled frames).

The frames show the pick-to-light cue by default (:func:`~forehand.hrc.sim.people.cue_schedule`):
the forecaster was trained on frames with it, and it is what makes the reaches it forecasts
visible in advance.
"""

from __future__ import annotations

import dataclasses
import math
import time as _time

import numpy as np

from forehand.forecasting.fhp_format import CLIP_FRAMES
from forehand.forecasting.forecast import HandForecast
from forehand.forecasting.sampling import EvenViewSampler
from forehand.hrc.cell.workcell import Workcell
from forehand.hrc.sim.people import CueConfig, HandEpisode

PALM_HEIGHT = 0.03  # metres above the table top at which forecast pixels are back-projected


def render_episode(
    workcell: Workcell,
    episode: HandEpisode,
    robot_path: np.ndarray | None = None,
    cue: CueConfig | None = None,
) -> np.ndarray:
    """(T, H, W, 3) overhead frames of the episode at the workcell camera's size.

    ``cue``: the pick-to-light cue (default ``CueConfig()``, on, as in the training export).
    Rendered as the training export renders (default colours, no shadows): the forecaster sees
    what it was trained on, and a frame takes a third of the time.
    """
    from forehand.hrc.sim.export import render_frames
    from forehand.hrc.sim.scene import Appearance, SimScene

    if robot_path is None:
        home = np.asarray(workcell.robot.home_joints, dtype=np.float64)
        robot_path = np.repeat(home[None], episode.num_frames, axis=0)
    scene = SimScene(workcell, Appearance(shadows=False))
    return render_frames(workcell, episode, robot_path, scene, cue or CueConfig())


def sampled_frames(forecaster, clip_frames: int = CLIP_FRAMES) -> np.ndarray:
    """Increasing indices into a ``clip_frames`` clip of the frames ``forecaster.predict``
    looks at: the union of its test-time views (:class:`EvenViewSampler` with its
    ``num_frames`` and ``num_views``, as :meth:`Forecaster.predict_outputs` samples); every
    frame for a forecaster that does not say how many frames and views it samples."""
    num_frames = getattr(forecaster, "num_frames", None)
    num_views = getattr(forecaster, "num_views", None)
    if num_frames is None or num_views is None:
        return np.arange(clip_frames)
    sampler = EvenViewSampler(num_frames=num_frames, num_views=num_views, clip_frames=clip_frames)
    return np.unique(np.concatenate([sampler(view) for view in range(num_views)]))


class LearnedForecast:
    """``forecast_fn`` for the executor from ``frames`` (an array or an ``EpisodeFrames``) and
    a ``Forecaster``; see :func:`learned_forecast_fn`.

    ``last_seconds``: wall seconds of the last forecast without fetching (rendering) its
    frames, which in a real cell the camera delivers: what the loop step costs.
    """

    def __init__(self, workcell: Workcell, frames, forecaster, fps: float = 30.0,
                 palm_height: float = PALM_HEIGHT) -> None:  # fmt: skip
        self.camera = workcell.make_camera()
        if tuple(frames.shape[1:3]) != self.camera.size:
            raise ValueError(
                f"frames are {frames.shape[2]}x{frames.shape[1]}, the workcell camera "
                f"{self.camera.size[1]}x{self.camera.size[0]}: render with the forecaster's camera"
            )
        self.frames, self.forecaster = frames, forecaster
        self.fps, self.palm_height = float(fps), float(palm_height)
        self.sampled = sampled_frames(forecaster)
        self.last_seconds = 0.0

    def __call__(self, time: float) -> HandForecast | None:
        last = int(math.floor(time * self.fps + 1e-9))
        if last + 1 < CLIP_FRAMES or last >= len(self.frames):
            return None
        first = last + 1 - CLIP_FRAMES
        seen = self.frames[first + self.sampled]  # (n, H, W, 3), rendered now if need be
        tic = _time.perf_counter()
        clip = np.zeros((CLIP_FRAMES, *seen.shape[1:]), dtype=np.uint8)
        clip[self.sampled] = seen  # the frames it samples; the rest it never looks at
        result = self.forecaster.predict(clip, t0=time)
        points = self.camera.pixel_to_plane(result.positions_px, self.palm_height)[..., :2]
        forecast = dataclasses.replace(result, positions_m=points)  # (2, 5, 2)
        self.last_seconds = _time.perf_counter() - tic
        return forecast


def learned_forecast_fn(
    workcell: Workcell,
    frames,
    forecaster,
    fps: float = 30.0,
    palm_height: float = PALM_HEIGHT,
) -> LearnedForecast:
    """``forecast_fn`` for the executor from ``frames`` (a (T, H, W, 3) array or an
    :class:`~forehand.hrc.scenario.episode_frames.EpisodeFrames`) and a ``Forecaster``.

    Before 2 s of frames exist there is nothing to forecast from (None: the planners fall back
    to what they see now). Pixels the camera cannot back-project stay NaN in ``positions_m``.
    """
    return LearnedForecast(workcell, frames, forecaster, fps, palm_height)
