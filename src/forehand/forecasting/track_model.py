"""The track forecaster's network: hand tracks and work context in, futures of the hands and of
the workpieces out.

Inputs (features are made by the application, :mod:`forehand.hrc.tracks.features`; the network
only knows their sizes):

- ``history`` (B, N, F_h): the last N steps (10 Hz) of both hands as the hand source reports
  them (position, velocity, visibility, age) and the robot's tool;
- ``context`` (B, F_c): the work now (handedness, the places of the bins, the person's
  progress through their unit);
- ``workpieces`` (B, W, F_w) with ``mask`` (B, W): one row per workpiece (position, state on the
  job board, distances to hands and tool); W varies from cell to cell, so the workpieces are
  encoded one by one (shared weights) and pooled.

Outputs (:class:`TrackOutputs`):

- ``modes`` futures (M) of both hands at the ``GRID`` times after the observation, as table-plane
  offsets from the hand's anchor (its last seen position), with a Laplace scale per point and
  a probability per mode: a reach that may go to the bin or to the workpiece is two modes, not
  their average;
- the existence (in view) of each hand at the grid times;
- the contact delay (s, the next arrival of a hand at a place after the pre-contact key frame);
- per workpiece, the probability it is occupied (serving it would stop the arm) in each 0.25 s
  bin out to 8 s.

Small on purpose (about 0.3 M parameters at the defaults, <= 1 M by the issue): a GRU over the
history, MLPs elsewhere; it trains on two CPU cores in minutes.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, fields

import torch
import torch.nn as nn
import torch.nn.functional as F

from .fhp_format import FPS, KEYFRAME_OFFSETS_FRAMES

# Forecast times (s after the observation): the four FHP pre-contact key frames, then every
# 0.5 s to 8 s (the planner's horizon).
KEY_SECONDS = tuple((k + 1) / FPS for k in KEYFRAME_OFFSETS_FRAMES)
GRID = KEY_SECONDS + tuple(2.0 + 0.5 * i for i in range(13))
OCCUPANCY_BIN = 0.25  # s
OCCUPANCY_BINS = 32  # 8 s
HISTORY_RATE = 10.0  # Hz
MAX_CONTACT = 8.0  # s


@dataclass(frozen=True)
class TrackModelConfig:
    """The network's sizes. ``history_seconds`` (2-30) sets N = 10 Hz x seconds; the feature
    sizes are the application's (stored in the checkpoint, checked on load)."""

    history_seconds: float = 4.0
    history_features: int = 18
    context_features: int = 26
    workpiece_features: int = 13
    width: int = 96
    modes: int = 3
    dropout: float = 0.05

    def __post_init__(self) -> None:
        if not 2.0 <= float(self.history_seconds) <= 30.0:
            raise ValueError(
                f"model.history_seconds must be within 2-30 s, got {self.history_seconds}"
            )
        for f in fields(self):
            value = getattr(self, f.name)
            if f.type in ("int", int) and (isinstance(value, bool) or not isinstance(value, int)
                                           or value < 1):  # fmt: skip
                raise ValueError(f"model.{f.name} must be a positive integer, got {value!r}")
        if not 0.0 <= float(self.dropout) < 1.0:
            raise ValueError(f"model.dropout must be in [0, 1), got {self.dropout}")

    @property
    def history_steps(self) -> int:
        return int(round(self.history_seconds * HISTORY_RATE))

    def to_dict(self) -> dict:
        return asdict(self)


@dataclass
class TrackOutputs:
    """Raw outputs (tensors). ``offsets`` (B, M, 2, G, 2) m; ``log_scale`` (B, M, 2, G);
    ``mode_logits`` (B, M); ``exist_logits`` (B, 2, G); ``log_contact`` (B,) log s;
    ``occupancy_logits`` (B, W, OCCUPANCY_BINS)."""

    offsets: torch.Tensor
    log_scale: torch.Tensor
    mode_logits: torch.Tensor
    exist_logits: torch.Tensor
    log_contact: torch.Tensor
    occupancy_logits: torch.Tensor


def _mlp(inputs: int, width: int, outputs: int, dropout: float) -> nn.Sequential:
    return nn.Sequential(
        nn.Linear(inputs, width), nn.GELU(), nn.Dropout(dropout), nn.Linear(width, outputs)
    )


