"""Reading and writing Ego4D FHP annotation files."""

from __future__ import annotations

import copy
import json
import warnings

import numpy as np
import pytest

from forehand.forecasting.annotations import (
    FHPFormatError,
    FHPFormatWarning,
    annotation_document,
    keyframe_record,
    parse_annotations,
    read_annotations,
    write_annotations,
)
from forehand.forecasting.fhp_format import CONTACT_DELAY_INDEX, KEYFRAMES, coordinate_index

UID = "4a4f2c0e-1b0c-4d59-9c3e-6f1f6a3f6b11"
VIDEO = "b7d0c2e1-5a4d-4e2b-8f0e-2d6c1a9e7f22"


def _record(pre45: int = 100, contact_delay: int = 60, **overrides) -> dict:
    """A frame record with both hands in every keyframe; ``overrides`` replace keyframes."""
    frames = (pre45, pre45 + 15, pre45 + 30, pre45 + 45, pre45 + contact_delay)
    record = {"action_start_frame": pre45, "action_end_frame": pre45 + contact_delay}
    for k, (name, frame) in enumerate(zip(KEYFRAMES, frames)):
        record[name] = keyframe_record(
            frame, frame - 50, (10.0 + k, 20.0 + k), (30.0 + k, 40.0 + k)
        )
    for name, value in overrides.items():
        if value is None:
            del record[name]
        else:
            record[name] = value
    return record


def _document(*records: dict, clip_id: int = 7) -> dict:
    clip = {"clip_id": clip_id, "clip_uid": UID, "video_uid": VIDEO, "frames": list(records)}
    return annotation_document("train", [clip])


def _sample(record: dict):
    return parse_annotations(_document(record)).samples[0]


def _hand_mask(sample, keyframe: int, hand: int) -> tuple[np.ndarray, np.ndarray]:
    ix = coordinate_index(keyframe, hand, 0)
    return sample.target[ix : ix + 2], sample.mask[ix : ix + 2]


def test_full_record_gives_all_targets():
    """A record with both hands everywhere has all 21 masks 1 and the positions in order."""
    sample = _sample(_record())
    assert sample.mask.tolist() == [1.0] * 21
    assert sample.target[:4].tolist() == [10.0, 20.0, 30.0, 40.0]
    target, _ = _hand_mask(sample, 4, 1)
    assert target.tolist() == [34.0, 44.0]
    assert sample.target.dtype == np.float32 and sample.target.shape == (21,)


def test_hand_absent_from_boxes_is_missing():
    """A hand absent from ``boxes`` has target 0 and mask 0; the other hand is kept."""
    sample = _sample(_record(pre_30=keyframe_record(115, 65, left=(1.0, 2.0))))
    target, mask = _hand_mask(sample, 1, 1)
    assert target.tolist() == [0.0, 0.0] and mask.tolist() == [0.0, 0.0]
    assert _hand_mask(sample, 1, 0)[0].tolist() == [1.0, 2.0]


def test_keyframe_without_boxes_is_missing():
    """A keyframe object with no ``boxes`` (and one with an empty list) masks both hands."""
    for boxes_when_empty in (False, True):
        keyframe = keyframe_record(130, 80, boxes_when_empty=boxes_when_empty)
        assert ("boxes" in keyframe) == boxes_when_empty
        sample = _sample(_record(pre_15=keyframe))
        for hand in (0, 1):
            target, mask = _hand_mask(sample, 2, hand)
            assert target.tolist() == [0.0, 0.0] and mask.tolist() == [0.0, 0.0]


def test_absent_keyframe_is_missing():
    """An absent ``contact_frame`` key masks both contact hands and the contact delay."""
    sample = _sample(_record(contact_frame=None))
    assert sample.mask[16:].tolist() == [0.0] * 5
    assert sample.target[16:].tolist() == [0.0] * 5
    assert sample.contact_delay is None
    assert sample.mask[:16].all()


def test_same_hand_twice_keeps_the_last():
    """If ``boxes`` names a hand twice, the last position wins."""
    keyframe = {
        "frame": 145,
        "clip_frame": 95,
        "boxes": [{"left_hand": [1.0, 2.0]}, {"right_hand": [5.0, 6.0]}, {"left_hand": [3.0, 4.0]}],
    }
    sample = _sample(_record(pre_frame=keyframe))
    assert _hand_mask(sample, 3, 0)[0].tolist() == [3.0, 4.0]
    assert _hand_mask(sample, 3, 1)[0].tolist() == [5.0, 6.0]


def test_contact_delay_is_frames_from_pre45_to_contact():
    """Entry 20 is contact.frame - pre_45.frame, masked only when contact_frame has boxes."""
    sample = _sample(_record(pre45=200, contact_delay=67))
    assert sample.target[CONTACT_DELAY_INDEX] == 67 and sample.mask[CONTACT_DELAY_INDEX] == 1
    assert sample.contact_delay == 67.0
    no_boxes = _sample(_record(pre45=200, contact_frame=keyframe_record(267, 217)))
    assert no_boxes.mask[CONTACT_DELAY_INDEX] == 0 and no_boxes.target[CONTACT_DELAY_INDEX] == 0


def test_sample_id_is_clip_id_and_pre45_minus_one():
    """The sample id is "<clip_id>_<pre_45.frame - 1>" and names the clip file."""
    document = _document(_record(pre45=24026), clip_id=611)
    sample = parse_annotations(document).samples[0]
    assert sample.sample_id == "611_24025"
    assert sample.clip_name == "611_24025.mp4"
    assert sample.pre45_frame == 24026 and sample.pre45_clip_frame == 24026 - 50
    assert (sample.clip_id, sample.clip_uid, sample.video_uid) == (611, UID, VIDEO)


