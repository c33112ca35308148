"""The learned forecaster in the loop: rendered camera frames -> ``Forecaster`` -> HandForecast.

The executor asks ``forecast_fn(time)`` at every planning instant. Here that renders the
overhead camera in simulation time (every frame of the episode, once, robot included when a
joint path is given), hands the forecaster the last 2 s of frames ending at ``time`` and fills
the forecast's table-plane positions from its pixels through the calibrated camera.

The frames show the pick-to-light cue by default (:func:`~forehand.hrc.sim.people.cue_schedule`):
the forecaster was trained on frames with it, and it is what makes the reaches it forecasts
visible in advance.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable

import numpy as np

from forehand.forecasting.fhp_format import CLIP_FRAMES
from forehand.forecasting.forecast import HandForecast

from forehand.hrc.sim.people import CueConfig, HandEpisode
from forehand.hrc.cell.workcell import Workcell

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


def learned_forecast_fn(
    workcell: Workcell,
    frames: np.ndarray,
    forecaster,
    fps: float = 30.0,
    palm_height: float = PALM_HEIGHT,
) -> Callable[[float], HandForecast | None]:
    """``forecast_fn`` for the executor from pre-rendered ``frames`` and a ``Forecaster``.

    Before 2 s of frames exist there is nothing to forecast from (None: the planners fall back
    to what they see now). Pixels the camera cannot back-project stay NaN in ``positions_m``.
    """
    camera = workcell.make_camera()
    if frames.shape[1:3] != camera.size:
        raise ValueError(
            f"frames are {frames.shape[2]}x{frames.shape[1]}, the workcell camera "
            f"{camera.size[1]}x{camera.size[0]}: render with the forecaster's camera"
        )

    def forecast(time: float) -> HandForecast | None:
        last = int(math.floor(time * fps + 1e-9))
        if last + 1 < CLIP_FRAMES or last >= len(frames):
            return None
        clip = frames[last + 1 - CLIP_FRAMES : last + 1]
        result = forecaster.predict(clip, t0=time)
        points = camera.pixel_to_plane(result.positions_px, palm_height)[..., :2]  # (2, 5, 2)
        return dataclasses.replace(result, positions_m=points)

    return forecast
