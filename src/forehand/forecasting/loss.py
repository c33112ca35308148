"""The paper's multi-task loss (Eq. 3-6): masked Smooth L1 regression plus existence BCE.

``total = alpha * RLoss + beta * CLoss`` where, over a batch,

- ``RLoss = sum(SmoothL1_beta(pred * mask, target)) / sum(mask)``: missing targets are 0 with
  mask 0, so masked entries cost nothing;
- ``CLoss = sum(BCEWithLogits(existence_logits, mask)) / sum(mask)``: the existence branch
  learns the mask itself, for all 21 entries.

The defaults are the public code's: ``smooth_l1_beta = 5.0`` (the paper's Eq. 3 writes the
beta = 1 form), ``alpha = beta = 1.0``. Both terms divide by the number of valid targets, as the
public code does, so a batch's loss does not depend on how many of its hands are missing.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch
import torch.nn.functional as F


@dataclass(frozen=True)
class LossConfig:
    """Weights of the two terms and the Smooth L1 transition point (in target units, pixels)."""

    alpha: float = 1.0
    beta: float = 1.0
    smooth_l1_beta: float = 5.0

    def __post_init__(self) -> None:
        for name in ("alpha", "beta"):
            if getattr(self, name) < 0:
                raise ValueError(f"loss.{name} must be non-negative, got {getattr(self, name)}")
        if self.smooth_l1_beta <= 0:
            raise ValueError(f"loss.smooth_l1_beta must be positive, got {self.smooth_l1_beta}")


@dataclass(frozen=True)
class LossTerms:
    total: torch.Tensor
    regression: torch.Tensor
    existence: torch.Tensor


def multitask_loss(
    regression: torch.Tensor,
    existence_logits: torch.Tensor,
    target: torch.Tensor,
    mask: torch.Tensor,
    config: LossConfig | None = None,
) -> LossTerms:
    """Loss of a batch: all tensors (B, 21); ``mask`` is 1 where the target exists."""
    config = config or LossConfig()
    if not (regression.shape == existence_logits.shape == target.shape == mask.shape):
        raise ValueError(
            "loss inputs must share one shape, got regression "
            f"{tuple(regression.shape)}, existence {tuple(existence_logits.shape)}, "
            f"target {tuple(target.shape)}, mask {tuple(mask.shape)}"
        )
    regression, existence_logits = regression.float(), existence_logits.float()
    target, mask = target.float(), mask.float()
    valid = mask.sum().clamp_min(1.0)  # an all-missing batch still gives a finite loss
    rloss = (
        F.smooth_l1_loss(regression * mask, target, reduction="sum", beta=config.smooth_l1_beta)
        / valid
    )
    closs = F.binary_cross_entropy_with_logits(existence_logits, mask, reduction="sum") / valid
    return LossTerms(config.alpha * rloss + config.beta * closs, rloss, closs)
