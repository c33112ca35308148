"""Training settings: TOML round trip and errors that name the field."""

import tomllib

import pytest

from forehand.forecasting.train_config import TrainConfig
from forehand.settings import SettingsError, from_mapping, load_toml, to_toml


def test_default_config_round_trips_through_toml():
    """to_toml then from_mapping gives back an equal config, optional fields included."""
    config = TrainConfig()
    assert from_mapping(TrainConfig, tomllib.loads(to_toml(config))) == config


def test_paper_defaults():
    """The defaults are the paper's recipe: AdamW 1e-3, betas, wd 0.05, 30 epochs, 5 warm-up."""
    optim = TrainConfig().optim
    assert (optim.lr, optim.betas, optim.weight_decay) == (1e-3, (0.9, 0.999), 0.05)
    assert (optim.epochs, optim.warmup_epochs, optim.batch_size) == (30, 5.0, 16)
    assert TrainConfig().loss.smooth_l1_beta == 5.0


def test_unknown_key_is_named_with_its_section():
    """A typo in a table is an error naming section.key."""
    with pytest.raises(SettingsError, match=r"optim\.learning_rate: unknown key"):
        from_mapping(TrainConfig, {"optim": {"learning_rate": 1.0}})


def test_wrong_type_is_named():
    """A string where a number belongs names the field."""
    with pytest.raises(SettingsError, match=r"optim\.epochs"):
        from_mapping(TrainConfig, {"optim": {"epochs": "ten"}})


def test_invalid_value_names_the_field(tmp_path):
    """Validation errors from __post_init__ carry the file name."""
    path = tmp_path / "bad.toml"
    path.write_text("[optim]\nlr = -1.0\n")
    with pytest.raises(SettingsError, match=r"bad.toml.*optim.lr must be positive"):
        load_toml(TrainConfig, path)


@pytest.mark.parametrize("name", ["fhp_uniformer_b.toml", "fhp_synthetic.toml"])
def test_shipped_configs_load(name):
    """The configs under configs/ are valid."""
    from pathlib import Path

    path = Path(__file__).parents[2] / "configs" / name
    assert TrainConfig.from_toml(path).optim.epochs >= 1
