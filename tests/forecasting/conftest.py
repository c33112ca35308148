"""Shared fixtures of the forecasting tests: one tiny synthetic FHP dataset per session."""

from __future__ import annotations

import importlib.util

import pytest

from forehand.forecasting.synthetic import SyntheticConfig, SyntheticDataset, make_synthetic_dataset

# The forecaster needs the optional extra [forecast] (torch, PyAV); without it these tests are
# not collected, so the rest of the project still installs and tests on its own.
if importlib.util.find_spec("torch") is None or importlib.util.find_spec("av") is None:
    collect_ignore_glob = ["test_*.py"]


TINY_SYNTHETIC = SyntheticConfig(
    frame_size=(128, 96), train_clips=3, val_clips=2, test_clips=2, episode_seconds=10.0, seed=7
)


@pytest.fixture(scope="session")
def synthetic_config() -> SyntheticConfig:
    """The settings of ``synthetic_dataset`` (3 train, 2 val, 2 test clips of 10 s, 128x96)."""
    return TINY_SYNTHETIC


@pytest.fixture(scope="session")
def synthetic_dataset(tmp_path_factory, synthetic_config) -> SyntheticDataset:
    """A tiny synthetic FHP dataset on disk (about 25 samples); treat it as read-only."""
    root = tmp_path_factory.mktemp("synthetic_fhp")
    return make_synthetic_dataset(root, synthetic_config, progress=False)
