"""FHPClipDataset: items, lengths, missing clips, reproducibility with and without workers."""

from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np
import pytest
import torch
from torch.utils.data import DataLoader

from forehand.forecasting import transforms as tf
from forehand.forecasting.annotations import (
    FHPSample,
    annotation_document,
    keyframe_record,
    parse_annotations,
)
from forehand.forecasting.dataset import FHPClipDataset, MissingClipWarning, check_clips
from forehand.forecasting.sampling import EvenViewSampler, TSNSampler
from forehand.forecasting.transforms import TransformConfig
from forehand.forecasting.video import ClipError, read_clip, write_clip

# (clip_id, pre_45 frame, frame size (H, W) or None = no clip written)
CLIPS = [(1, 100, (48, 64)), (2, 200, (40, 72)), (3, 300, (48, 64)), (4, 400, None)]
CONFIG = TransformConfig(input_size=32, short_side=32, erase_prob=0.0, flip_prob=0.5)


def frame_record(pre45: int, size: tuple[int, int]) -> dict:
    """One annotated sample: both hands at every keyframe, contact 60 frames after pre_45."""
    height, width = size
    record = {}
    for k, (name, offset) in enumerate(
        zip(("pre_45", "pre_30", "pre_15", "pre_frame", "contact_frame"), (0, 15, 30, 45, 60))
    ):
        left = (width * 0.25 + k, height * 0.5)
        right = (width * 0.75 - k, height * 0.25 + k)
        record[name] = keyframe_record(pre45 + offset, 60 + offset, left, right)
    return record


def make_clip(path: Path, size: tuple[int, int], frames: int = 60) -> None:
    """A clip whose brightness encodes the frame number, so frame indices are visible."""
    height, width = size
    ramp = np.linspace(0, 255, width, dtype=np.float32)[None, :, None]
    write_clip(
        path,
        (
            np.broadcast_to(ramp * 0.5 + t * 2, (height, width, 3)).astype(np.uint8)
            for t in range(frames)
        ),
    )


@pytest.fixture(scope="module")
def data(tmp_path_factory) -> tuple[list[FHPSample], Path]:
    """Four samples, three with a clip (two frame sizes), one whose clip is missing."""
    video_dir = tmp_path_factory.mktemp("clips")
    clips = []
    for clip_id, pre45, size in CLIPS:
        frames = [frame_record(pre45, size or (48, 64))]
        clips.append(
            {"clip_id": clip_id, "clip_uid": f"c{clip_id}", "video_uid": "v", "frames": frames}
        )
        if size is not None:
            make_clip(video_dir / f"{clip_id}_{pre45 - 1}.mp4", size)
    samples = list(parse_annotations(annotation_document("train", clips)).samples)
    return samples, video_dir


def train_dataset(data, seed: int = 0) -> FHPClipDataset:
    samples, video_dir = data
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", MissingClipWarning)
        return FHPClipDataset(
            samples, video_dir, TSNSampler(), tf.train_transform(CONFIG), train=True, seed=seed
        )


def test_missing_clip_skipped_with_warning(data):
    """A sample without a clip is dropped with a warning that counts and names it."""
    samples, video_dir = data
    with pytest.warns(MissingClipWarning, match=r"1 of 4 samples.*4_399 \(4_399.mp4 not found\)"):
        dataset = FHPClipDataset(
            samples, video_dir, TSNSampler(), tf.train_transform(CONFIG), train=True
        )
    assert [s.sample_id for s in dataset.samples] == ["1_99", "2_199", "3_299"]
    assert len(dataset) == 3


def test_missing_clip_error_names_sample(data):
    """on_missing='error' raises naming the sample."""
    samples, video_dir = data
    with pytest.raises(ClipError, match="4_399"):
        FHPClipDataset(
            samples,
            video_dir,
            TSNSampler(),
            tf.train_transform(CONFIG),
            train=True,
            on_missing="error",
        )


