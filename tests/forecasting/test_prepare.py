"""Cutting the 60-frame FHP clips from canonical clips."""

from __future__ import annotations

import shutil

import numpy as np
import pytest

from forehand.forecasting.annotations import (
    annotation_document,
    keyframe_record,
    read_annotations,
    write_annotations,
)
from forehand.forecasting.fhp_format import CLIP_FRAMES
from forehand.forecasting.prepare import PrepareReport, prepare_clips
from forehand.forecasting.video import read_clip, write_clip


def _annotation_files(dataset):
    return [dataset.splits["train"], dataset.splits["val"], dataset.splits["test_unannotated"]]


def _samples_by_clip(dataset):
    by_clip: dict[str, list] = {}
    for path in _annotation_files(dataset):
        for sample in read_annotations(path).samples:
            by_clip.setdefault(sample.clip_uid, []).append(sample)
    return by_clip


@pytest.fixture(scope="module")
def prepared(synthetic_dataset, tmp_path_factory):
    """Every sample of the tiny dataset cut from its canonical clips."""
    out = tmp_path_factory.mktemp("prepared")
    report = prepare_clips(
        _annotation_files(synthetic_dataset), synthetic_dataset.clips_dir, out, progress=False
    )
    return out, report


def test_cuts_equal_the_generators_clips(synthetic_dataset, prepared):
    """Each cut equals the generator's own clip frame for frame, within codec tolerance."""
    out, report = prepared
    total = sum(synthetic_dataset.num_samples.values())
    assert (report.written, report.skipped_existing, report.failed) == (total, 0, {})
    for path in sorted(synthetic_dataset.cropped_dir.glob("*.mp4")):
        reference, cut = read_clip(path).astype(int), read_clip(out / path.name).astype(int)
        assert cut.shape == reference.shape
        per_frame = np.abs(cut - reference).reshape(CLIP_FRAMES, -1).mean(axis=1)
        assert per_frame.max() < 5.0  # encoded twice (canonical clip, then the cut) vs once


def test_bad_clips_are_reported_and_the_rest_written(synthetic_dataset, tmp_path):
    """Missing, corrupt and too-short canonical clips fail with reasons; the others are cut."""
    by_clip = _samples_by_clip(synthetic_dataset)
    missing, corrupt, short, *good = sorted(by_clip, key=lambda uid: -len(by_clip[uid]))
    clips = tmp_path / "clips"
    shutil.copytree(synthetic_dataset.clips_dir, clips)
    (clips / f"{missing}.mp4").unlink()
    (clips / f"{corrupt}.mp4").write_bytes(b"\x00\x00\x00\x18ftypmp42" + b"garbage" * 500)
    cut_at = max(s.pre45_clip_frame for s in by_clip[short]) - 1  # the last sample no longer fits
    write_clip(clips / f"{short}.mp4", read_clip(clips / f"{short}.mp4", num_frames=cut_at))
    out = tmp_path / "out"
    report = prepare_clips(_annotation_files(synthetic_dataset), clips, out, progress=False)

    fits = {s.sample_id for s in by_clip[short] if s.pre45_clip_frame <= cut_at}
    too_short = {s.sample_id for s in by_clip[short]} - fits
    unusable = {s.sample_id for uid in (missing, corrupt) for s in by_clip[uid]}
    assert too_short and set(report.failed) == unusable | too_short
    for sample in by_clip[missing]:
        assert "not found" in report.failed[sample.sample_id]
    for sample in by_clip[corrupt]:
        assert "cannot decode" in report.failed[sample.sample_id]
    for sample_id in too_short:
        assert f"has {cut_at} frames" in report.failed[sample_id]
    written = {path.stem for path in out.glob("*.mp4")}
    assert written == {s.sample_id for uid in good for s in by_clip[uid]} | fits
    assert report.written == len(written)
    assert str(len(report.failed)) + " failed" in report.summary()
    assert not list(out.glob(".*"))  # no temporary files left behind


