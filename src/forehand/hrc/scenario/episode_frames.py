"""An episode's overhead frames, rendered when first looked at and kept by frame index.

Rendering is most of what the simulated loop costs (MuJoCo on Mesa llvmpipe, about 12 ms a
frame without shadows whatever the image size), and little of an episode is ever looked at:
the learned forecaster samples 8 frames of each 2 s window, the report shows a few key frames
and a short video. :class:`EpisodeFrames` renders just the frames asked for, each once, with
:func:`~forehand.hrc.sim.export.render_frames` on the episode cut down to them
(:func:`select_frames`) and the cue lights of the whole episode: a frame comes out exactly as
when the whole episode is rendered, whichever frames were rendered before it (a frame depends
only on that frame's arm, hands and lights).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Iterable

import numpy as np

from forehand.hrc.cell.workcell import Workcell
from forehand.hrc.runtime.timing import TimeLedger
from forehand.hrc.sim.people import CueConfig, HandEpisode, cue_schedule


def select_frames(episode: HandEpisode, frames: Iterable[int]) -> HandEpisode:
    """The episode restricted to ``frames`` (for rendering just those; contacts outside them
    are dropped, so give the cue lights of the whole episode with them)."""
    frames = np.asarray(list(frames) if not isinstance(frames, np.ndarray) else frames, dtype=int)
    where = {int(f): i for i, f in enumerate(frames)}
    return dataclasses.replace(
        episode,
        positions=episode.positions[frames],
        present=episode.present[frames],
        yaw=episode.yaw[frames],
        occupancy=episode.occupancy[frames],
        contacts=tuple(
            dataclasses.replace(c, frame=where[c.frame])
            for c in episode.contacts
            if c.frame in where
        ),
        hand_occupancy=None if episode.hand_occupancy is None else episode.hand_occupancy[frames],
    )


class LentScene:
    """A scene lent to ``render_frames`` (which closes the scene it is given) that stays open:
    one scene, one GL context, for every batch of frames."""

    def __init__(self, scene) -> None:
        self._scene = scene

    def set_robot(self, q) -> None:
        self._scene.set_robot(q)

    def set_hands(self, left, right) -> None:
        self._scene.set_hands(left, right)

    def set_cue(self, lit) -> None:
        self._scene.set_cue(lit)

    def render(self, camera: str = "overhead") -> np.ndarray:
        return self._scene.render(camera)


class EpisodeFrames:
    """(T, H, W, 3) uint8 overhead frames of ``episode`` at ``workcell``'s camera size, rendered
    on demand: ``frames[i]``, ``frames[[i, j, ...]]`` and ``frames[a:b]`` render what is not
    kept yet and keep it; :meth:`render` renders without keeping (a video's frames).

    ``robot_path`` (T, 6): the arm per frame (default: at home throughout). ``appearance``:
    the scene's look (default ``Appearance(shadows=False)``, as the training export renders:
    the forecaster sees what it was trained on). ``cue``: the pick-to-light cue (default on).
    ``ledger``: rendering time is counted there as ``render``. Close it (or use ``with``) to
    free the GL context.
    """

    def __init__(
        self,
        workcell: Workcell,
        episode: HandEpisode,
        robot_path: np.ndarray | None = None,
        appearance=None,
        cue: CueConfig | None = None,
        ledger: TimeLedger | None = None,
    ) -> None:
        if robot_path is None:
            home = np.asarray(workcell.robot.home_joints, dtype=np.float64)
            robot_path = np.repeat(home[None], episode.num_frames, axis=0)
        robot_path = np.asarray(robot_path, dtype=np.float64)
        if robot_path.shape != (episode.num_frames, 6):
            raise ValueError(
                f"robot_path must be ({episode.num_frames}, 6), one pose per frame, got "
                f"{robot_path.shape}"
            )
        self.workcell, self.episode, self.robot_path = workcell, episode, robot_path
        self.appearance, self.cue = appearance, cue or CueConfig()
        self.lights = cue_schedule(episode, self.cue)  # the whole episode's, as render_frames
        self.ledger = ledger if ledger is not None else TimeLedger()
        self.rendered = 0  # frames rendered so far (kept or not)
        self._kept: dict[int, np.ndarray] = {}
        self._scene = None

    def __len__(self) -> int:
        return self.episode.num_frames

    @property
    def shape(self) -> tuple[int, int, int, int]:
        camera = self.workcell.camera
        return (len(self), camera.height, camera.width, 3)

    def __getitem__(self, index) -> np.ndarray:
        if isinstance(index, slice):
            wanted = np.arange(len(self))[index]
        else:
            wanted = np.asarray(index)
            if wanted.ndim > 1 or not np.issubdtype(wanted.dtype, np.integer):
                raise IndexError(f"frames are indexed by an int, ints or a slice, got {index!r}")
        self._check(np.atleast_1d(wanted))
        flat = np.atleast_1d(wanted) % max(len(self), 1)  # negative indices count from the end
        missing = sorted(set(flat.tolist()) - set(self._kept))
        if missing:
            self._kept.update(zip(missing, self.render(missing)))
        if not len(flat):
            return np.empty((0, *self.shape[1:]), dtype=np.uint8)
        images = np.stack([self._kept[int(f)] for f in flat])
        return images[0] if wanted.ndim == 0 else images

    def render(self, frames: Iterable[int]) -> np.ndarray:
        """(len(frames), H, W, 3) the given frames, rendered now (none kept)."""
        from forehand.hrc.sim.export import render_frames

        frames = np.asarray(list(frames), dtype=int)
        self._check(frames)
        frames = frames % max(len(self), 1)
        if not len(frames):
            return np.empty((0, *self.shape[1:]), dtype=np.uint8)
        with self.ledger.part("render"):
            images = render_frames(
                self.workcell, select_frames(self.episode, frames), self.robot_path[frames],
                LentScene(self._open()), self.cue, lights=self.lights[frames],
            )  # fmt: skip
        self.rendered += len(frames)
        return images

    def _check(self, frames: np.ndarray) -> None:
        bad = frames[(frames < -len(self)) | (frames >= len(self))]
        if len(bad):
            raise IndexError(f"frame {int(bad[0])} is outside the episode's {len(self)} frames")

    def _open(self):
        if self._scene is None:
            from forehand.hrc.sim.scene import Appearance, SimScene

            look = self.appearance if self.appearance is not None else Appearance(shadows=False)
            self._scene = SimScene(self.workcell, look)
        return self._scene

    def close(self) -> None:
        """Free the scene's GL context (frames kept stay; more can be rendered after)."""
        if self._scene is not None:
            self._scene.close()
            self._scene = None

    def __enter__(self) -> EpisodeFrames:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def with_image_size(workcell: Workcell, size: tuple[int, int]) -> Workcell:
    """``workcell`` with its camera's image resized to ``size`` (width, height), same pose and
    field of view: the forecaster's frames, or a video's."""
    camera = dataclasses.replace(workcell.camera, width=int(size[0]), height=int(size[1]))
    return dataclasses.replace(workcell, camera=camera)
