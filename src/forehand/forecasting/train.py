"""Training loop for the hand forecaster: plain PyTorch, one file, top to bottom.

One call, :func:`train`, runs a whole job from a :class:`TrainConfig` into a run folder::

    run/config.toml     the resolved settings (a resumed run must match them)
    run/metrics.jsonl   one JSON line per epoch: losses, learning rate, throughput, val metrics
    run/last.pt         everything needed to resume exactly, written atomically each epoch
    run/best.pt         the weights with the best validation M.Disp so far

Multi-GPU: launch with ``torchrun --nproc_per_node N -m forehand fhp train ...``; each process
takes ``batch_size`` clips per step through a DistributedSampler and DistributedDataParallel
averages the gradients. Resuming after a kill replays the same data order and random draws
(the data pipeline is seeded by (seed, epoch, index) and the torch RNG state is checkpointed),
so a resumed run on the CPU ends with the same weights as an uninterrupted one.
"""

from __future__ import annotations

import json
import math
import os
import time
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np
import torch
import torch.distributed as dist
from torch.utils.data import DataLoader, DistributedSampler, RandomSampler

from forehand.atomic import atomic_path
from forehand.settings import to_toml

from .annotations import FHPAnnotations, read_annotations
from .checkpoint import load_error_reason
from .dataset import FHPClipDataset
from .fhp_format import annotation_filename
from .inference import autocast, predict_dataset, resolve_device
from .loss import multitask_loss
from .metric import FHPMetrics, evaluate_predictions
from .model import HandForecaster, make_model
from .sampling import EvenViewSampler, TSNSampler
from .train_config import TrainConfig
from .transforms import test_transforms, train_transform

CHECKPOINT_FORMAT = "forehand.fhp_checkpoint/1"


@dataclass(frozen=True)
class TrainResult:
    run_dir: Path
    epochs_run: int
    best_epoch: int
    best_mdisp: float
    stopped_early: bool


# ---------------------------------------------------------------------------------------------
# Pieces


def build_model(config: TrainConfig, train_set: FHPAnnotations | None = None) -> HandForecaster:
    """The configured UniFormer; with ``normalise_targets`` its output starts at the data mean."""
    model = make_model(config.model.preset, drop_path_rate=config.model.drop_path_rate)
    if config.model.pretrained:
        from .checkpoint import load_pretrained

        load_pretrained(model, config.model.pretrained)
    if config.model.normalise_targets and train_set is not None:
        mean, std = target_statistics(train_set)
        model.set_target_normalisation(torch.from_numpy(mean), torch.from_numpy(std))
    return model


def target_statistics(annotations: FHPAnnotations) -> tuple[np.ndarray, np.ndarray]:
    """Masked mean and standard deviation of each of the 21 targets over a split."""
    target = np.stack([s.target for s in annotations.samples]).astype(np.float64)
    mask = np.stack([s.mask for s in annotations.samples]).astype(np.float64)
    count = np.maximum(mask.sum(axis=0), 1.0)
    mean = (target * mask).sum(axis=0) / count
    var = (((target - mean) * mask) ** 2).sum(axis=0) / count
    return mean.astype(np.float32), np.maximum(np.sqrt(var), 1.0).astype(np.float32)


def parameter_groups(model: torch.nn.Module, weight_decay: float) -> list[dict[str, Any]]:
    """No weight decay on norms, biases and other 1-d parameters (as the UniFormer recipe)."""
    decay, no_decay = [], []
    for name, parameter in model.named_parameters():
        if not parameter.requires_grad:
            continue
        (no_decay if parameter.ndim <= 1 or name.endswith(".bias") else decay).append(parameter)
    return [
        {"params": decay, "weight_decay": weight_decay},
        {"params": no_decay, "weight_decay": 0.0},
    ]


def learning_rate(
    step: int, total_steps: int, warmup_steps: int, lr: float, min_lr: float
) -> float:
    """Linear warm-up to ``lr`` over ``warmup_steps``, then cosine decay to ``min_lr``."""
    if step < warmup_steps:
        return lr * (step + 1) / warmup_steps
    progress = (step - warmup_steps) / max(1, total_steps - warmup_steps)
    return min_lr + 0.5 * (lr - min_lr) * (1.0 + math.cos(math.pi * min(1.0, progress)))


