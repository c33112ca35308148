"""Tests of the simulated FHP export."""

import importlib.util
import json

import numpy as np
import pytest

from forehand.forecasting.annotations import read_annotations
from forehand.forecasting.fhp_format import KEYFRAME_OFFSETS_FRAMES, KEYFRAMES, coordinate_index
from forehand.forecasting.video import read_clip
from forehand.hrc.cell.camera import Camera, CameraConfig
from forehand.hrc.sim.episode import load_episode, visible
from forehand.hrc.sim.export import ExportConfig, export_fhp, split_episodes

SPLITS = ("train", "val", "test_unannotated")


class FakeScene:
    """Stands in for SimScene: paints a frame whose colour follows the left hand's x."""

    def __init__(self, workcell, appearance):
        self.size = (workcell.camera.height, workcell.camera.width, 3)
        self.left = None

    def set_robot(self, q):
        assert len(q) == 6

    def set_hands(self, left, right):
        self.left = left

    def set_cue(self, lit):
        assert all(v in (-1, 0, 1) for v in lit)

    def render(self, camera="overhead"):
        value = 0 if self.left is None else int(128 + 300 * self.left.position[0]) % 256
        return np.full(self.size, value, dtype=np.uint8)


def _small(**changes) -> ExportConfig:
    values = dict(width=160, height=120, episode_seconds=6.0, loop_stride=20, robot="home")
    values.update(changes)
    return ExportConfig(**values)


@pytest.fixture(scope="module")
def fake_dataset(tmp_path_factory):
    out = tmp_path_factory.mktemp("fake")
    report = export_fhp(out, 3, seed=2, config=_small(), progress=False, scene_factory=FakeScene)
    return out, report


def _check_pixels(out, root):
    """Every annotated hand equals Camera.project of the ground-truth palm, visible or masked."""
    cameras = json.loads((out / "cameras.json").read_text())
    uids = {info["clip_id"]: uid for uid, info in cameras.items()}
    checked = 0
    for split in ("train", "val"):
        annotations = read_annotations(root / "annotations" / f"fho_hands_{split}.json")
        for sample in annotations.samples:
            uid = uids[sample.clip_id]
            camera = Camera(CameraConfig(**cameras[uid]["camera"]))
            episode = load_episode(out / "episodes" / f"{uid}.npz")
            uv, seen = camera.project(episode.positions), visible(episode, camera)
            clip_frames = [sample.pre45_clip_frame + o for o in KEYFRAME_OFFSETS_FRAMES]
            for k, frame in enumerate(clip_frames):
                for hand in (0, 1):
                    ix = coordinate_index(k, hand, 0)
                    assert sample.mask[ix] == float(seen[frame, hand])
                    if seen[frame, hand]:
                        np.testing.assert_allclose(sample.target[ix : ix + 2], uv[frame, hand],
                                                   rtol=1e-6)  # fmt: skip
                        checked += 1
    return checked


def test_fake_export_reads_back_as_fhp(fake_dataset):
    """Split files parse unchanged, clips have 60 frames, the test file has no boxes."""
    out, report = fake_dataset
    assert report.episodes == 3 and report.frames_rendered == 3 * 180
    for root, counts in ((out, report.samples), (out / "loop", report.loop_samples)):
        for split in SPLITS:
            annotations = read_annotations(root / "annotations" / f"fho_hands_{split}.json")
            assert len(annotations.samples) == counts[split]
            assert annotations.header["split"] == split
            for sample in annotations.samples:
                assert (root / "cropped_videos_ant" / sample.clip_name).is_file()
        test = read_annotations(root / "annotations" / "fho_hands_test_unannotated.json")
        truth = read_annotations(root / "annotations" / "fho_hands_test_groundtruth.json")
        assert not test.annotated and [s.sample_id for s in test.samples] == [
            s.sample_id for s in truth.samples
        ]
        raw = json.loads((root / "annotations" / "fho_hands_test_unannotated.json").read_text())
        for record in (f for clip in raw["clips"] for f in clip["frames"]):
            assert "contact_frame" not in record
            assert all("boxes" not in record[k] for k in KEYFRAMES[:4])
    assert report.loop_samples["test_unannotated"] > 0 and sum(report.samples.values()) > 0
    for root in (out, out / "loop"):
        samples = read_annotations(root / "annotations" / "fho_hands_train.json").samples
        for sample in samples[:2]:
            clip = read_clip(root / "cropped_videos_ant" / sample.clip_name)
            assert clip.shape == (60, 120, 160, 3)


def test_fake_export_pixels_are_camera_projections(fake_dataset):
    """Annotation pixels are the jittered camera's projections of the saved palm centres."""
    out, _ = fake_dataset
    assert _check_pixels(out, out) > 0 and _check_pixels(out, out / "loop") > 0
    cameras = json.loads((out / "cameras.json").read_text())
    positions = {tuple(c["camera"]["position"]) for c in cameras.values()}
    assert len(positions) == 3  # each episode has its own jittered camera


