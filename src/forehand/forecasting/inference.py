"""Multi-view inference over an FHP dataset: predictions in source pixels, averaged per sample.

Each dataset item is one (sample, temporal view, spatial crop). The model predicts in the pixels
of its input; :func:`~forehand.forecasting.transforms.labels_to_source` maps every view back to
the source frame, and the views are averaged there (regressions as they are, existences as
probabilities), which is what the official multi-view testing does.
"""

from __future__ import annotations

import contextlib
from collections import defaultdict
from collections.abc import Iterator

import numpy as np
import torch
from torch.utils.data import DataLoader, Dataset

from .transforms import labels_to_source


def autocast(device: torch.device, amp: str) -> contextlib.AbstractContextManager:
    """Mixed precision on CUDA ("auto" picks bf16 where supported, else fp16); off on the CPU."""
    if device.type != "cuda" or amp == "off":
        return contextlib.nullcontext()
    if amp == "auto":
        amp = "bf16" if torch.cuda.is_bf16_supported() else "fp16"
    dtype = torch.bfloat16 if amp == "bf16" else torch.float16
    return torch.autocast(device_type="cuda", dtype=dtype)


def resolve_device(name: str = "auto") -> torch.device:
    if name == "auto":
        return torch.device("cuda" if torch.cuda.is_available() else "cpu")
    return torch.device(name)


def source_outputs(
    model: torch.nn.Module,
    video: torch.Tensor,
    affine: torch.Tensor,
    flipped: torch.Tensor,
    device: torch.device,
    amp: str = "off",
) -> tuple[torch.Tensor, torch.Tensor]:
    """One batch of views: (B, 21) regressions in source pixels, (B, 21) existence probabilities."""
    with autocast(device, amp):
        outputs = model(video.to(device, non_blocking=True))
    regression = labels_to_source(outputs["regression"].float().cpu(), affine, flipped)
    probability = torch.sigmoid(outputs["existence_logits"].float()).cpu()
    return regression, probability


@torch.inference_mode()
def predict_views(
    model: torch.nn.Module,
    dataset: Dataset,
    batch_size: int = 8,
    device: torch.device | str = "cpu",
    amp: str = "off",
    num_workers: int = 0,
    progress: bool = False,
) -> Iterator[tuple[str, np.ndarray, np.ndarray]]:
    """Yield ``(sample_id, regression (21,), existence probability (21,))`` per view."""
    device = torch.device(device)
    loader = DataLoader(dataset, batch_size=batch_size, shuffle=False, num_workers=num_workers)
    if progress:
        from tqdm.auto import tqdm

        loader = tqdm(loader, desc="predict", unit="batch", leave=False)
    was_training = model.training
    model.eval()
    try:
        for batch in loader:
            regression, probability = source_outputs(
                model, batch["video"], batch["affine"], batch["flipped"], device, amp
            )
            for i, sid in enumerate(batch["sample_id"]):
                yield sid, regression[i].double().numpy(), probability[i].double().numpy()
    finally:
        model.train(was_training)


def predict_dataset(
    model: torch.nn.Module,
    dataset: Dataset,
    batch_size: int = 8,
    device: torch.device | str = "cpu",
    amp: str = "off",
    num_workers: int = 0,
    progress: bool = False,
) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """Average all views of each sample: ``{sample_id: (regression, existence probability)}``."""
    sums: dict[str, list] = defaultdict(lambda: [0.0, 0.0, 0])
    views = predict_views(model, dataset, batch_size, device, amp, num_workers, progress)
    for sid, regression, probability in views:
        entry = sums[sid]
        entry[0] = entry[0] + regression
        entry[1] = entry[1] + probability
        entry[2] += 1
    return {sid: (r / n, p / n) for sid, (r, p, n) in sums.items()}
