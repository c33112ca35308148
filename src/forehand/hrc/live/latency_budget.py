"""The perception latency a cell assumes against the one a live run measured.

The separation distance counts the hand report's age into the reaction time ``T_r``: the cell
assumes reports are ``perception_latency`` seconds old when they are ready (``[safety.ssm]
perception_latency``, which the SSM supervisor and the planners' clearance use; the strict
mode takes the live run's own ``LiveConfig.perception_latency``). A live run measures that age
for every frame (``capture_to_report``: the capture stamp to the report being ready, queueing
included; :mod:`forehand.hrc.live.latency`). When the measured 99th percentile is above the
assumption, one report in a hundred is older than the distance allows for:
:func:`perception_latency_warning` says so, naming the setting and the value that would cover
it.
"""

from __future__ import annotations

import math

import numpy as np

from forehand.hrc.cell.workcell import Workcell

__all__ = ["MEASURED_STAGE", "assumed_perception_latency", "perception_latency_warning",
           "latency_fields"]  # fmt: skip

MEASURED_STAGE = "capture_to_report"
MIN_SAMPLES = 20  # fewer reports than this say nothing about a 99th percentile


def assumed_perception_latency(workcell: Workcell, strict_latency: float) -> tuple[float, str]:
    """(seconds, the setting's name) of the perception latency the run's supervisor and
    planners assume: the strict mode's ``strict_latency`` (``LiveConfig.perception_latency``),
    else ``[safety.ssm] perception_latency``."""
    if workcell.safety.mode == "strict":
        return float(strict_latency), "the strict mode's perception_latency (LiveConfig)"
    return float(workcell.safety.ssm.perception_latency), "[safety.ssm] perception_latency"


def perception_latency_warning(samples: list[float], assumed: float, setting: str) -> str:
    """A one-line warning when the p99 of ``samples`` (s, capture to report) is above
    ``assumed``; empty when it is not, or with fewer than ``MIN_SAMPLES`` samples."""
    if len(samples) < MIN_SAMPLES:
        return ""
    p99 = float(np.percentile(np.asarray(samples, dtype=np.float64), 99))
    if p99 <= assumed:
        return ""
    cover = math.ceil(p99 * 100.0) / 100.0  # the next 10 ms up
    return (f"warning: the measured perception latency (capture to hand report, p99 of "
            f"{len(samples)}) is {p99 * 1000:.0f} ms, above the {assumed * 1000:.0f} ms the cell "
            f"assumes ({setting}): the separation distance counts on fresher hands than this "
            f"cell delivers; set it to at least {cover:.2f} s or make perception faster")  # fmt: skip


def latency_fields(rows: list[dict], assumed: float, setting: str) -> dict:
    """The session summary's latency fields (JSON-able): every stage's row (ms) and the
    assumption it is held against."""
    return {"stages": rows, "assumed_perception_latency_ms": assumed * 1000.0,
            "assumed_setting": setting, "measured_stage": MEASURED_STAGE}  # fmt: skip
