"""Planners by name, and their settings from TOML.

``make_planner("proactive", workcell, settings=planner_settings("proactive", "configs/planners.toml"))``
builds a planner from a file's ``[proactive]`` table; keyword arguments replace single settings
(``make_planner("proactive", workcell, stop_cost=2.0)``). The oracle needs its truth:
``make_planner("oracle", workcell, truth=...)`` (:mod:`forehand.hrc.planning.oracle`).
"""

from __future__ import annotations

from pathlib import Path

from forehand.hrc.cell.workcell import Workcell
from forehand.hrc.planning.oracle import OracleConfig, OraclePlanner
from forehand.hrc.planning.paper_planner import PaperConfig, PaperPlanner
from forehand.hrc.planning.proactive import ProactiveConfig, ProactivePlanner
from forehand.hrc.planning.reactive import ReactiveConfig, ReactivePlanner
from forehand.hrc.planning.static import StaticConfig, StaticPlanner
from forehand.settings import load_toml

PLANNERS = {
    "proactive": ProactivePlanner,
    "reactive": ReactivePlanner,
    "static": StaticPlanner,
    "paper": PaperPlanner,
    "oracle": OraclePlanner,
}
SETTINGS = {
    "proactive": ProactiveConfig,
    "reactive": ReactiveConfig,
    "static": StaticConfig,
    "paper": PaperConfig,
    "oracle": OracleConfig,
}


def _known(name: str) -> None:
    if name not in PLANNERS:
        raise ValueError(f"unknown planner {name!r}; known: {', '.join(PLANNERS)}")


def make_planner(name: str, workcell: Workcell, **kwargs):
    """A planner by name (``PLANNERS``), constructed with the workcell and ``kwargs``."""
    _known(name)
    return PLANNERS[name](workcell, **kwargs)


def planner_settings(name: str, path: str | Path, table: str | None = None):
    """The settings of planner ``name`` from the TOML file ``path``, table ``table`` (default:
    the planner's name); unknown keys and bad values are errors naming the file and the key."""
    _known(name)
    return load_toml(SETTINGS[name], path, table or name)
