"""The seeded synthetic FHP dataset generator."""

from __future__ import annotations

import json
import warnings
from dataclasses import replace

import numpy as np
import pytest

from forehand.forecasting.annotations import read_annotations
from forehand.forecasting.fhp_format import CLIP_FRAMES, KEYFRAMES, coordinate_index
from forehand.forecasting.synthetic import (
    SyntheticConfig,
    clip_record,
    generate_episodes,
    make_synthetic_dataset,
    open_synthetic_dataset,
    render_episode,
)
from forehand.forecasting.video import clip_info, read_clip

MIXED = SyntheticConfig(
    frame_size=((128, 96), (96, 64)), train_clips=1, val_clips=1, test_clips=0, episode_seconds=6.0
)


@pytest.fixture(scope="module")
def mixed_dataset(tmp_path_factory):
    """Two short clips of different frame sizes."""
    return make_synthetic_dataset(tmp_path_factory.mktemp("mixed"), MIXED, progress=False)


def _episodes(config):
    return {episode.clip_uid: episode for episode in generate_episodes(config)}


def test_annotations_read_back_unchanged(synthetic_dataset, synthetic_config):
    """Each file holds exactly the generator's records and reads without a warning."""
    episodes = generate_episodes(synthetic_config)
    expected = {
        "train": [clip_record(e) for e in episodes if e.split == "train"],
        "val": [clip_record(e) for e in episodes if e.split == "val"],
        "test_unannotated": [clip_record(e, False) for e in episodes if e.split == "test"],
    }
    for split, path in synthetic_dataset.splits.items():
        document = json.loads(path.read_text())
        assert list(document) == ["version", "date", "description", "manifest", "split", "clips"]
        assert document["clips"] == expected[split]
        with warnings.catch_warnings():
            warnings.simplefilter("error")
            annotations = read_annotations(path)
        assert len(annotations.samples) == synthetic_dataset.num_samples[split] > 0
    assert open_synthetic_dataset(synthetic_dataset.root) == synthetic_dataset
    assert synthetic_dataset.config == synthetic_config


def test_frame_records_keep_ego4d_key_order(synthetic_dataset):
    """Frame records list the eight action scalars, then the keyframes in FHP order."""
    record = json.loads(synthetic_dataset.splits["train"].read_text())["clips"][0]["frames"][0]
    scalars = ["action_start_sec", "action_end_sec", "action_start_frame", "action_end_frame"]
    scalars += [key.replace("action_", "action_clip_") for key in scalars]
    keys = list(record)
    assert keys[:8] == scalars
    assert keys[8:] == [k for k in KEYFRAMES if k in record]


def test_every_sample_has_its_clip(synthetic_dataset):
    """Every sample's cut clip exists and has 60 frames of its canonical clip's size."""
    for path in (*synthetic_dataset.splits.values(), synthetic_dataset.test_groundtruth):
        for sample in read_annotations(path).samples:
            height, width = synthetic_dataset.frame_sizes[sample.clip_uid]
            clip = synthetic_dataset.cropped_dir / sample.clip_name
            assert clip_info(clip) == (CLIP_FRAMES, height, width)
            canonical = synthetic_dataset.clips_dir / f"{sample.clip_uid}.mp4"
            assert clip_info(canonical)[1:] == (height, width)


def test_mixed_frame_sizes_are_kept(mixed_dataset):
    """With several frame sizes each clip and its samples keep the clip's own size."""
    sizes = set(mixed_dataset.frame_sizes.values())
    assert sizes == {(96, 128), (64, 96)}
    for split in ("train", "val"):
        for sample in read_annotations(mixed_dataset.splits[split]).samples:
            height, width = mixed_dataset.frame_sizes[sample.clip_uid]
            frames = read_clip(mixed_dataset.cropped_dir / sample.clip_name)
            assert frames.shape == (CLIP_FRAMES, height, width, 3)
            xs, ys = sample.target[0:20:2], sample.target[1:20:2]
            valid = sample.mask[0:20:2] > 0
            assert (xs[valid] <= width - 1).all() and (ys[valid] <= height - 1).all()