def test_unannotated_test_file_reads_with_all_masks_zero():
    """A test-file record (no boxes, no contact_frame) reads with every mask 0."""
    record = {
        name: {"frame": 100 + 15 * k, "clip_frame": 15 * k} for k, name in enumerate(KEYFRAMES[:4])
    }
    annotations = parse_annotations(_document(record))
    sample = annotations.samples[0]
    assert not sample.mask.any() and not sample.target.any()
    assert not annotations.annotated
    assert parse_annotations(_document(_record())).annotated


def test_top_level_key_order_warns():
    """Top-level keys out of Ego4D's order give an FHPFormatWarning but still read."""
    document = _document(_record())
    reordered = {"clips": document["clips"], **{k: v for k, v in document.items() if k != "clips"}}
    with pytest.warns(FHPFormatWarning, match="order"):
        annotations = parse_annotations(reordered)
    assert len(annotations.samples) == 1
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        parse_annotations(document)  # the right order does not warn


# fmt: off
@pytest.mark.parametrize(
    "change, field",
    [
        (lambda d: d["clips"][0].update(clip_id="7"), "clips[0].clip_id"),
        (lambda d: d["clips"][0].update(clip_uid=5), "clips[0].clip_uid"),
        (lambda d: d["clips"][0].update(frames={}), "clips[0].frames"),
        (lambda d: d["clips"][0]["frames"][0]["pre_30"].update(frame=1.5), "pre_30.frame"),
        (lambda d: d["clips"][0]["frames"][0]["pre_15"].update(boxes={}), "pre_15.boxes"),
        (lambda d: d["clips"][0]["frames"][0].pop("pre_45"), "pre_45"),
        (lambda d: d["clips"][0]["frames"][0]["pre_frame"]["boxes"][0].update(left_hand=[1, 2, 3]), "pre_frame.boxes[0].left_hand"),
        (lambda d: d["clips"][0]["frames"][0]["pre_frame"]["boxes"][0].update(left_hand=["1", 2]), "pre_frame.boxes[0].left_hand"),
        (lambda d: d["clips"][0]["frames"][0]["pre_30"]["boxes"].append({"head": [1, 2]}), "pre_30.boxes[2]"),
        (lambda d: d["clips"][0]["frames"][0]["contact_frame"].pop("clip_frame"), "contact_frame"),
    ],
)
# fmt: on
def test_malformed_fields_are_named(change, field):
    """Wrong types, a missing pre_45, bad boxes and bad hand keys raise naming the field."""
    document = _document(_record())
    change(document)
    with pytest.raises(FHPFormatError) as error:
        parse_annotations(document, "fho_hands_train.json")
    assert field in str(error.value) and "fho_hands_train.json" in str(error.value)


def test_duplicate_sample_ids_are_an_error():
    """Two records with the same clip and pre_45 frame raise naming both places."""
    document = _document(_record(pre45=300), _record(pre45=300))
    with pytest.raises(FHPFormatError, match=r"7_299.*clips\[0\]\.frames\[0\]"):
        parse_annotations(document)


def test_invalid_json_names_the_line(tmp_path):
    """A file that is not JSON raises FHPFormatError with the file and line number."""
    path = tmp_path / "fho_hands_train.json"
    path.write_text('{\n  "version": "v1",\n  "clips": [,]\n}\n')
    with pytest.raises(FHPFormatError, match=r"fho_hands_train\.json: line 3"):
        read_annotations(path)


def test_missing_file_is_named(tmp_path):
    """Reading a file that does not exist raises FileNotFoundError naming it."""
    with pytest.raises(FileNotFoundError, match="nothere.json"):
        read_annotations(tmp_path / "nothere.json")


def test_write_read_round_trip(tmp_path):
    """A written document reads back to the same samples, header and key order."""
    document = _document(_record(pre45=100), _record(pre45=400, contact_frame=None))
    path = write_annotations(tmp_path / "a" / "fho_hands_train.json", copy.deepcopy(document))
    assert json.loads(path.read_text()) == document
    assert list(json.loads(path.read_text())) == list(document)
    back, direct = read_annotations(path), parse_annotations(document)
    assert back.header == direct.header and back.split == "train"
    assert [s.sample_id for s in back.samples] == ["7_99", "7_399"]
    for a, b in zip(back.samples, direct.samples):
        assert np.array_equal(a.target, b.target) and np.array_equal(a.mask, b.mask)
    assert set(back.by_id()) == {"7_99", "7_399"}
    assert not list(tmp_path.glob("a/.*.tmp"))  # no temporary file left behind


def test_write_refuses_to_overwrite(tmp_path):
    """write_annotations refuses an existing file unless overwrite=True."""
    path = write_annotations(tmp_path / "fho_hands_val.json", _document(_record()))
    with pytest.raises(FileExistsError, match="overwrite"):
        write_annotations(path, _document(_record(pre45=500)))
    assert read_annotations(path).samples[0].pre45_frame == 100
    write_annotations(path, _document(_record(pre45=500)), overwrite=True)
    assert read_annotations(path).samples[0].pre45_frame == 500


def test_write_refuses_an_unreadable_document(tmp_path):
    """write_annotations validates first and leaves no file when the document is malformed."""
    document = _document(_record())
    del document["clips"][0]["frames"][0]["pre_45"]
    with pytest.raises(FHPFormatError):
        write_annotations(tmp_path / "bad.json", document)
    assert not list(tmp_path.iterdir())


def test_binary_file_is_a_format_error(tmp_path):
    """A file that is not UTF-8 text raises FHPFormatError naming it."""
    path = tmp_path / "fho_hands_val.json"
    path.write_bytes(b'{"clips": "\xff\xfe"}')
    with pytest.raises(FHPFormatError, match=r"fho_hands_val\.json: not UTF-8"):
        read_annotations(path)