def test_resume_skips_existing_outputs(synthetic_dataset, tmp_path):
    """A second run writes nothing and counts the existing clips; overwrite rewrites them."""
    files, clips = _annotation_files(synthetic_dataset)[:1], synthetic_dataset.clips_dir
    first = prepare_clips(files, clips, tmp_path, progress=False)
    assert first.written > 0 and not first.failed
    (tmp_path / next(iter(sorted(p.name for p in tmp_path.glob("*.mp4"))))).unlink()
    second = prepare_clips(files, clips, tmp_path, progress=False)
    assert (second.written, second.skipped_existing) == (1, first.written - 1)
    third = prepare_clips(files, clips, tmp_path, overwrite=True, progress=False)
    assert (third.written, third.skipped_existing) == (first.written, 0)


def test_a_sample_in_two_files_is_cut_once(synthetic_dataset, tmp_path):
    """train and a trainval file that repeats it give each sample once."""
    train = synthetic_dataset.splits["train"]
    report = prepare_clips([train, train], synthetic_dataset.clips_dir, tmp_path, progress=False)
    assert report.written == synthetic_dataset.num_samples["train"] == report.total


def test_worker_processes_give_the_same_clips(synthetic_dataset, prepared, tmp_path):
    """num_workers=2 writes the same set of clips with the same content."""
    out, _ = prepared
    files = _annotation_files(synthetic_dataset)[1:]  # val and test: a few clips
    report = prepare_clips(
        files, synthetic_dataset.clips_dir, tmp_path, num_workers=2, progress=False
    )
    assert report.written == len(list(tmp_path.glob("*.mp4"))) > 0 and not report.failed
    for path in tmp_path.glob("*.mp4"):
        assert np.array_equal(read_clip(path), read_clip(out / path.name))


def _single_sample_file(path, clip_uid: str, pre45_clip_frame: int, clip_id: int = 3):
    record = {"pre_45": keyframe_record(pre45_clip_frame + 1000, pre45_clip_frame, (5, 5))}
    clip = {"clip_id": clip_id, "clip_uid": clip_uid, "video_uid": "v", "frames": [record]}
    return write_annotations(path, annotation_document("train", [clip]))


def test_other_frame_rates_are_resampled_by_timestamp(tmp_path):
    """A 15 fps clip is cut at 30 fps (each source frame held twice) and reported."""
    levels = np.arange(50) * 5
    frames = np.repeat(levels[:, None, None, None], 32 * 48 * 3, axis=1).reshape(50, 32, 48, 3)
    write_clip(tmp_path / "clips" / "slow.mp4", frames.astype(np.uint8), fps=15)
    annotations = _single_sample_file(tmp_path / "a.json", "slow", pre45_clip_frame=80)
    report = prepare_clips(annotations, tmp_path / "clips", tmp_path / "out", progress=False)
    assert report.written == 1 and report.resampled == {"slow": 15.0}
    cut = read_clip(tmp_path / "out" / "3_1079.mp4").astype(int)
    expected = levels[(20 + np.arange(CLIP_FRAMES)) // 2]  # 30 fps frame j shows source j // 2
    levels_cut = cut.mean(axis=(1, 2, 3))
    assert np.abs(levels_cut - expected).max() < 3.0  # levels 5 apart: off by one would fail
    assert np.array_equal(levels_cut[0::2], levels_cut[1::2])
    assert "15 fps" in report.summary()


def test_a_window_before_the_clip_start_fails(synthetic_dataset, tmp_path):
    """A pre_45 fewer than 60 frames into its clip is a reported failure, not an error."""
    clip_uid = read_annotations(synthetic_dataset.splits["train"]).samples[0].clip_uid
    annotations = _single_sample_file(tmp_path / "a.json", clip_uid, pre45_clip_frame=30)
    report = prepare_clips(
        annotations, synthetic_dataset.clips_dir, tmp_path / "out", progress=False
    )
    assert report.written == 0 and "fewer than 60" in report.failed["3_1029"]


def test_summary_counts_everything():
    """The summary states the counts and lists failures, capped at max_failures."""
    report = PrepareReport(
        written=3, skipped_existing=2, failed={f"1_{i}": "gone" for i in range(5)}
    )
    text = report.summary(max_failures=2)
    assert text.splitlines()[0] == "10 samples: 3 written, 2 already there, 5 failed"
    assert "failed 1_0: gone" in text and "... and 3 more failures" in text
