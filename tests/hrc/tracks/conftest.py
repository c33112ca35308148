"""A tiny track forecaster trained on two short recorded shifts (once per test session)."""

import os

import pytest

os.environ.setdefault("MUJOCO_GL", "egl")

from tracks_cases import FAMILY, SHORT, TINY  # noqa: E402


@pytest.fixture(scope="session")
def recorded(tmp_path_factory):
    from forehand.hrc.tracks.record import record_dataset

    folder = tmp_path_factory.mktemp("tracks")
    record_dataset(folder, [8, 9], shift=SHORT, family=FAMILY, progress=False)
    return folder


@pytest.fixture(scope="session")
def tiny_checkpoint(recorded, tmp_path_factory):
    from forehand.hrc.tracks.train import train_from_folder

    run = tmp_path_factory.mktemp("run")
    train_from_folder(recorded, run, TINY, progress=False, family=FAMILY)
    return run / "best.pt"
