"""``Forecaster``: frames in, :class:`HandForecast` out — the object the robot loop calls.

It holds a trained model and the test-time input pipeline of its run (the same
:class:`TransformConfig` the model was validated with), samples ``num_frames`` frames per
temporal view from whatever frames it is given (the last 2 s; 60 at 30 fps), maps each view's
prediction back to the pixels of the given frames and averages the views.
"""

from __future__ import annotations

import tomllib
from collections.abc import Sequence
from dataclasses import replace
from pathlib import Path

import numpy as np
import torch

from forehand.settings import from_mapping

from .fhp_format import NUM_TARGETS
from .forecast import HandForecast
from .inference import resolve_device, source_outputs
from .model import HandForecaster
from .sampling import EvenViewSampler
from .train_config import TrainConfig
from .transforms import TransformConfig, test_transforms


class Forecaster:
    """A trained hand forecaster with its input pipeline."""

    def __init__(
        self,
        model: HandForecaster,
        transform: TransformConfig,
        num_frames: int = 8,
        num_views: int = 1,
        device: str | torch.device = "cpu",
        amp: str = "off",
    ) -> None:
        self.device = torch.device(device)
        self.model = model.to(self.device).eval()
        self.transform_config = transform
        self.transforms = test_transforms(transform)
        self.num_frames = int(num_frames)
        self.num_views = int(num_views)
        self.amp = amp

    @classmethod
    def from_checkpoint(
        cls,
        path: str | Path,
        num_views: int = 1,
        crops: int | None = None,
        device: str = "auto",
    ) -> Forecaster:
        """Load ``best.pt`` or ``last.pt`` of a run: the weights and the run's own settings."""
        from .train import build_model, load_checkpoint

        state = load_checkpoint(path)
        config = from_mapping(TrainConfig, tomllib.loads(state["config"]))
        model = build_model(replace(config, model=replace(config.model, pretrained=None)))
        try:
            model.load_state_dict(state["model"])
        except (KeyError, RuntimeError) as error:
            raise ValueError(
                f"{path}: the weights do not match the model its config describes "
                f"(preset {config.model.preset!r}): {error}"
            ) from None
        transform = (
            config.transform if crops is None else replace(config.transform, test_crops=crops)
        )
        return cls(
            model,
            transform,
            config.data.num_frames,
            num_views,
            resolve_device(device),
            config.run.amp,
        )

    @torch.inference_mode()
    def predict_outputs(
        self, frames: np.ndarray | Sequence[np.ndarray]
    ) -> tuple[np.ndarray, np.ndarray]:
        """(regression (21,) in the frames' pixels, existence probabilities (21,)), view-averaged."""
        frames = _as_clip(frames)
        sampler = EvenViewSampler(
            num_frames=self.num_frames, num_views=self.num_views, clip_frames=len(frames)
        )
        empty = np.zeros(NUM_TARGETS, dtype=np.float32)
        items = []
        for view in range(self.num_views):
            clip = frames[sampler(view, None)]
            for transform in self.transforms:
                items.append(transform({"video": clip, "target": empty, "mask": empty}))
        video = torch.stack([item["video"] for item in items])  # views x crops
        affine = torch.stack([torch.as_tensor(item["affine"]) for item in items])
        flipped = torch.tensor([bool(item["flipped"]) for item in items])
        regression, probability = source_outputs(
            self.model, video, affine, flipped, self.device, self.amp
        )
        return regression.double().mean(0).numpy(), probability.double().mean(0).numpy()

    def predict(self, frames: np.ndarray | Sequence[np.ndarray], t0: float) -> HandForecast:
        """Forecast both hands at the five key times after ``t0``, the last frame's time."""
        frames = _as_clip(frames)
        regression, probability = self.predict_outputs(frames)
        return HandForecast.from_outputs(regression, probability, t0, frames.shape[1:3])


def _as_clip(frames: np.ndarray | Sequence[np.ndarray]) -> np.ndarray:
    clip = np.asarray(frames)
    if clip.ndim != 4 or clip.shape[-1] != 3:
        raise ValueError(f"frames must be (T, H, W, 3) RGB, got shape {clip.shape}")
    if clip.dtype != np.uint8:
        raise ValueError(f"frames must be uint8 RGB, got {clip.dtype}")
    return clip
