"""Replay a recorded episode (the paper's pre-recorded hand movements) as a rendered video.

The pick-to-light cue is on by default, as in the export: it derives from the saved episode's
contacts alone (:func:`~forehand.hrc.sim.people.cue_schedule`), so a replay of an exported
episode with the export's ``CueConfig`` shows the lights its clips showed.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np

from forehand.hrc.cell.workcell import Workcell
from forehand.hrc.sim.episode import load_episode
from forehand.hrc.sim.people import CueConfig


def replay_episode(
    episode_path: str | Path,
    out: str | Path,
    workcell: Workcell | None = None,
    size: tuple[int, int] | None = None,
    overwrite: bool = False,
    cue: CueConfig | None = None,
) -> Path:
    """Render a saved episode with the overhead camera (robot at home) into an mp4.

    Frames are rendered in the episode's own simulation time, one per recorded frame, so the
    video plays at the episode's frame rate whatever the rendering speed. ``cue``: the
    pick-to-light cue (default ``CueConfig()``, on; ``CueConfig(enabled=False)``: none).
    """
    from forehand.forecasting.video import write_clip
    from forehand.hrc.sim.export import render_frames
    from forehand.hrc.sim.scene import SimScene

    out = Path(out)
    if out.exists() and not overwrite:
        raise FileExistsError(f"{out} already exists; pass overwrite=True to replace it")
    episode = load_episode(episode_path)
    workcell = workcell or Workcell()
    if size is not None:
        camera = dataclasses.replace(workcell.camera, width=size[0], height=size[1])
        workcell = dataclasses.replace(workcell, camera=camera)
    if episode.num_workpieces != len(workcell.workpieces):
        raise ValueError(
            f"{episode_path}: episode has {episode.num_workpieces} workpieces, the workcell "
            f"{len(workcell.workpieces)}"
        )
    robot = np.repeat(np.asarray(workcell.robot.home_joints)[None], episode.num_frames, axis=0)
    with SimScene(workcell) as scene:
        frames = render_frames(workcell, episode, robot, scene, cue or CueConfig())
    return write_clip(out, frames, fps=episode.fps)
