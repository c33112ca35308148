"""The planners behind :class:`forehand.hrc.planning.contract.Planner`, by their old address.

Each planner has its own module (:mod:`~forehand.hrc.planning.static`,
:mod:`~forehand.hrc.planning.reactive`, :mod:`~forehand.hrc.planning.proactive`,
:mod:`~forehand.hrc.planning.oracle`, :mod:`~forehand.hrc.planning.paper_planner`) and
:mod:`~forehand.hrc.planning.registry` builds them by name; this module re-exports them for the
code that imports them from here.
"""

from forehand.hrc.planning.earliest_finish import earliest_finish
from forehand.hrc.planning.oracle import OracleConfig, OraclePlanner
from forehand.hrc.planning.paper_planner import PaperConfig, PaperPlanner
from forehand.hrc.planning.proactive import ProactiveConfig, ProactivePlanner, forecast_issue
from forehand.hrc.planning.reactive import ReactiveConfig, ReactivePlanner
from forehand.hrc.planning.registry import PLANNERS, make_planner, planner_settings
from forehand.hrc.planning.static import StaticConfig, StaticPlanner

__all__ = [
    "PLANNERS",
    "OracleConfig",
    "OraclePlanner",
    "PaperConfig",
    "PaperPlanner",
    "ProactiveConfig",
    "ProactivePlanner",
    "ReactiveConfig",
    "ReactivePlanner",
    "StaticConfig",
    "StaticPlanner",
    "earliest_finish",
    "forecast_issue",
    "make_planner",
    "planner_settings",
]