def datasets(
    config: TrainConfig,
) -> tuple[FHPAnnotations, FHPClipDataset, FHPAnnotations | None, FHPClipDataset | None]:
    """Training annotations and dataset, validation annotations and dataset (None without)."""
    data = config.data
    train_annotations = read_annotations(
        data.annotations_dir / annotation_filename(data.train_split)
    )
    train_set = FHPClipDataset(
        train_annotations.samples,
        data.clips_dir,
        sampler=TSNSampler(num_frames=data.num_frames),
        transform=train_transform(config.transform),
        train=True,
        seed=config.run.seed,
    )
    val_path = (
        data.annotations_dir / annotation_filename(data.val_split) if data.val_split else None
    )
    val_annotations, val_set = None, None
    if val_path is not None and val_path.exists():
        val_annotations = read_annotations(val_path)
        val_set = FHPClipDataset(
            val_annotations.samples,
            data.clips_dir,
            sampler=EvenViewSampler(num_frames=data.num_frames, num_views=data.val_views),
            transform=test_transforms(replace(config.transform, test_crops=1)),  # centre crop
            train=False,
            seed=config.run.seed,
        )
    return train_annotations, train_set, val_annotations, val_set


# ---------------------------------------------------------------------------------------------
# Distributed helpers (a single process is the world of size 1)


def _distributed() -> tuple[int, int, int]:
    """(rank, local rank, world size) from torchrun's environment, initialising the group."""
    world = int(os.environ.get("WORLD_SIZE", "1"))
    if world == 1:
        return 0, 0, 1
    if not dist.is_initialized():
        dist.init_process_group("nccl" if torch.cuda.is_available() else "gloo")
    return dist.get_rank(), int(os.environ.get("LOCAL_RANK", "0")), world


def _gather(obj: Any, world: int) -> list[Any]:
    if world == 1:
        return [obj]
    out: list[Any] = [None] * world
    dist.all_gather_object(out, obj)
    return out


# ---------------------------------------------------------------------------------------------
# Checkpoints


def save_atomic(state: dict[str, Any], path: Path) -> None:
    """torch.save through :func:`forehand.atomic.atomic_path`: never half a checkpoint."""
    with atomic_path(path) as temporary:
        torch.save(state, temporary)


