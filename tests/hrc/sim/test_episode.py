"""Tests of episode files and the image ground truth."""

import numpy as np
import pytest

from forehand.hrc.cell.workcell import Workcell
from forehand.hrc.sim.episode import (
    EpisodeFileError,
    load_episode,
    pixels,
    save_episode,
    visible,
)
from forehand.hrc.sim.people import PeopleConfig, generate_episode


@pytest.fixture(scope="module")
def episode():
    config = PeopleConfig(leave_probability=0.3, rest_probability=0.15)  # a busy person
    return generate_episode(Workcell(), config, duration_s=8.0, rng=5)


def _arrays(episode):
    return {
        "format": np.array("forehand-hand-episode"),
        "version": np.array(1),
        "fps": np.array(30.0),
        "positions": episode.positions,
        "present": episode.present,
        "yaw": episode.yaw,
        "occupancy": episode.occupancy,
        "contacts": np.array([(c.frame, c.hand, c.workpiece) for c in episode.contacts]).reshape(
            -1, 3
        ),
    }


def test_round_trip_is_exact(tmp_path, episode):
    """save then load gives back the same arrays, contacts and fps, bit for bit."""
    path = save_episode(tmp_path / "a.npz", episode)
    loaded = load_episode(path)
    for name in ("positions", "present", "yaw", "occupancy", "hand_occupancy"):
        assert np.array_equal(getattr(loaded, name), getattr(episode, name)), name
    assert loaded.positions.dtype == np.float64
    assert loaded.contacts == episode.contacts and loaded.fps == episode.fps
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".")]  # no temporary left


def test_save_refuses_to_overwrite(tmp_path, episode):
    """An existing file is kept unless overwrite=True."""
    path = save_episode(tmp_path / "a.npz", episode)
    with pytest.raises(FileExistsError, match="a.npz"):
        save_episode(path, episode)
    save_episode(path, episode, overwrite=True)
    with pytest.raises(ValueError, match=".npz"):
        save_episode(tmp_path / "a.json", episode)


def test_unreadable_file_names_the_file(tmp_path):
    """Garbage bytes and a missing file give errors naming the file."""
    path = tmp_path / "bad.npz"
    path.write_bytes(b"not a zip at all")
    with pytest.raises(EpisodeFileError, match="bad.npz"):
        load_episode(path)
    with pytest.raises(FileNotFoundError, match="missing.npz"):
        load_episode(tmp_path / "missing.npz")


@pytest.mark.parametrize(
    ("field", "change"),
    [
        ("positions", lambda a: a.pop("positions")),
        ("positions", lambda a: a.update(positions=a["positions"][:, :, :2])),
        ("positions", lambda a: a["positions"].__setitem__((3, 0, 1), np.nan)),
        ("yaw", lambda a: a.update(yaw=a["yaw"][:-1])),
        ("present", lambda a: a.update(present=a["present"].astype(float))),
        ("version", lambda a: a.update(version=np.array(99))),
        ("format", lambda a: a.update(format=np.array("something else"))),
        ("contacts", lambda a: a.update(contacts=np.array([[10_000, 0, 0]]))),
        ("occupancy", lambda a: a.update(occupancy=a["occupancy"][:5])),
        ("fps", lambda a: a.update(fps=np.array(-1.0))),
    ],
)
def test_malformed_file_names_file_and_field(tmp_path, episode, field, change):
    """Wrong shapes, NaN, bad version or missing keys name the file and the field."""
    arrays = {k: np.array(v, copy=True) for k, v in _arrays(episode).items()}
    change(arrays)
    path = tmp_path / "broken.npz"
    np.savez(path, **arrays)
    with pytest.raises(EpisodeFileError, match=rf"broken\.npz.*{field}"):
        load_episode(path)


def test_pixels_and_visibility(episode):
    """pixels is the camera projection; visible needs presence and a point inside the image."""
    camera = Workcell().make_camera()
    uv = pixels(episode, camera)
    assert uv.shape == (episode.num_frames, 2, 2)
    assert np.array_equal(uv, camera.project(episode.positions))
    seen = visible(episode, camera)
    assert np.array_equal(seen, episode.present & camera.in_image(uv))
    assert not seen[~episode.present].any()
    assert seen.any()
