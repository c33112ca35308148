import math
from pathlib import Path

import pytest

from forehand.hrc.planning.oracle import OracleConfig
from forehand.hrc.planning.proactive import ProactiveConfig
from forehand.hrc.planning.reactive import ReactiveConfig
from forehand.hrc.planning.registry import SETTINGS, make_planner, planner_settings
from forehand.settings import SettingsError

CONFIGS = Path(__file__).resolve().parents[3] / "configs" / "planners.toml"


def test_the_shipped_planner_settings_are_the_defaults():
    """configs/planners.toml holds every planner's table, equal to its Config's defaults."""
    for name, settings_type in SETTINGS.items():
        assert planner_settings(name, CONFIGS) == settings_type(), name


def test_settings_from_toml_configure_the_planner(cell, tmp_path):
    """A [proactive] table (nested occupancy table included) reaches the planner; keyword
    arguments still replace single settings."""
    path = tmp_path / "planners.toml"
    path.write_text(
        "[proactive]\nstop_cost = 2.5\ndeparture_delays = [1, 2]\n"
        "[proactive.occupancy]\nhorizon = 4.0\n"
    )
    settings = planner_settings("proactive", path)
    assert settings.stop_cost == 2.5 and settings.departure_delays == (1.0, 2.0)
    planner = make_planner("proactive", cell, settings=settings, retarget_cost=0.5)
    assert planner.config.horizon == 4.0 and planner.settings.stop_cost == 2.5
    assert planner.settings.retarget_cost == 0.5
    assert OracleConfig().occupancy.uncertainty_growth == 0.0  # the oracle knows the future


def test_bad_settings_name_the_key_or_field(cell, tmp_path):
    """An unknown key names the file and the key; bad values name the planner's field; an
    unknown keyword names the known ones."""
    path = tmp_path / "planners.toml"
    path.write_text("[proactive]\nstop_cots = 2.0\n")
    with pytest.raises(SettingsError, match=r"planners.toml: stop_cots: unknown key"):
        planner_settings("proactive", path)
    with pytest.raises(ValueError, match="proactive.stop_cost must be finite and non-negative"):
        ProactiveConfig(stop_cost=-1.0)
    with pytest.raises(ValueError, match="oracle.rollout_step must be finite and positive"):
        OracleConfig(rollout_step=0.0)
    with pytest.raises(ValueError, match=r"proactive.departure_delays\[1\]"):
        ProactiveConfig(departure_delays=(0.5, -1.0))
    with pytest.raises(ValueError, match="reactive.hold_seconds"):
        ReactiveConfig(hold_seconds=math.nan)
    with pytest.raises(TypeError, match="ProactivePlanner: unknown settings \\['stop_costs'\\]"):
        make_planner("proactive", cell, stop_costs=1.0)
    with pytest.raises(ValueError, match="unknown planner 'clairvoyant'"):
        planner_settings("clairvoyant", path)