def test_keyframe_offsets_are_exact(synthetic_dataset):
    """pre_30/pre_15/pre_frame are pre_45 + 15/30/45, contact 0-30 after pre_frame, and the
    video frame is the clip frame plus one offset per clip."""
    for split in ("train", "val", "test_unannotated"):
        document = json.loads(synthetic_dataset.splits[split].read_text())
        for clip in document["clips"]:
            offsets = set()
            for record in clip["frames"]:
                pre45 = record["pre_45"]["frame"]
                for name, offset in zip(KEYFRAMES[1:4], (15, 30, 45)):
                    assert record[name]["frame"] == pre45 + offset
                if "contact_frame" in record:
                    assert 0 <= record["contact_frame"]["frame"] - pre45 - 45 <= 30
                    assert record["action_end_frame"] == record["contact_frame"]["frame"]
                assert record["pre_45"]["clip_frame"] >= CLIP_FRAMES
                assert record["action_start_frame"] == pre45
                assert record["action_clip_start_frame"] == record["pre_45"]["clip_frame"]
                assert record["action_start_sec"] == pytest.approx(pre45 / 30)
                offsets |= {
                    record[k]["frame"] - record[k]["clip_frame"] for k in record if k in KEYFRAMES
                }
            assert len(offsets) == 1


def test_test_file_is_unannotated_and_groundtruth_matches(synthetic_dataset):
    """The test file has no boxes and no contact_frame; the ground-truth file has the same ids."""
    document = json.loads(synthetic_dataset.splits["test_unannotated"].read_text())
    for clip in document["clips"]:
        for record in clip["frames"]:
            assert "contact_frame" not in record
            assert all("boxes" not in record[k] for k in KEYFRAMES[:4])
    test = read_annotations(synthetic_dataset.splits["test_unannotated"])
    truth = read_annotations(synthetic_dataset.test_groundtruth)
    assert not test.annotated and truth.annotated
    assert [s.sample_id for s in test.samples] == [s.sample_id for s in truth.samples]


def test_positions_equal_the_ground_truth(synthetic_dataset, synthetic_config):
    """Annotated hand positions are the generator's hand centres at the keyframes; masked
    entries are hands out of view (or a dropped contact_frame)."""
    episodes = _episodes(synthetic_config)
    for path in (synthetic_dataset.splits["train"], synthetic_dataset.test_groundtruth):
        for sample in read_annotations(path).samples:
            episode = episodes[sample.clip_uid]
            spec = next(s for s in episode.samples if s.sample_id == sample.sample_id)
            assert sample.pre45_clip_frame == spec.pre45
            for k, frame in enumerate(spec.keyframes):
                for hand in (0, 1):
                    ix = coordinate_index(k, hand, 0)
                    if sample.mask[ix]:
                        expected = episode.hand_xy[frame, hand].astype(np.float32)
                        assert np.array_equal(sample.target[ix : ix + 2], expected)
                    else:
                        assert not episode.visible[frame, hand] or (k == 4 and not spec.contact_key)
            if spec.contact_key:
                assert sample.contact_delay == spec.contact - spec.pre45


def test_cut_clips_are_the_observed_frames(synthetic_dataset, synthetic_config):
    """A sample's clip is the 60 rendered frames before pre_45, within codec tolerance."""
    episode = next(e for e in generate_episodes(synthetic_config) if e.samples)
    frames = render_episode(episode)
    for spec in episode.samples[:2]:
        clip = read_clip(synthetic_dataset.cropped_dir / f"{spec.sample_id}.mp4")
        observed = frames[spec.pre45 - CLIP_FRAMES : spec.pre45].astype(int)
        assert np.abs(clip.astype(int) - observed).mean() < 4.0


def test_same_seed_same_dataset(synthetic_config):
    """The same seed gives the same episodes, records and pixels; another seed does not."""
    first, second = generate_episodes(synthetic_config), generate_episodes(synthetic_config)
    assert [clip_record(e) for e in first] == [clip_record(e) for e in second]
    assert np.array_equal(render_episode(first[0]), render_episode(second[0]))
    other = generate_episodes(replace(synthetic_config, seed=synthetic_config.seed + 1))
    assert [clip_record(e) for e in other] != [clip_record(e) for e in first]