def load_checkpoint(path: str | Path) -> dict[str, Any]:
    """Load a forehand checkpoint (weights only: no code runs from the file)."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"{path}: checkpoint not found")
    try:
        state = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as error:  # truncated, not a torch file, or holding non-tensor objects
        reason = load_error_reason(error)  # torch's message without its weights_only=False advice
        raise ValueError(f"{path}: not a forehand forecaster checkpoint ({reason})") from None
    if not isinstance(state, dict) or state.get("format") != CHECKPOINT_FORMAT:
        raise ValueError(f"{path}: not a forehand forecaster checkpoint")
    return state


def _prepare_run_dir(config: TrainConfig, run_dir: Path, resume: bool) -> dict[str, Any] | None:
    """Write config.toml for a new run, or check it and return the last checkpoint to resume."""
    config_path, last = run_dir / "config.toml", run_dir / "last.pt"
    text = to_toml(config)
    if config_path.exists():
        if not resume:
            raise FileExistsError(
                f"{run_dir} already holds a run; pass --resume to continue it or choose another "
                "folder"
            )
        saved = config_path.read_text()
        if _comparable(saved) != _comparable(text):
            raise ValueError(
                f"{config_path}: the settings differ from this run's; resume with the same "
                "config (only run.max_minutes may change)"
            )
        return load_checkpoint(last) if last.exists() else None
    if resume and last.exists():
        raise ValueError(f"{run_dir}: last.pt without config.toml; cannot check the settings")
    run_dir.mkdir(parents=True, exist_ok=True)
    config_path.write_text(text)
    return None


def _comparable(toml_text: str) -> list[str]:
    return [line for line in toml_text.splitlines() if not line.startswith("max_minutes")]


# ---------------------------------------------------------------------------------------------
# The loop


def train(
    config: TrainConfig,
    run_dir: str | Path,
    resume: bool = False,
    stop_after_epochs: int | None = None,
    progress: bool = True,
) -> TrainResult:
    """Train (or resume) a forecaster; ``stop_after_epochs`` ends early as if killed."""
    run_dir = Path(run_dir)
    rank, local_rank, world = _distributed()
    device = resolve_device(config.run.device)
    if device.type == "cuda" and world > 1:
        device = torch.device("cuda", local_rank)
        torch.cuda.set_device(device)
    state = _prepare_run_dir(config, run_dir, resume) if rank == 0 else None
    state = _gather(state, world)[0] if world > 1 else state

    torch.manual_seed(config.run.seed)
    train_annotations, train_set, val_annotations, val_set = datasets(config)
    model = build_model(config, train_annotations).to(device)
    optimizer = torch.optim.AdamW(
        parameter_groups(model, config.optim.weight_decay),
        lr=config.optim.lr,
        betas=tuple(config.optim.betas),
    )
    use_fp16 = device.type == "cuda" and (
        config.run.amp == "fp16"
        or (config.run.amp == "auto" and not torch.cuda.is_bf16_supported())
    )
    scaler = torch.amp.GradScaler("cuda", enabled=use_fp16)

    epoch0, step, best, best_epoch, bad_epochs = 0, 0, math.inf, -1, 0
    if state is not None:
        model.load_state_dict(state["model"])
        optimizer.load_state_dict(state["optimizer"])
        scaler.load_state_dict(state["scaler"])
        epoch0, step = state["epoch"], state["step"]
        best, best_epoch, bad_epochs = state["best_mdisp"], state["best_epoch"], state["bad_epochs"]
        torch.set_rng_state(state["torch_rng"])
        if device.type == "cuda" and "cuda_rng" in state:
            torch.cuda.set_rng_state(state["cuda_rng"], device)
        if rank == 0:
            _truncate_metrics(run_dir / "metrics.jsonl", epoch0)

    network = model
    if world > 1:
        network = torch.nn.parallel.DistributedDataParallel(
            model, device_ids=[device.index] if device.type == "cuda" else None
        )
    optim = config.optim
    steps_per_epoch = math.ceil(
        len(train_set) / (optim.batch_size * world) / optim.accumulation_steps
    )
    schedule = _Schedule(
        step, steps_per_epoch * optim.epochs, round(steps_per_epoch * optim.warmup_epochs)
    )
    started, stopped_early, epoch = time.monotonic(), False, epoch0
    for epoch in range(epoch0, optim.epochs):
        train_set.set_epoch(epoch)
        if world > 1:
            sampler = DistributedSampler(
                train_set, shuffle=True, seed=config.run.seed, drop_last=True
            )
            sampler.set_epoch(epoch)
        else:
            generator = torch.Generator().manual_seed(config.run.seed * 100_003 + epoch)
            sampler = RandomSampler(train_set, generator=generator)
        loader = DataLoader(
            train_set,
            batch_size=optim.batch_size,
            sampler=sampler,
            num_workers=config.data.num_workers,
            drop_last=len(train_set) >= optim.batch_size * world,
            persistent_workers=False,
        )
        stats = _train_epoch(
            network,
            loader,
            optimizer,
            scaler,
            config,
            device,
            schedule,
            epoch,
            progress and rank == 0,
        )
        metrics = None
        if val_set is not None:
            metrics = _validate(model, val_set, val_annotations, config, device, rank, world)
        # Early stopping and best.pt follow validation M.Disp (both hands), else the train loss.
        mdisp = _selection_metric(metrics, stats["loss"])
        improved = mdisp < best
        if improved:
            best, best_epoch, bad_epochs = mdisp, epoch, 0
        else:
            bad_epochs += 1
        patience = config.run.early_stopping_patience
        stopped_early = patience is not None and bad_epochs >= patience
        if rank == 0:
            _log_epoch(run_dir, epoch, stats, metrics, optimizer)
            common = {
                "format": CHECKPOINT_FORMAT,
                "config": to_toml(config),
                "model": model.state_dict(),
            }
            if improved:
                save_atomic(
                    {**common, "epoch": epoch + 1, "val": _metrics_dict(metrics)},
                    run_dir / "best.pt",
                )
            last = {
                **common,
                "optimizer": optimizer.state_dict(),
                "scaler": scaler.state_dict(),
                "epoch": epoch + 1,
                "step": schedule.step,
                "best_mdisp": best,
                "best_epoch": best_epoch,
                "bad_epochs": bad_epochs,
                "torch_rng": torch.get_rng_state(),
            }
            if device.type == "cuda":
                last["cuda_rng"] = torch.cuda.get_rng_state(device)
            save_atomic(last, run_dir / "last.pt")
        out_of_time = config.run.max_minutes is not None and (
            time.monotonic() - started > 60.0 * config.run.max_minutes
        )
        if (
            stopped_early
            or out_of_time
            or (stop_after_epochs and epoch + 1 - epoch0 >= stop_after_epochs)
        ):
            break
    if world > 1:
        dist.barrier()
        dist.destroy_process_group()
    return TrainResult(run_dir, epoch + 1, best_epoch + 1, best, stopped_early)


@dataclass
class _Schedule:
    """Optimizer steps taken so far and the shape of the learning-rate schedule."""

    step: int
    total_steps: int
    warmup_steps: int

    def learning_rate(self, optim) -> float:
        return learning_rate(self.step, self.total_steps, self.warmup_steps, optim.lr, optim.min_lr)


def _train_epoch(network, loader, optimizer, scaler, config, device, schedule, epoch, progress):
    """One pass over the training data; returns the epoch's mean losses and throughput."""
    optim = config.optim
    network.train()
    if progress:
        from tqdm.auto import tqdm

        loader = tqdm(loader, desc=f"epoch {epoch + 1}/{optim.epochs}", unit="batch", leave=False)
    sums = {"loss": 0.0, "regression": 0.0, "existence": 0.0}
    batches, clips, started = 0, 0, time.monotonic()
    optimizer.zero_grad(set_to_none=True)
    for i, batch in enumerate(loader):
        video = batch["video"].to(device, non_blocking=True)
        target, mask = batch["target"].to(device), batch["mask"].to(device)
        with autocast(device, config.run.amp):
            outputs = network(video)
        terms = multitask_loss(
            outputs["regression"], outputs["existence_logits"], target, mask, config.loss
        )
        scaler.scale(terms.total / optim.accumulation_steps).backward()
        if (i + 1) % optim.accumulation_steps == 0:
            for group in optimizer.param_groups:
                group["lr"] = schedule.learning_rate(optim)
            if optim.clip_grad_norm:
                scaler.unscale_(optimizer)
                torch.nn.utils.clip_grad_norm_(network.parameters(), optim.clip_grad_norm)
            scaler.step(optimizer)
            scaler.update()
            optimizer.zero_grad(set_to_none=True)
            schedule.step += 1
        for key, value in (
            ("loss", terms.total),
            ("regression", terms.regression),
            ("existence", terms.existence),
        ):
            sums[key] += float(value.detach())
        batches += 1
        clips += video.shape[0]
        if progress:
            loader.set_postfix(loss=f"{sums['loss'] / batches:.3f}")
    seconds = time.monotonic() - started
    stats = {key: value / max(1, batches) for key, value in sums.items()}
    stats.update(clips=clips, seconds=seconds, clips_per_s=clips / max(seconds, 1e-9))
    return stats


