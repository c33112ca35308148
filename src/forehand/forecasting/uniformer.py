"""The video UniFormer (Li et al., ICLR 2022): a 4-stage conv + attention network for clips.

Stages 1-2 are local blocks (depthwise 5x5x5 convolution as token affinity), stages 3-4 are
global blocks (joint space-time self-attention over all T*H*W tokens). Every block starts with a
dynamic position embedding (depthwise 3x3x3 convolution), so there is no absolute position
embedding and any clip size works. Module attribute names follow the public video UniFormer,
so state-dict keys match its checkpoints one to one (``patch_embed1.proj.weight``,
``blocks3.0.attn.qkv.weight``, ``norm.weight``, ``head.weight``, ...).

Shapes: B batch, C channels, T time, H height, W width, N = T*H*W tokens.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch
import torch.nn as nn
import torch.nn.functional as F
from torch.utils.checkpoint import checkpoint

MIN_SIZE = 32  # overall spatial stride: a smaller frame leaves no stage-4 token
POOLS = {"mean": 1, "moments": 4}  # pooled features per stage-4 channel


@dataclass(frozen=True)
class UniFormerConfig:
    """Widths and depths of the four stages, plus the head.

    ``head_dim`` sets the attention heads per global stage, ``max(1, dim // head_dim)``;
    ``drop_path_rate`` is the stochastic depth of the last block (rising linearly from 0);
    ``dropout`` is applied to the pooled features before the head; ``grad_checkpointing``
    recomputes the global blocks in the backward pass to save memory when training.

    ``pool`` is how stage-4 tokens become the head's input. ``"mean"`` is the published
    UniFormer (global mean over T*H*W). ``"moments"`` also appends the first moments of every
    channel over the token grid, ``mean(f * x)``, ``mean(f * y)``, ``mean(f * t)`` with
    coordinates in [-1, 1]: a mean pool must infer *where* a hand is from border effects of the
    zero-padded convolutions, which a large pretrained network learns but a small one trained
    from scratch in minutes does not. The small CPU presets use it; S and B keep the mean.
    """

    dims: tuple[int, int, int, int]
    depths: tuple[int, int, int, int]
    head_dim: int = 64
    mlp_ratio: float = 4.0
    drop_path_rate: float = 0.1
    dropout: float = 0.0
    num_outputs: int = 42
    grad_checkpointing: bool = False
    pool: str = "mean"

    def __post_init__(self) -> None:
        if self.pool not in POOLS:
            raise ValueError(f"pool must be one of {', '.join(POOLS)}, got {self.pool!r}")
        for name in ("dims", "depths"):
            value = tuple(getattr(self, name))  # TOML gives lists
            if len(value) != 4 or not all(isinstance(v, int) and v > 0 for v in value):
                raise ValueError(f"{name} must be 4 positive integers, got {value!r}")
            object.__setattr__(self, name, value)
        if self.head_dim < 1:
            raise ValueError(f"head_dim must be positive, got {self.head_dim}")
        for stage in (2, 3):
            dim, heads = self.dims[stage], self.num_heads(stage)
            if dim % heads:
                raise ValueError(
                    f"dims[{stage}] = {dim} must divide into {heads} heads (head_dim "
                    f"{self.head_dim})"
                )
        if not self.mlp_ratio > 0:
            raise ValueError(f"mlp_ratio must be positive, got {self.mlp_ratio}")
        if not 0.0 <= self.drop_path_rate < 1.0:
            raise ValueError(f"drop_path_rate must be in [0, 1), got {self.drop_path_rate}")
        if not 0.0 <= self.dropout < 1.0:
            raise ValueError(f"dropout must be in [0, 1), got {self.dropout}")
        if self.num_outputs < 1:
            raise ValueError(f"num_outputs must be positive, got {self.num_outputs}")

    def num_heads(self, stage: int) -> int:
        """Attention heads of stage ``stage`` (0-based)."""
        return max(1, self.dims[stage] // self.head_dim)


PRESETS: dict[str, UniFormerConfig] = {
    "XXS": UniFormerConfig(
        dims=(16, 32, 64, 128), depths=(1, 1, 1, 1), head_dim=32, pool="moments"
    ),
    "XS": UniFormerConfig(
        dims=(32, 64, 128, 256), depths=(1, 2, 2, 1), head_dim=32, pool="moments"
    ),
    "S": UniFormerConfig(dims=(64, 128, 320, 512), depths=(3, 4, 8, 3)),
    "B": UniFormerConfig(dims=(64, 128, 320, 512), depths=(5, 8, 20, 7)),
}


class DropPath(nn.Module):
    """Stochastic depth: drop the whole residual branch per sample with probability p."""

    def __init__(self, p: float) -> None:
        super().__init__()
        self.p = p

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        if self.p == 0.0 or not self.training:
            return x
        keep = 1.0 - self.p
        mask = x.new_empty((x.shape[0],) + (1,) * (x.dim() - 1)).bernoulli_(keep)
        return x * mask / keep


class PatchEmbed(nn.Module):
    """Strided Conv3d, then LayerNorm over channels."""

    def __init__(self, in_dim: int, dim: int, kernel, stride, padding=(0, 0, 0)) -> None:
        super().__init__()
        self.proj = nn.Conv3d(in_dim, dim, kernel, stride, padding)
        self.norm = nn.LayerNorm(dim)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        x = self.proj(x)  # (B, C, T, H, W)
        x = self.norm(x.permute(0, 2, 3, 4, 1))  # (B, T, H, W, C): normalise channels
        return x.permute(0, 4, 1, 2, 3)  # (B, C, T, H, W)


class ConvMlp(nn.Module):
    """Pointwise MLP on a (B, C, T, H, W) map: conv1x1x1 -> GELU -> conv1x1x1."""

    def __init__(self, dim: int, hidden: int) -> None:
        super().__init__()
        self.fc1 = nn.Conv3d(dim, hidden, 1)
        self.act = nn.GELU()
        self.fc2 = nn.Conv3d(hidden, dim, 1)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.fc2(self.act(self.fc1(x)))


class Mlp(nn.Module):
    """Token MLP on (B, N, C): Linear -> GELU -> Linear."""

    def __init__(self, dim: int, hidden: int) -> None:
        super().__init__()
        self.fc1 = nn.Linear(dim, hidden)
        self.act = nn.GELU()
        self.fc2 = nn.Linear(hidden, dim)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.fc2(self.act(self.fc1(x)))


class LocalBlock(nn.Module):
    """Stages 1-2: depthwise 5x5x5 convolution as the token mixer, BatchNorm3d."""

    def __init__(self, dim: int, mlp_ratio: float, drop_path: float) -> None:
        super().__init__()
        self.pos_embed = nn.Conv3d(dim, dim, 3, padding=1, groups=dim)
        self.norm1 = nn.BatchNorm3d(dim)
        self.conv1 = nn.Conv3d(dim, dim, 1)
        self.attn = nn.Conv3d(dim, dim, 5, padding=2, groups=dim)
        self.conv2 = nn.Conv3d(dim, dim, 1)
        self.drop_path = DropPath(drop_path)
        self.norm2 = nn.BatchNorm3d(dim)
        self.mlp = ConvMlp(dim, int(dim * mlp_ratio))

    def forward(self, x: torch.Tensor) -> torch.Tensor:  # (B, C, T, H, W) -> same
        x = x + self.pos_embed(x)
        x = x + self.drop_path(self.conv2(self.attn(self.conv1(self.norm1(x)))))
        return x + self.drop_path(self.mlp(self.norm2(x)))


class Attention(nn.Module):
    """Multi-head self-attention over all N tokens, scale head_dim ** -0.5."""

    def __init__(self, dim: int, num_heads: int) -> None:
        super().__init__()
        self.num_heads = num_heads
        self.qkv = nn.Linear(dim, 3 * dim, bias=True)
        self.proj = nn.Linear(dim, dim)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        B, N, C = x.shape  # batch, tokens, channels
        qkv = self.qkv(x).view(B, N, 3, self.num_heads, C // self.num_heads)
        q, k, v = qkv.permute(2, 0, 3, 1, 4).unbind(0)  # each (B, heads, N, head_dim)
        y = F.scaled_dot_product_attention(q, k, v)  # default scale = head_dim ** -0.5
        y = y.transpose(1, 2).reshape(B, N, C)  # heads side by side again
        return self.proj(y)


class GlobalBlock(nn.Module):
    """Stages 3-4: joint space-time self-attention, LayerNorm (eps 1e-6)."""

    def __init__(self, dim: int, num_heads: int, mlp_ratio: float, drop_path: float) -> None:
        super().__init__()
        self.pos_embed = nn.Conv3d(dim, dim, 3, padding=1, groups=dim)
        self.norm1 = nn.LayerNorm(dim, eps=1e-6)
        self.attn = Attention(dim, num_heads)
        self.drop_path = DropPath(drop_path)
        self.norm2 = nn.LayerNorm(dim, eps=1e-6)
        self.mlp = Mlp(dim, int(dim * mlp_ratio))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        x = x + self.pos_embed(x)
        B, C, T, H, W = x.shape
        x = x.flatten(2).transpose(1, 2)  # (B, N, C) with N = T*H*W
        x = x + self.drop_path(self.attn(self.norm1(x)))
        x = x + self.drop_path(self.mlp(self.norm2(x)))
        return x.transpose(1, 2).reshape(B, C, T, H, W)


class UniFormer(nn.Module):
    """Video UniFormer: clip (B, 3, T, H, W) -> ``head`` outputs (B, num_outputs).

    ``forward_features`` gives the pooled (B, dims[3]) features. Time is halved once (stage 1),
    space divided by 4, 8, 16, 32; H and W must be at least 32.
    """

    def __init__(self, config: UniFormerConfig) -> None:
        super().__init__()
        self.config = config
        d = config.dims
        self.patch_embed1 = PatchEmbed(3, d[0], (3, 4, 4), (2, 4, 4), (1, 0, 0))
        self.patch_embed2 = PatchEmbed(d[0], d[1], (1, 2, 2), (1, 2, 2))
        self.patch_embed3 = PatchEmbed(d[1], d[2], (1, 2, 2), (1, 2, 2))
        self.patch_embed4 = PatchEmbed(d[2], d[3], (1, 2, 2), (1, 2, 2))
        n = sum(config.depths)
        rates = [config.drop_path_rate * i / max(1, n - 1) for i in range(n)]  # linear from 0
        start = [sum(config.depths[:s]) for s in range(4)]  # first block index of each stage
        r = config.mlp_ratio
        self.blocks1 = nn.ModuleList(
            LocalBlock(d[0], r, rates[start[0] + i]) for i in range(config.depths[0])
        )
        self.blocks2 = nn.ModuleList(
            LocalBlock(d[1], r, rates[start[1] + i]) for i in range(config.depths[1])
        )
        self.blocks3 = nn.ModuleList(
            GlobalBlock(d[2], config.num_heads(2), r, rates[start[2] + i])
            for i in range(config.depths[2])
        )
        self.blocks4 = nn.ModuleList(
            GlobalBlock(d[3], config.num_heads(3), r, rates[start[3] + i])
            for i in range(config.depths[3])
        )
        self.norm = nn.BatchNorm3d(d[3])
        self.head_drop = nn.Dropout(config.dropout)
        self.head = nn.Linear(d[3] * POOLS[config.pool], config.num_outputs)
        self.apply(self._init_weights)

    @staticmethod
    def _init_weights(m: nn.Module) -> None:
        if isinstance(m, nn.Linear):
            nn.init.trunc_normal_(m.weight, std=0.02)
            nn.init.zeros_(m.bias)
        elif isinstance(m, nn.LayerNorm):
            nn.init.ones_(m.weight)
            nn.init.zeros_(m.bias)

    def _run(self, block: nn.Module, x: torch.Tensor) -> torch.Tensor:
        if self.config.grad_checkpointing and self.training and torch.is_grad_enabled():
            return checkpoint(block, x, use_reentrant=False)
        return block(x)

    def forward_features(self, video: torch.Tensor) -> torch.Tensor:
        if video.dim() != 5 or video.shape[1] != 3:
            raise ValueError(f"video must be (B, 3, T, H, W), got {tuple(video.shape)}")
        if min(video.shape[-2:]) < MIN_SIZE:
            raise ValueError(f"video H and W must be >= {MIN_SIZE}, got {tuple(video.shape)}")
        x = self.patch_embed1(video)  # (B, C1, T/2, H/4, W/4)
        for blk in self.blocks1:
            x = blk(x)
        x = self.patch_embed2(x)  # (B, C2, T/2, H/8, W/8)
        for blk in self.blocks2:
            x = blk(x)
        x = self.patch_embed3(x)  # (B, C3, T/2, H/16, W/16)
        for blk in self.blocks3:
            x = self._run(blk, x)
        x = self.patch_embed4(x)  # (B, C4, T/2, H/32, W/32)
        for blk in self.blocks4:
            x = self._run(blk, x)
        x = self.norm(x)
        if self.config.pool == "mean":
            return x.flatten(2).mean(-1)  # (B, C4): mean over T*H*W
        return _moments(x)  # (B, 4 * C4)

    def forward(self, video: torch.Tensor) -> torch.Tensor:
        return self.head(self.head_drop(self.forward_features(video)))  # (B, num_outputs)


def _moments(x: torch.Tensor) -> torch.Tensor:
    """(B, C, T, H, W) -> (B, 4C): per channel mean, and means weighted by x, y and t in [-1, 1]."""
    _, _, t, h, w = x.shape
    axes = [
        torch.linspace(-1.0, 1.0, n, device=x.device, dtype=x.dtype)
        if n > 1
        else torch.zeros(1, device=x.device, dtype=x.dtype)
        for n in (t, h, w)
    ]
    ct, cy, cx = axes
    mean = x.mean(dim=(2, 3, 4))  # (B, C)
    mx = (x * cx).mean(dim=(2, 3, 4))  # coordinates broadcast over the last axes
    my = (x * cy[:, None]).mean(dim=(2, 3, 4))
    mt = (x * ct[:, None, None]).mean(dim=(2, 3, 4))
    return torch.cat([mean, mx, my, mt], dim=1)