class TrackForecasterNet(nn.Module):
    """The network of the module docstring."""

    def __init__(self, config: TrackModelConfig) -> None:
        super().__init__()
        self.config = config
        d, m, g = config.width, config.modes, len(GRID)
        self.history_in = nn.Linear(config.history_features, d)
        self.gru = nn.GRU(d, d, batch_first=True)
        self.context_in = _mlp(config.context_features, d, d, config.dropout)
        self.workpiece_in = _mlp(config.workpiece_features, d, d, config.dropout)
        self.fuse = _mlp(4 * d, 2 * d, d, config.dropout)
        self.trajectory = nn.Linear(d, m * 2 * g * 3)  # offsets (2) and log-scale (1)
        self.mode = nn.Linear(d, m)
        self.exist = nn.Linear(d, 2 * g)
        self.contact = nn.Linear(d, 1)
        self.occupancy = _mlp(2 * d, d, OCCUPANCY_BINS, config.dropout)
        # Start near "the hand stays" and "nothing is busy": the first steps learn the motion.
        nn.init.zeros_(self.trajectory.weight)
        nn.init.zeros_(self.trajectory.bias)
        nn.init.constant_(self.contact.bias, math.log(2.5))

    def forward(
        self,
        history: torch.Tensor,
        context: torch.Tensor,
        workpieces: torch.Tensor,
        mask: torch.Tensor,
    ) -> TrackOutputs:
        b = history.shape[0]
        m, g = self.config.modes, len(GRID)
        _, last = self.gru(F.gelu(self.history_in(history)))
        h = last[-1]  # (B, d)
        c = self.context_in(context)
        w = self.workpiece_in(workpieces)  # (B, W, d)
        keep = mask.unsqueeze(-1).to(w.dtype)
        count = keep.sum(dim=1).clamp(min=1.0)
        mean = (w * keep).sum(dim=1) / count
        if w.shape[1]:
            peak = w.masked_fill(keep == 0, -1e4).amax(dim=1)
            peak = torch.where(keep.sum(dim=1) > 0, peak, torch.zeros_like(peak))
        else:  # no workpieces (motion without a cell, e.g. handwriting)
            peak = torch.zeros_like(mean)
        z = self.fuse(torch.cat([h, c, mean, peak], dim=-1))
        trajectory = self.trajectory(z).view(b, m, 2, g, 3)
        per_piece = torch.cat([z.unsqueeze(1).expand_as(w), w], dim=-1)
        return TrackOutputs(
            offsets=trajectory[..., :2],
            log_scale=trajectory[..., 2].clamp(-7.0, 2.0) - 3.0,  # about 5 cm at the start
            mode_logits=self.mode(z),
            exist_logits=self.exist(z).view(b, 2, g),
            log_contact=self.contact(z).squeeze(-1),
            occupancy_logits=self.occupancy(per_piece),
        )


def parameter_count(model: nn.Module) -> int:
    return sum(p.numel() for p in model.parameters())


def track_loss(
    out: TrackOutputs, batch: dict[str, torch.Tensor], occupancy_weight: float = 1.0
) -> tuple[torch.Tensor, dict[str, float]]:
    """The multi-task loss: winner-takes-all Laplace NLL of the future offsets (the mode
    closest to the truth learns the track, the mode logits learn which one it was), existence
    and occupancy cross-entropies, and the L1 of the log contact delay.

    ``batch``: ``target`` (B, 2, G, 2) offsets, ``target_valid`` (B, 2, G), ``present``
    (B, 2, G) 0/1, ``contact`` (B,) s, ``occupied`` (B, W, BINS) 0/1, ``mask`` (B, W)."""
    target, valid = batch["target"], batch["target_valid"].to(out.offsets.dtype)
    error = (out.offsets - target.unsqueeze(1)).abs()  # (B, M, 2, G, 2)
    distance = (error.sum(-1) * valid.unsqueeze(1)).sum(dim=(2, 3))  # (B, M)
    winner = distance.argmin(dim=1)
    pick = winner.view(-1, 1, 1, 1).expand(-1, 1, *out.log_scale.shape[2:])
    scale = out.log_scale.gather(1, pick).squeeze(1)  # (B, 2, G)
    best = error.gather(1, pick.unsqueeze(-1).expand(-1, 1, *error.shape[2:])).squeeze(1)
    nll = (best / scale.exp().unsqueeze(-1) + scale.unsqueeze(-1)).sum(-1)  # Laplace, per point
    points = valid.sum().clamp(min=1.0)
    trajectory = (nll * valid).sum() / points
    mode = F.cross_entropy(out.mode_logits, winner)
    exist = F.binary_cross_entropy_with_logits(out.exist_logits, batch["present"])
    contact = (out.log_contact - batch["contact"].clamp(min=0.05).log()).abs().mean()
    pieces = batch["mask"].unsqueeze(-1).expand_as(out.occupancy_logits).to(out.offsets.dtype)
    occupancy = F.binary_cross_entropy_with_logits(
        out.occupancy_logits, batch["occupied"], weight=pieces, reduction="sum"
    ) / pieces.sum().clamp(min=1.0)
    total = trajectory + mode + 0.5 * exist + 0.5 * contact + occupancy_weight * occupancy
    parts = {"trajectory": trajectory, "mode": mode, "exist": exist, "contact": contact,
             "occupancy": occupancy}  # fmt: skip
    return total, {k: float(v.detach()) for k, v in parts.items()}