def test_ids_are_unique_and_clips_share_videos(synthetic_config):
    """clip_uids and clip_ids are unique, clip_uids are uuids, clips come in pairs per video."""
    episodes = generate_episodes(synthetic_config)
    assert (
        len({e.clip_uid for e in episodes}) == len({e.clip_id for e in episodes}) == len(episodes)
    )
    assert all(len(e.clip_uid) == 36 and e.clip_uid.count("-") == 4 for e in episodes)
    videos = [e.video_uid for e in episodes if e.split == "train"]
    assert videos[0] == videos[1] != videos[2]
    a, b = (e for e in episodes if e.video_uid == videos[0])
    assert b.frame_offset >= a.frame_offset + a.num_frames  # later part of the same video


def test_contacts_reach_the_workpiece_and_the_cue_is_seen():
    """At each contact the hand is on its workpiece, and its cue is lit within the observed
    window for nearly every sample (what makes the future predictable)."""
    episodes = generate_episodes(SyntheticConfig(train_clips=20, val_clips=0, test_clips=0))
    seen = total = 0
    for episode in episodes:
        for contact in episode.contacts:
            distance = (
                episode.hand_xy[contact.frame, contact.hand] - episode.scene.targets[contact.target]
            )
            assert np.hypot(*distance) < 0.1 * episode.scene.height
        for spec in episode.samples:
            cue = next(c for c in episode.cues if c.hand == spec.hand and c.stop == spec.contact)
            seen += cue.start < spec.pre45 and cue.stop > spec.pre45 - CLIP_FRAMES
            total += 1
    assert total > 60 and seen / total > 0.95


def test_missing_hands_are_written_all_three_ways():
    """Missing hands appear absent from boxes, as keyframes without boxes and as absent keys."""
    config = SyntheticConfig(train_clips=60, val_clips=0, test_clips=0, seed=3)
    ways = {"absent from boxes": 0, "no boxes": 0, "no key": 0}
    for episode in generate_episodes(config):
        for record in clip_record(episode)["frames"]:
            for name in KEYFRAMES:
                if name not in record:
                    ways["no key"] += 1
                elif "boxes" not in record[name]:
                    ways["no boxes"] += 1
                elif len(record[name]["boxes"]) < 2:
                    ways["absent from boxes"] += 1
    assert all(count > 0 for count in ways.values()), ways


def test_refuses_to_overwrite(synthetic_dataset, tmp_path):
    """A root that holds a dataset is refused unless overwrite=True, which replaces it."""
    with pytest.raises(FileExistsError, match="overwrite"):
        make_synthetic_dataset(synthetic_dataset.root, progress=False)
    config = replace(MIXED, val_clips=0, episode_seconds=8.0)
    first = make_synthetic_dataset(tmp_path, config, progress=False)
    old_clips = set(first.cropped_dir.iterdir())
    config = replace(config, seed=11)
    again = make_synthetic_dataset(tmp_path, config, overwrite=True, progress=False)
    assert again.config == config
    new_clips = set(again.cropped_dir.iterdir())
    assert new_clips and not new_clips & old_clips  # the old dataset's clips are gone
    samples = read_annotations(again.splits["train"]).samples
    assert {p.stem for p in new_clips} == {s.sample_id for s in samples}


@pytest.mark.parametrize(
    "change, field",
    [
        (dict(frame_size=(127, 96)), "frame_size"),
        (dict(frame_size="big"), "frame_size"),
        (dict(train_clips=-1), "train_clips"),
        (dict(num_targets=0), "num_targets"),
        (dict(episode_seconds=3.0), "episode_seconds"),
        (dict(leave_probability=1.5), "leave_probability"),
        (dict(reach_seconds=(1.5, 0.6)), "reach_seconds"),
        (dict(train_clips=0, val_clips=0, test_clips=0), "train_clips"),
    ],
)
def test_config_errors_name_the_field(change, field):
    """Invalid settings raise ValueError naming the field."""
    with pytest.raises(ValueError, match=field):
        SyntheticConfig(**change)


def test_config_round_trips_through_a_dict_and_toml(tmp_path):
    """to_dict/from_dict and from_toml give back the same settings; unknown keys are refused."""
    config = SyntheticConfig(frame_size=((128, 96), (96, 96)), seed=5)
    assert SyntheticConfig.from_dict(json.loads(json.dumps(config.to_dict()))) == config
    path = tmp_path / "synthetic.toml"
    path.write_text("[synthetic]\nframe_size = [[128, 96], [96, 96]]\nseed = 5\n")
    assert SyntheticConfig.from_toml(path) == config
    with pytest.raises(ValueError, match="unknown"):
        SyntheticConfig.from_dict({"colour": "red"})