def test_contact_samples_follow_ego4d_timing(fake_dataset):
    """Contact samples: contact 45..75 frames after pre_45; loop samples: next contact."""
    out, _ = fake_dataset
    for split in ("train", "val"):
        for sample in read_annotations(out / "annotations" / f"fho_hands_{split}.json").samples:
            if sample.contact_delay is not None:
                assert 45 <= sample.contact_delay <= 75
    cameras = json.loads((out / "cameras.json").read_text())
    uids = {info["clip_id"]: uid for uid, info in cameras.items()}
    horizon = ExportConfig().loop_horizon
    for sample in read_annotations(out / "loop" / "annotations" / "fho_hands_train.json").samples:
        episode = load_episode(out / "episodes" / f"{uids[sample.clip_id]}.npz")
        following = [c.frame for c in episode.contacts if c.frame >= sample.pre45_clip_frame]
        if sample.contact_delay is not None:
            assert sample.pre45_clip_frame + sample.contact_delay == following[0]
        elif following:
            assert following[0] - sample.pre45_clip_frame > horizon or not sample.mask[16:20].any()


def test_export_is_deterministic(tmp_path, fake_dataset):
    """The same seed writes the same annotation files."""
    out, _ = fake_dataset
    export_fhp(tmp_path, 3, seed=2, config=_small(), progress=False, scene_factory=FakeScene)
    for name in ("annotations/fho_hands_train.json", "loop/annotations/fho_hands_val.json"):
        assert (tmp_path / name).read_text() == (out / name).read_text()


def test_export_in_worker_processes_writes_the_same_dataset(tmp_path, fake_dataset):
    """workers=2 renders in spawned processes and writes what one process writes."""
    out, report = fake_dataset
    again = export_fhp(tmp_path, 3, seed=2, config=_small(), progress=False,
                       scene_factory=FakeScene, workers=2)  # fmt: skip
    assert again.frames_rendered == report.frames_rendered
    for name in ("annotations/fho_hands_train.json", "loop/annotations/fho_hands_val.json",
                 "cameras.json"):  # fmt: skip
        assert (tmp_path / name).read_text() == (out / name).read_text()
    clips = sorted(p.name for p in (out / "loop" / "cropped_videos_ant").iterdir())
    assert sorted(p.name for p in (tmp_path / "loop" / "cropped_videos_ant").iterdir()) == clips
    with pytest.raises(ValueError, match="workers"):
        export_fhp(tmp_path / "x", 1, config=_small(), scene_factory=FakeScene, workers=0)


def test_export_refuses_an_existing_dataset(tmp_path):
    """A folder holding a dataset is refused unless overwrite=True, which replaces it."""
    config = _small(episode_seconds=4.6, loop_stride=0)
    export_fhp(tmp_path, 1, seed=0, config=config, progress=False, scene_factory=FakeScene)
    with pytest.raises(FileExistsError, match="already holds a dataset"):
        export_fhp(tmp_path, 1, seed=0, config=config, progress=False, scene_factory=FakeScene)
    before = set((tmp_path / "cropped_videos_ant").iterdir())
    export_fhp(tmp_path, 1, seed=1, config=config, overwrite=True, progress=False,
               scene_factory=FakeScene)  # fmt: skip
    after = set((tmp_path / "cropped_videos_ant").iterdir())
    ids = {s.clip_name for s in read_annotations(tmp_path / "annotations" /
                                                 "fho_hands_train.json").samples}  # fmt: skip
    assert {p.name for p in after} == ids and (not before or before != after)


def test_config_and_splits():
    """Bad settings name the field; episodes split train / val / test by index."""
    with pytest.raises(ValueError, match="width"):
        ExportConfig(width=161)
    with pytest.raises(ValueError, match="episode_seconds"):
        ExportConfig(episode_seconds=2.0)
    with pytest.raises(ValueError, match="robot"):
        ExportConfig(robot="dance")
    assert split_episodes(2, ExportConfig()) == ["train", "val"]
    assert split_episodes(3, ExportConfig()) == ["train", "val", "test"]
    assert split_episodes(20, ExportConfig()).count("test") == 3


def test_simscene_export(tmp_path):
    """Two short episodes rendered by MuJoCo at 160x120 read back as FHP data."""
    if importlib.util.find_spec("mujoco") is None:  # not importorskip: MUJOCO_GL comes first
        pytest.skip("mujoco is not installed")
    config = ExportConfig(width=160, height=120, episode_seconds=4.6, loop_stride=30)
    try:
        report = export_fhp(tmp_path, 2, seed=0, config=config, progress=False)
    except RuntimeError as error:  # no EGL / Mesa on this machine
        pytest.skip(f"offscreen rendering unavailable: {error}")
    assert report.frames_rendered == 2 * 138 and report.frames_per_second > 0
    for root in (tmp_path, tmp_path / "loop"):  # 4.6 s episodes may hold no contact sample
        for split in SPLITS:
            annotations = read_annotations(root / "annotations" / f"fho_hands_{split}.json")
            for sample in annotations.samples:
                frames = read_clip(root / "cropped_videos_ant" / sample.clip_name)
                assert frames.shape == (60, 120, 160, 3) and frames.std() > 5  # a real picture
    assert _check_pixels(tmp_path, tmp_path / "loop") > 0
    _check_pixels(tmp_path, tmp_path)
