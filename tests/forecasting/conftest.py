"""Shared fixtures of the forecasting tests: one tiny FHP dataset per session."""

from __future__ import annotations

import importlib.util

import pytest

# The forecaster needs the optional extra [forecast] (torch, PyAV); without it these tests are
# not collected, so the rest of the project still installs and tests on its own.
if importlib.util.find_spec("torch") is None or importlib.util.find_spec("av") is None:
    collect_ignore_glob = ["test_*.py"]
else:
    from tiny_fhp import TinyClip, TinyDataset, make_clips, write_dataset


@pytest.fixture(scope="session")
def tiny_clips() -> list[TinyClip]:
    """The clips of ``synthetic_dataset``: 3 train, 2 val, 2 test of 255 frames at 128x96."""
    return make_clips(seed=7)


@pytest.fixture(scope="session")
def synthetic_dataset(tmp_path_factory, tiny_clips) -> TinyDataset:
    """A tiny FHP dataset on disk (28 samples, 4 per clip); treat it as read-only."""
    return write_dataset(tmp_path_factory.mktemp("tiny_fhp"), tiny_clips)
