"""forehand.atomic: the finished file or the old one, never half a file, no temporary left."""

from __future__ import annotations

import os

import numpy as np
import pytest

from forehand.atomic import atomic_path, write_atomic


def test_write_atomic_round_trips_bytes_and_text(tmp_path):
    path = tmp_path / "a.bin"
    assert write_atomic(path, b"\x00\x01binary") == path
    assert path.read_bytes() == b"\x00\x01binary"
    write_atomic(path, "text, é")  # replaces by default
    assert path.read_bytes() == "text, é".encode()
    assert os.listdir(tmp_path) == ["a.bin"]


def test_a_failed_write_keeps_the_old_file_and_leaves_no_temporary(tmp_path):
    path = tmp_path / "state.json"
    path.write_text("old")
    with pytest.raises(RuntimeError, match="disk on fire"):
        with atomic_path(path) as temporary:
            temporary.write_text("half of the new")
            raise RuntimeError("disk on fire")
    assert path.read_text() == "old"
    assert os.listdir(tmp_path) == ["state.json"]


def test_refusing_to_overwrite_names_the_file_and_keeps_it(tmp_path):
    path = tmp_path / "x.json"
    path.write_text("precious")
    with pytest.raises(FileExistsError, match=r"x\.json"):
        write_atomic(path, "new", overwrite=False)
    assert path.read_text() == "precious"
    assert os.listdir(tmp_path) == ["x.json"]
    write_atomic(tmp_path / "y.json", "fresh", overwrite=False)
    assert (tmp_path / "y.json").read_text() == "fresh"


def test_a_file_that_appears_while_writing_is_not_replaced(tmp_path):
    """overwrite=False closes the check-then-replace race: the newcomer wins, we raise."""
    path = tmp_path / "x.json"
    with pytest.raises(FileExistsError):
        with atomic_path(path, overwrite=False) as temporary:
            temporary.write_text("ours")
            path.write_text("theirs")
    assert path.read_text() == "theirs"
    assert os.listdir(tmp_path) == ["x.json"]


def test_the_temporary_keeps_the_suffix_and_is_hidden(tmp_path):
    """numpy.savez appends .npz to other names and PyAV picks the format by suffix: the
    temporary ends in the target's suffix, so they write exactly to it."""
    path = tmp_path / "episode.npz"
    with atomic_path(path) as temporary:
        assert temporary.parent == tmp_path and temporary.name.startswith(".episode.npz.")
        assert temporary.suffix == ".npz" and temporary.is_file()
        np.savez(temporary, x=np.arange(3))
    assert os.listdir(tmp_path) == ["episode.npz"]
    assert np.load(path)["x"].tolist() == [0, 1, 2]


def test_permissions_are_those_of_an_ordinary_open(tmp_path):
    """Not mkstemp's 0o600: other users read the files as if written with open()."""
    ordinary = tmp_path / "ordinary"
    ordinary.write_text("x")
    atomic = write_atomic(tmp_path / "atomic", "x")
    assert atomic.stat().st_mode == ordinary.stat().st_mode
