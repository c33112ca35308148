"""Predict a whole split with multi-view testing, write predictions and a submission, score.

Testing follows the paper's protocol: V temporal views (``EvenViewSampler``) x 1 or 3 spatial
crops, each mapped back to source pixels and averaged. The public code's "2 segments x 3 crops"
only ever used the centre crop (a quirk); here ``crops=3`` really takes three crops.
"""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

from .annotations import FHPAnnotations, read_annotations
from .dataset import FHPClipDataset
from .fhp_format import annotation_filename
from .inference import predict_dataset, resolve_device
from .metric import evaluate_predictions
from .predictions import make_submission, write_predictions
from .sampling import EvenViewSampler
from .transforms import test_transforms

GROUNDTRUTH_SPLIT = "test_groundtruth"  # the synthetic generator's scored copy of the test split


def split_annotations(root: str | Path, split: str) -> FHPAnnotations:
    """Annotations of ``split`` under ``root/annotations``; ``test`` means the ground truth copy."""
    folder = Path(root) / "annotations"
    if split == "test":
        path = folder / f"fho_hands_{GROUNDTRUTH_SPLIT}.json"
        if not path.exists():
            raise FileNotFoundError(
                f"{path}: no ground truth for the test split (Ego4D scores it on its server; "
                "use --split test_unannotated to predict it)"
            )
        return read_annotations(path)
    return read_annotations(folder / annotation_filename(split))


def predict_split(
    checkpoint: str | Path,
    root: str | Path,
    split: str,
    out: str | Path,
    views: int = 2,
    crops: int = 1,
    submission: str | Path | None = None,
    threshold: float | None = None,
    batch_size: int = 8,
    device: str = "auto",
    overwrite: bool = False,
    progress: bool = True,
) -> str:
    """Predict every sample of a split; returns a printable summary (with metrics if scored)."""
    from .predictor import Forecaster

    forecaster = Forecaster.from_checkpoint(checkpoint, num_views=views, crops=crops, device=device)
    annotations = split_annotations(root, split)
    transform = forecaster.transform_config
    dataset = FHPClipDataset(
        annotations.samples,
        Path(root) / "cropped_videos_ant",
        sampler=EvenViewSampler(num_frames=forecaster.num_frames, num_views=views),
        transform=test_transforms(replace(transform, test_crops=crops)),
        train=False,
    )
    predictions = predict_dataset(
        forecaster.model,
        dataset,
        batch_size,
        resolve_device(device),
        forecaster.amp,
        progress=progress,
    )
    write_predictions(out, predictions, num_views=views * crops, overwrite=overwrite)
    lines = [f"wrote {len(predictions)} predictions ({views} views x {crops} crops) to {out}"]
    if submission is not None:
        ids = [s.sample_id for s in dataset.samples]
        make_submission(predictions, ids, submission, threshold=threshold, overwrite=overwrite)
        lines.append(f"wrote the challenge submission to {submission}")
    if annotations.annotated:
        lines.append(
            evaluate_predictions(_scored(annotations, predictions), predictions).format_table()
        )
    return "\n".join(lines)


def _scored(annotations: FHPAnnotations, predictions: dict) -> FHPAnnotations:
    """Samples whose clips could be read (the dataset skips and reports the others)."""
    return replace(
        annotations, samples=tuple(s for s in annotations.samples if s.sample_id in predictions)
    )
