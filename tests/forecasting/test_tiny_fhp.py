"""The tiny FHP datasets the forecasting tests run on are exact Ego4D FHP files."""

from __future__ import annotations

import json
import warnings

import numpy as np
from tiny_fhp import make_clips, render

from forehand.forecasting.annotations import read_annotations
from forehand.forecasting.fhp_format import CLIP_FRAMES, KEYFRAMES, TOP_LEVEL_KEYS, coordinate_index
from forehand.forecasting.video import clip_info, read_clip


def test_files_hold_the_generators_records_and_read_without_warnings(synthetic_dataset):
    dataset = synthetic_dataset
    for key, path in (*dataset.splits.items(), ("test", dataset.test_groundtruth)):
        document = json.loads(path.read_text())
        assert tuple(document) == TOP_LEVEL_KEYS and document["split"] == key
        split, annotated = key.removesuffix("_unannotated"), key != "test_unannotated"
        expected = [c.record(annotated) for c in dataset.clips if c.split == split]
        assert document["clips"] == expected
        with warnings.catch_warnings():
            warnings.simplefilter("error")
            annotations = read_annotations(path)
        assert annotations.annotated == annotated
        assert (
            len(annotations.samples)
            == dataset.num_samples.get(key, dataset.num_samples["test_unannotated"])
            > 0
        )
    test, truth = (
        read_annotations(p) for p in (dataset.splits["test_unannotated"], dataset.test_groundtruth)
    )
    assert [s.sample_id for s in test.samples] == [s.sample_id for s in truth.samples]


def test_targets_are_the_hands_at_the_keyframes(synthetic_dataset):
    """Keyframes follow the FHP timing; a target is the hand's centre, masked when out of view
    (or when the contact_frame key was dropped); the contact delay is known where a hand is."""
    clips = {c.clip_uid: c for c in synthetic_dataset.clips}
    for sample in read_annotations(synthetic_dataset.splits["train"]).samples:
        clip = clips[sample.clip_uid]
        spec = next(s for s in clip.samples if s.sample_id == sample.sample_id)
        assert sample.pre45_clip_frame == spec.pre45 >= CLIP_FRAMES
        assert sample.pre45_frame == spec.pre45 + clip.frame_offset
        assert 45 <= spec.contact - spec.pre45 <= 75
        for k, frame in enumerate(spec.keyframes):
            for hand in (0, 1):
                ix = coordinate_index(k, hand, 0)
                if sample.mask[ix]:
                    assert np.array_equal(
                        sample.target[ix : ix + 2], clip.hands[frame, hand].astype(np.float32)
                    )
                else:
                    assert not clip.visible[frame, hand] or (k == 4 and not spec.contact_key)
        seen = spec.contact_key and clip.visible[spec.contact].any()  # a delay needs a hand there
        assert sample.contact_delay == (spec.contact - spec.pre45 if seen else None)


def test_missing_hands_are_written_all_three_ways(synthetic_dataset):
    """Absent from boxes, keyframes without boxes or with empty boxes, and no contact_frame."""
    ways = {"absent from boxes": 0, "no boxes": 0, "empty boxes": 0, "no key": 0}
    for clip in synthetic_dataset.clips:
        for record in clip.record()["frames"]:
            for name in KEYFRAMES:
                if name not in record:
                    ways["no key"] += 1
                elif "boxes" not in record[name]:
                    ways["no boxes"] += 1
                elif not record[name]["boxes"]:
                    ways["empty boxes"] += 1
                elif len(record[name]["boxes"]) < 2:
                    ways["absent from boxes"] += 1
    assert all(count > 0 for count in ways.values()), ways


def test_clips_are_the_rendered_frames(synthetic_dataset):
    """Each canonical clip has all its frames; each sample's clip is the 60 frames before
    pre_45, within codec tolerance."""
    for clip in synthetic_dataset.clips[:2]:
        frames = render(clip).astype(int)
        assert clip_info(synthetic_dataset.clips_dir / f"{clip.clip_uid}.mp4") == (
            len(frames),
            96,
            128,
        )
        for spec in clip.samples:
            cut = read_clip(synthetic_dataset.cropped_dir / f"{spec.sample_id}.mp4").astype(int)
            assert np.abs(cut - frames[spec.pre45 - CLIP_FRAMES : spec.pre45]).mean() < 3.0


def test_same_seed_same_clips(tiny_clips):
    again, other = make_clips(seed=7), make_clips(seed=8)
    assert [c.record() for c in again] == [c.record() for c in tiny_clips]
    assert np.array_equal(render(again[0]), render(tiny_clips[0]))
    assert [c.record() for c in other] != [c.record() for c in tiny_clips]
    uids = [c.clip_uid for c in tiny_clips] + [c.video_uid for c in tiny_clips]
    assert len(set(uids)) == len(uids) and len({c.clip_id for c in tiny_clips}) == len(tiny_clips)
