"""Tests of the shift export: the video forecaster's training data from the shifts' own frames."""

import json

import numpy as np
import pytest

from forehand.forecasting.evaluate import split_annotations
from forehand.forecasting.fhp_format import (
    CONTACT_DELAY_INDEX,
    KEYFRAME_OFFSETS_FRAMES,
    coordinate_index,
)
from forehand.forecasting.video import read_clip
from forehand.hrc.scenario.shift_export import (
    ShiftExportConfig,
    export_shifts,
    forecaster_cell,
    load_shift,
    next_arrival,
    robot_of,
    seed_splits,
    view_offsets,
)

CONFIG = ShiftExportConfig(units=1)
DEV, HELDOUT = (3, 4), (1000003,)


def shade(frame: int) -> int:
    """The fake renderer's grey level of shift frame ``frame`` (neighbours differ)."""
    return 40 + 40 * (frame % 5)


def fake_render(cell, worker, arm_path, warm, frames):
    assert len(arm_path) > 0 and all(len(q) == 6 for q in arm_path)
    out = np.empty((len(frames), cell.camera.height, cell.camera.width, 3), dtype=np.uint8)
    for i, g in enumerate(frames):
        out[i] = shade(int(g))
    return out


@pytest.fixture(scope="module")
def exported(tmp_path_factory):
    out = tmp_path_factory.mktemp("shift_export")
    report = export_shifts(out, DEV, HELDOUT, CONFIG, progress=False, render=fake_render)
    return out, report


@pytest.fixture(scope="module")
def rerun():
    """Shift 3 run again on its own, without the exporter (its truth to label against)."""
    from forehand.hrc.scenario.shift import ShiftConfig, run_shift

    planner, mode = robot_of(3, CONFIG)
    run = run_shift(forecaster_cell(3), 3, planner, ShiftConfig(units=CONFIG.units),
                    safety_mode=mode)  # fmt: skip
    return run


def test_splits_by_seed(exported):
    out, report = exported
    assert seed_splits(DEV, HELDOUT, CONFIG.val_fraction) == {3: "train", 4: "val",
                                                              1000003: "test"}  # fmt: skip
    assert report.made == 3 and report.samples["train"] > 0 and report.samples["val"] > 0
    test = split_annotations(out / "loop", "test")
    assert {s.sample_id.split("_")[0] for s in test.samples} == {"1000003"}
    with pytest.raises(ValueError, match="both dev and held-out"):
        seed_splits((1, 2), (2,), 0.15)


def test_labels_are_the_shifts_own_future_at_the_key_times(exported, rerun):
    out, _ = exported
    cell = forecaster_cell(3)
    camera = cell.make_camera()
    history = np.array(rerun.worker.history, dtype=np.float64).reshape(-1, 2, 3)
    np.testing.assert_array_equal(load_shift(out / "shifts" / "shift_3.npz")["history"], history)
    arrivals = np.array(sorted(r.arrive for r in rerun.worker.steps
                              if 0 <= r.arrive < len(history)))
    warm = int(round(rerun.warmup * rerun.worker.fps))
    samples = split_annotations(out / "loop", "train").samples
    assert len(samples) > 10
    contacts = 0
    for s in samples:
        pre45 = int(s.sample_id.split("_")[1]) + 1
        # the window is the one the loop's forecaster reads at a planning instant
        assert (pre45 - 1 - warm) % CONFIG.stride == 0 and pre45 - 60 >= 0
        for k, offset in enumerate(KEYFRAME_OFFSETS_FRAMES):
            for hand in (0, 1):
                i = coordinate_index(k, hand, 0)
                point = history[pre45 + offset, hand]
                px = camera.project(point)
                seen = np.isfinite(point).all() and bool(camera.in_image(px))
                assert s.mask[i] == s.mask[i + 1] == float(seen), (s.sample_id, k, hand)
                if seen:
                    np.testing.assert_array_equal(s.target[i : i + 2], px.astype(s.target.dtype))
        contact = next_arrival(arrivals, pre45, CONFIG.loop_horizon)
        if s.mask[CONTACT_DELAY_INDEX]:
            contacts += 1
            assert contact is not None and s.target[CONTACT_DELAY_INDEX] == contact - pre45
            for hand in (0, 1):  # the contact key frame's hands: the truth at the arrival
                i = coordinate_index(4, hand, 0)
                if s.mask[i]:
                    np.testing.assert_array_equal(
                        s.target[i : i + 2],
                        camera.project(history[contact, hand]).astype(s.target.dtype))
        elif contact is not None:  # a contact with no hand in view leaves the key without boxes
            point = history[contact]
            assert not (np.isfinite(point).all(-1) & camera.in_image(camera.project(point))).any()
    assert contacts > 0


def test_clips_hold_the_frames_the_loop_samples(exported):
    out, _ = exported
    views = view_offsets(CONFIG)
    assert len(views) == 16 and views[0] == 0
    for s in split_annotations(out / "loop", "train").samples[::7]:
        pre45 = int(s.sample_id.split("_")[1]) + 1
        clip = read_clip(out / "loop" / "cropped_videos_ant" / f"{s.sample_id}.mp4")
        assert clip.shape == (60, 120, 160, 3)
        for offset in views:
            expected = shade(pre45 - 60 + int(offset))
            assert abs(float(clip[offset].mean()) - expected) < 4, (s.sample_id, offset)


def test_a_folder_of_other_settings_is_refused_and_a_finished_one_reused(exported, tmp_path):
    out, _ = exported
    again = export_shifts(out, DEV, HELDOUT, CONFIG, progress=False, render=fake_render)
    assert again.made == 0 and again.frames_rendered == 0
    with pytest.raises(FileExistsError, match="other settings"):
        export_shifts(out, DEV, HELDOUT, ShiftExportConfig(units=2), progress=False,
                      render=fake_render)  # fmt: skip
    config = json.loads((out / "shift_export_config.json").read_text())
    assert config["units"] == 1


def test_next_arrival_within_the_horizon():
    arrivals = np.array([10, 50, 200])
    assert next_arrival(arrivals, 10, 90) == 10
    assert next_arrival(arrivals, 11, 90) == 50
    assert next_arrival(arrivals, 51, 90) is None
    assert next_arrival(arrivals, 201, 90) is None