def _validate(model, val_set, val_annotations, config, device, rank, world) -> FHPMetrics:
    indices = list(range(rank, len(val_set), world))
    shard = torch.utils.data.Subset(val_set, indices) if world > 1 else val_set
    predictions = predict_dataset(
        model,
        shard,
        batch_size=config.optim.batch_size,
        device=device,
        amp=config.run.amp,
        num_workers=config.data.num_workers,
    )
    merged: dict[str, list] = {}
    for part in _gather(predictions, world):
        for sid, (regression, _probability) in part.items():
            merged.setdefault(sid, []).append(regression)
    averaged = {sid: np.mean(parts, axis=0) for sid, parts in merged.items()}
    return evaluate_predictions(val_annotations, averaged)


def _selection_metric(metrics: FHPMetrics | None, train_loss: float) -> float:
    """Mean of the L and R M.Disp that exist (a split may lack one hand), else the train loss."""
    values = [] if metrics is None else [metrics.l_mdisp, metrics.r_mdisp]
    finite = [v for v in values if math.isfinite(v)]
    return sum(finite) / len(finite) if finite else train_loss


def _metrics_dict(metrics: FHPMetrics | None) -> dict[str, float | None]:
    """Challenge metrics; a hand without ground truth (NaN) is logged as null (valid JSON)."""
    if metrics is None:
        return {}
    return {
        k: (float(v) if math.isfinite(v) else None) for k, v in metrics.as_challenge_dict().items()
    }


def _log_epoch(
    run_dir: Path, epoch: int, stats: dict, metrics: FHPMetrics | None, optimizer
) -> None:
    line = {
        "epoch": epoch + 1,
        "lr": optimizer.param_groups[0]["lr"],
        **stats,
        **_metrics_dict(metrics),
    }
    with (run_dir / "metrics.jsonl").open("a") as handle:
        handle.write(json.dumps(line) + "\n")


def _truncate_metrics(path: Path, epochs_done: int) -> None:
    """Drop log lines of epochs after the checkpoint (a kill between log and checkpoint)."""
    if not path.exists():
        return
    kept = [
        line
        for line in path.read_text().splitlines()
        if line and json.loads(line)["epoch"] <= epochs_done
    ]
    path.write_text("".join(line + "\n" for line in kept))


def with_overrides(config: TrainConfig, **sections: dict[str, Any]) -> TrainConfig:
    """A copy with some fields of some sections replaced: ``with_overrides(c, optim={"lr": 1e-4})``."""
    return replace(
        config,
        **{name: replace(getattr(config, name), **values) for name, values in sections.items()},
    )
