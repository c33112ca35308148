"""The hand forecaster: a UniFormer whose head gives 21 regressions and 21 existence logits.

The 21 regression values are, per key time p3, p2, p1, p, c, ``x_left, y_left, x_right,
y_right`` (keyframe-major) and then the contact delay; the 21 logits say whether each value
exists. The regression is ``offset + scale * raw``: with the defaults (0 and 1) it is the
public code's raw pixel regression; ``set_target_normalisation`` lets a model trained from
scratch start at the data mean. The model's state-dict keys are the public UniFormer's plus
the two buffers ``offset`` and ``scale``.
"""

from __future__ import annotations

from dataclasses import fields, replace
from typing import Any

import torch
import torch.nn as nn

from .uniformer import PRESETS, UniFormer, UniFormerConfig

NUM_REGRESSION = 21
NUM_OUTPUTS = 2 * NUM_REGRESSION


class HandForecaster(UniFormer):
    """Clip (B, 3, T, H, W) -> {"regression": (B, 21), "existence_logits": (B, 21)}."""

    def __init__(self, config: UniFormerConfig) -> None:
        if config.num_outputs != NUM_OUTPUTS:
            raise ValueError(
                f"num_outputs must be {NUM_OUTPUTS} for a HandForecaster ({NUM_REGRESSION} "
                f"regressions + {NUM_REGRESSION} existence logits), got {config.num_outputs}"
            )
        super().__init__(config)
        self.register_buffer("offset", torch.zeros(NUM_REGRESSION))
        self.register_buffer("scale", torch.ones(NUM_REGRESSION))

    def forward(self, video: torch.Tensor) -> dict[str, torch.Tensor]:
        out = super().forward(video)  # (B, 42)
        raw, logits = out.split(NUM_REGRESSION, dim=1)  # (B, 21) each
        return {"regression": self.offset + self.scale * raw, "existence_logits": logits}

    @torch.no_grad()
    def set_target_normalisation(self, mean: Any, std: Any) -> None:
        """Regress ``mean + std * raw``; mean and std are 21 numbers (or one, broadcast)."""
        mean = torch.as_tensor(mean, dtype=torch.float32).broadcast_to(NUM_REGRESSION)
        std = torch.as_tensor(std, dtype=torch.float32).broadcast_to(NUM_REGRESSION)
        if not torch.isfinite(mean).all():
            raise ValueError(f"mean must be finite, got {mean.tolist()}")
        if not (torch.isfinite(std).all() and (std > 0).all()):
            raise ValueError(f"std must be positive and finite, got {std.tolist()}")
        self.offset.copy_(mean)
        self.scale.copy_(std)


def make_model(preset: str | UniFormerConfig, **overrides: Any) -> HandForecaster:
    """A HandForecaster from a preset name (XXS, XS, S, B) or a config, with field overrides."""
    if isinstance(preset, UniFormerConfig):
        config = preset
    elif preset in PRESETS:
        config = PRESETS[preset]
    else:
        raise ValueError(f"unknown preset {preset!r}; known presets: {', '.join(PRESETS)}")
    known = {f.name for f in fields(UniFormerConfig)}
    unknown = sorted(set(overrides) - known)
    if unknown:
        raise ValueError(
            f"unknown UniFormerConfig field(s) {unknown}; fields: {', '.join(sorted(known))}"
        )
    return HandForecaster(replace(config, **overrides))


def count_parameters(model: nn.Module) -> int:
    """Number of parameters (trainable or not; buffers excluded)."""
    return sum(p.numel() for p in model.parameters())
