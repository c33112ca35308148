"""The overhead camera's frames of a shift, rendered when a forecaster first looks at them.

The video forecaster (:class:`~forehand.forecasting.predictor.Forecaster`) reads the last 2 s
of frames at every planning instant. A shift is simulated as it goes, so its frames can only be
rendered from what has happened: :class:`ShiftFrames` renders frame ``g`` of the shift (worker
clock, the warm-up included) from the person's hands at ``g`` and the arm where it was at ``g``
(recorded by the loop every step; at home during the warm-up), without the pick-to-light cue,
which the shifts do not have. Frames are indexed in the shift's clock and kept once rendered
(windows a second apart share half their sampled frames).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from forehand.hrc.cell.workcell import Workcell
from forehand.hrc.runtime.timing import TimeLedger
from forehand.hrc.scenario.episode_frames import LentScene
from forehand.hrc.scenario.forecast_sources import learned_forecast_fn
from forehand.hrc.sim.people import CueConfig, HandEpisode, shoulders
from forehand.hrc.sim.worker import Worker


class ShiftFrames:
    """``frames[g]`` / ``frames[[g, ...]]``: (H, W, 3) uint8 frames of the shift so far."""

    def __init__(
        self, workcell: Workcell, worker: Worker, arm_path: list[np.ndarray], warm: int,
        ledger: TimeLedger | None = None,
    ) -> None:  # fmt: skip
        self.workcell, self.worker, self.arm_path, self.warm = workcell, worker, arm_path, warm
        self.ledger = ledger if ledger is not None else TimeLedger()
        self._kept: dict[int, np.ndarray] = {}
        self._scene = None
        self.home = np.asarray(workcell.robot.home_joints, dtype=np.float64)

    def __len__(self) -> int:
        return len(self.worker.history)

    @property
    def shape(self) -> tuple[int, int, int, int]:
        return (len(self), self.workcell.camera.height, self.workcell.camera.width, 3)

    def _arm(self, frame: int) -> np.ndarray:
        step = frame - self.warm
        if step < 0 or not self.arm_path:
            return self.home
        return self.arm_path[min(step, len(self.arm_path) - 1)]

    def __getitem__(self, index) -> np.ndarray:
        wanted = np.atleast_1d(np.asarray(index))
        if not np.issubdtype(wanted.dtype, np.integer) or wanted.ndim != 1:
            raise IndexError(f"shift frames are indexed by ints, got {index!r}")
        if len(wanted) and (wanted.min() < 0 or wanted.max() >= len(self)):
            raise IndexError(f"frames {wanted.min()}..{wanted.max()} not simulated yet")
        missing = sorted(set(wanted.tolist()) - set(self._kept))
        if missing:
            self._kept.update(zip(missing, self._render(missing)))
        images = np.stack([self._kept[int(g)] for g in wanted])
        return images[0] if np.ndim(index) == 0 else images

    def _render(self, frames: list[int]) -> np.ndarray:
        from forehand.hrc.sim.export import render_frames
        from forehand.hrc.sim.scene import Appearance, SimScene

        positions = np.array([self.worker.history[g] for g in frames]).reshape(-1, 2, 3)
        present = np.isfinite(positions).all(axis=-1)
        positions = np.where(present[..., None], positions, 0.0)
        d = positions - shoulders(self.workcell)
        n = len(self.workcell.workpieces)
        hands = HandEpisode(positions, present, np.arctan2(d[..., 1], d[..., 0]), (),
                            np.zeros((len(frames), n), bool), self.worker.fps)  # fmt: skip
        arm = np.array([self._arm(g) for g in frames])
        if self._scene is None:
            self._scene = SimScene(self.workcell, Appearance(shadows=False))
        with self.ledger.part("render"):
            return render_frames(self.workcell, hands, arm, LentScene(self._scene),
                                 CueConfig(enabled=False))  # fmt: skip

    def close(self) -> None:
        if self._scene is not None:
            self._scene.close()
            self._scene = None


def video_forecast(workcell: Workcell, frames: ShiftFrames, forecaster, warmup: float):
    """``forecast_fn(t)`` for the loop (``t`` loop seconds): the forecaster on the shift's
    frames up to ``t``, its forecast stamped in loop time."""
    learned = learned_forecast_fn(workcell, frames, forecaster, fps=frames.worker.fps)

    def forecast(t: float):
        result = learned(t + warmup)
        if result is None:
            return None
        return dataclasses.replace(result, t0=float(t)) if math.isfinite(t) else result

    forecast.learned = learned
    return forecast
