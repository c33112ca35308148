"""Dwells as a live cell knows them: never before a cell could know them."""

from __future__ import annotations

import numpy as np
import pytest

from forehand.hrc.cell.workcell import Workcell
from forehand.hrc.perception.hands import HandReport
from forehand.hrc.recording.dwell import DwellConfig, DwellTracker, find_dwells


def _report(t: float, xy=None) -> HandReport:
    positions = np.full((2, 3), np.nan)
    visible = np.zeros(2, bool)
    if xy is not None:
        positions[1] = (*xy, 0.03)
        visible[1] = True
    return HandReport(t, positions, visible, visible.astype(float))


def test_a_dwell_is_known_only_after_its_minimum_time_and_over_after_the_gap():
    """Under way it counts from min_seconds on; it is over once unseen for max_gap."""
    workcell = Workcell()
    on = workcell.workpieces[1].position
    tracker = DwellTracker(workcell, DwellConfig(min_seconds=0.3, max_gap=0.2))
    reports = [_report(k / 10, on) for k in range(6)] + [_report(k / 10) for k in range(6, 12)]
    known = {}
    for report in reports:
        tracker.observe(report)
        known[round(report.time, 1)] = (len(tracker.dwells()), len(tracker.ended()))
    assert known[0.2] == (0, 0)  # 0.2 s inside: not yet a dwell
    assert known[0.3] == (1, 0)  # 0.3 s: a dwell under way
    assert known[0.6] == (1, 0)  # unseen for 0.1 s: may still go on
    assert known[0.8] == (1, 1)  # unseen for more than 0.2 s: over
    (dwell,) = tracker.dwells()
    assert (dwell.hand, dwell.place, dwell.workpiece) == (1, "workpiece", 1)
    assert dwell.start == pytest.approx(0.0) and dwell.end == pytest.approx(0.5)
    assert find_dwells(reports, workcell, DwellConfig(min_seconds=0.3, max_gap=0.2)) == [dwell]