def test_train_item_keys_and_shapes(data):
    """A train item has the documented keys, dtypes and shapes; each clip keeps its size."""
    dataset = train_dataset(data)
    item = dataset[1]
    assert item["video"].shape == (3, 8, 32, 32) and item["video"].dtype == torch.float32
    assert item["target"].shape == (21,) and item["target"].dtype == torch.float32
    assert item["mask"].shape == (21,) and item["mask"].all()
    assert item["affine"].shape == (2, 3) and item["affine"].dtype == torch.float64
    assert isinstance(item["flipped"], bool)
    assert item["sample_id"] == "2_199"
    assert item["frame_size"].tolist() == [40, 72] and dataset[0]["frame_size"].tolist() == [48, 64]
    assert item["frame_indices"].shape == (8,) and (item["view"], item["crop"]) == (0, 0)
    assert item["target"][20] == 60.0


def test_train_labels_map_back_to_source(data):
    """Item labels are in input pixels; labels_to_source brings them back to the annotation."""
    dataset = train_dataset(data)
    for index in range(len(dataset)):
        item = dataset[index]
        back = tf.labels_to_source(item["target"], item["affine"], item["flipped"])
        assert torch.allclose(back, torch.from_numpy(dataset.samples[index].target), atol=1e-3)


def test_test_mode_length_and_order(data):
    """Test mode has one item per (sample, view, crop), in that order."""
    samples, video_dir = data
    config = TransformConfig(input_size=32, short_side=32, test_crops=3)
    with pytest.warns(MissingClipWarning):
        dataset = FHPClipDataset(
            samples, video_dir, EvenViewSampler(8, 2), tf.test_transforms(config), train=False
        )
    assert len(dataset) == 3 * 2 * 3
    assert dataset.locate(7) == (1, 0, 1)
    item = dataset[7]
    assert (item["sample_id"], item["view"], item["crop"]) == ("2_199", 0, 1)
    assert dataset[4]["frame_indices"].tolist() == [3, 11, 18, 26, 33, 41, 48, 56]
    assert dataset[4]["view"] == 1 and dataset[4]["crop"] == 1


def test_train_mode_rejects_several_transforms(data):
    """Train mode takes one transform, not one per crop."""
    samples, video_dir = data
    with pytest.raises(ValueError, match="one transform"):
        FHPClipDataset(
            samples[:1],
            video_dir,
            TSNSampler(),
            tf.test_transforms(TransformConfig(test_crops=3)),
            train=True,
        )


def test_same_seed_and_epoch_same_item(data):
    """Items are a function of (seed, epoch, index): equal when those are, fresh otherwise."""
    first, second = train_dataset(data, seed=1), train_dataset(data, seed=1)
    a, b = first[0], second[0]
    assert torch.equal(a["video"], b["video"]) and torch.equal(a["target"], b["target"])
    first.set_epoch(1)
    c = first[0]
    assert not torch.equal(a["frame_indices"], c["frame_indices"])
    assert not torch.equal(a["video"], train_dataset(data, seed=2)[0]["video"])


def test_dataloader_workers_match_single_process(data):
    """A DataLoader with 2 workers yields the same batches as one without workers."""
    read_clip(data[1] / "1_99.mp4", num_frames=2)  # PyAV state that used to hang forked workers
    dataset = train_dataset(data, seed=3)
    dataset.set_epoch(2)
    batches = {}
    for workers in (0, 2):
        timeout = 60 if workers else 0  # fail, not hang, if a worker deadlocks
        loader = DataLoader(dataset, batch_size=2, num_workers=workers, timeout=timeout)
        batches[workers] = list(loader)
    assert len(batches[0]) == len(batches[2]) == 2
    for one, two in zip(batches[0], batches[2]):
        assert one["sample_id"] == two["sample_id"]
        for key in ("video", "target", "mask", "affine", "flipped", "frame_size", "frame_indices"):
            assert torch.equal(one[key], two[key]), key


def test_check_clips_reports_short_and_corrupt(tmp_path, data):
    """check_clips sorts bad clips into missing, short and corrupt, by sample id."""
    samples, _ = data
    make_clip(tmp_path / samples[0].clip_name, (48, 64))
    make_clip(tmp_path / samples[1].clip_name, (48, 64), frames=20)
    (tmp_path / samples[2].clip_name).write_bytes(b"not a video at all")
    report = check_clips(samples, tmp_path, clip_frames=60)
    assert report.missing == ("4_399",)
    assert report.short == ("2_199",) and "20 frames" in report.reasons["2_199"]
    assert report.corrupt == ("3_299",)
    assert report.bad == {"2_199", "3_299", "4_399"} and not report.ok
    assert "1 missing, 1 short, 1 corrupt" in report.summary()
