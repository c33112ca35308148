"""Settings of a training run, one frozen dataclass per concern, loadable from TOML.

The defaults are the paper's fine-tuning recipe (shared/seed, section 5.1): batch 16, 8 frames,
input 320, AdamW lr 1e-3, betas (0.9, 0.999), weight decay 0.05, 30 epochs with 5 warm-up
epochs, multi-task loss with alpha = beta = 1. ``configs/fhp_uniformer_b.toml`` spells them out;
``configs/fhp_synthetic_xs.toml`` is the CPU recipe for the synthetic workcell data.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

from forehand.settings import load_toml

from .loss import LossConfig
from .transforms import TransformConfig

AMP_MODES = ("auto", "off", "bf16", "fp16")


@dataclass(frozen=True)
class DataConfig:
    """Where the FHP data lies: ``root/annotations/fho_hands_<split>.json`` and the clips."""

    root: str = "data/ego4d_fhp"
    train_split: str = "train"
    val_split: str = "val"
    video_dir: str = "cropped_videos_ant"
    num_frames: int = 8
    val_views: int = 1  # temporal views during validation (testing uses more)
    num_workers: int = 0

    def __post_init__(self) -> None:
        if self.num_frames < 1:
            raise ValueError(f"data.num_frames must be at least 1, got {self.num_frames}")
        if self.val_views < 1:
            raise ValueError(f"data.val_views must be at least 1, got {self.val_views}")
        if self.num_workers < 0:
            raise ValueError(f"data.num_workers must be >= 0, got {self.num_workers}")

    @property
    def annotations_dir(self) -> Path:
        return Path(self.root) / "annotations"

    @property
    def clips_dir(self) -> Path:
        return Path(self.root) / self.video_dir


@dataclass(frozen=True)
class ModelConfig:
    """Which UniFormer and how it starts."""

    preset: str = "B"
    pretrained: str | None = None  # a UniFormer checkpoint in the public layout
    drop_path_rate: float = 0.1
    # Start the regression at the training-set mean (scale by its std): the public code
    # regresses raw pixels from a pretrained backbone; from scratch on a CPU this converges
    # far faster. Off in the paper recipe.
    normalise_targets: bool = False

    def __post_init__(self) -> None:
        if not 0.0 <= self.drop_path_rate < 1.0:
            raise ValueError(f"model.drop_path_rate must be in [0, 1), got {self.drop_path_rate}")


@dataclass(frozen=True)
class OptimConfig:
    """AdamW with per-step linear warm-up then cosine decay to ``min_lr``."""

    lr: float = 1e-3
    betas: tuple[float, ...] = (0.9, 0.999)
    weight_decay: float = 0.05
    epochs: int = 30
    warmup_epochs: float = 5.0
    min_lr: float = 1e-6
    batch_size: int = 16  # per process; the effective batch is x accumulation x world size
    accumulation_steps: int = 1
    clip_grad_norm: float | None = None

    def __post_init__(self) -> None:
        if self.lr <= 0:
            raise ValueError(f"optim.lr must be positive, got {self.lr}")
        if len(self.betas) != 2 or not all(0.0 <= b < 1.0 for b in self.betas):
            raise ValueError(f"optim.betas must be two numbers in [0, 1), got {self.betas}")
        if self.epochs < 1:
            raise ValueError(f"optim.epochs must be at least 1, got {self.epochs}")
        if not 0 <= self.warmup_epochs <= self.epochs:
            raise ValueError(
                f"optim.warmup_epochs must be in [0, epochs], got {self.warmup_epochs}"
            )
        if self.batch_size < 1 or self.accumulation_steps < 1:
            raise ValueError("optim.batch_size and optim.accumulation_steps must be at least 1")
        if not 0 <= self.min_lr <= self.lr:
            raise ValueError(f"optim.min_lr must be in [0, lr], got {self.min_lr}")


@dataclass(frozen=True)
class RunConfig:
    """Reproducibility, hardware and stopping."""

    seed: int = 0
    device: str = "auto"  # "auto" = cuda when available
    amp: str = "auto"  # "auto" = bf16 on a GPU that supports it, else fp16 on GPU, off on CPU
    early_stopping_patience: int | None = 5  # epochs without a better val M.Disp; None = off
    max_minutes: float | None = None  # stop after the epoch that passes this wall time

    def __post_init__(self) -> None:
        if self.amp not in AMP_MODES:
            raise ValueError(f"run.amp must be one of {AMP_MODES}, got {self.amp!r}")
        if self.early_stopping_patience is not None and self.early_stopping_patience < 1:
            raise ValueError("run.early_stopping_patience must be >= 1 or none")


@dataclass(frozen=True)
class TrainConfig:
    data: DataConfig = field(default_factory=DataConfig)
    model: ModelConfig = field(default_factory=ModelConfig)
    optim: OptimConfig = field(default_factory=OptimConfig)
    loss: LossConfig = field(default_factory=LossConfig)
    transform: TransformConfig = field(default_factory=TransformConfig)
    run: RunConfig = field(default_factory=RunConfig)

    @classmethod
    def from_toml(cls, path: str | Path) -> TrainConfig:
        return load_toml(cls, path)
