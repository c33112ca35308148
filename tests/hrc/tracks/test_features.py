"""What the track forecaster sees and the labels it learns from."""

import numpy as np
import pytest

from forehand.forecasting.track_model import GRID, OCCUPANCY_BINS
from forehand.hrc.cell.workcell import Workcell
from forehand.hrc.perception.hands import HandReport
from forehand.hrc.tracks.features import (
    CONTEXT_FEATURES,
    FRAME_SCALE,
    HISTORY_FEATURES,
    WORKPIECE_FEATURES,
    ObservationBuilder,
)
from forehand.hrc.tracks.labels import label_snapshots, occupied_frames
from forehand.hrc.tracks.work_state import HandStep, OpenUnit, WorkState, estimated_order

CELL = Workcell()  # workpieces at x = -0.36, -0.12, 0.12, 0.36, y = -0.22, -0.18, ...
MID = CELL.shoulders.mean(axis=0)[:2]  # the person's frame's origin: (0, -0.52)
TOOL = np.array([0.0, 0.3, 0.5])


def report(t, left, right=None):
    pos = np.full((2, 3), np.nan)
    pos[0] = left
    if right is not None:
        pos[1] = right
    return HandReport(t, pos, np.isfinite(pos).all(axis=1), np.ones(2))


def test_the_history_is_ten_hertz_with_velocity_age_and_held_positions():
    b = ObservationBuilder(CELL, history_seconds=2.0)
    for k in range(31):  # 1 s at 30 Hz, the left hand moving at 0.3 m/s along x
        t = k / 30
        b.observe(report(t, [-0.3 + 0.3 * t, -0.2, 0.03]), TOOL)
    for k in range(31, 46):  # then unseen for 0.5 s
        b.observe(report(k / 30, [np.nan] * 3), TOOL)
    obs = b.observation(1.5, WorkState.idle(4))
    assert obs.history.shape == (20, HISTORY_FEATURES)
    assert obs.context.shape == (CONTEXT_FEATURES,)
    assert obs.workpieces.shape == (4, WORKPIECE_FEATURES)
    rows = obs.history[-16:]  # 16 rows: 0.0, 0.1, ..., 1.5 s
    assert np.allclose(rows[:11, 3], 1) and np.allclose(rows[11:, 3], 0)  # seen until 1.0 s
    assert rows[10, 4] == pytest.approx(0.3, abs=1e-6)  # vx in m/s
    # the person's frame: metres from the shoulders' midpoint over 0.5 m; x = 0 m at 1.0 s
    assert rows[10, 0] == pytest.approx((0.0 - MID[0]) / FRAME_SCALE, abs=1e-6)
    assert rows[10, 1] == pytest.approx((-0.2 - MID[1]) / FRAME_SCALE, abs=1e-6)
    assert rows[10, 1] == pytest.approx(0.64, abs=1e-6)  # 0.32 m in front of the shoulders
    assert np.allclose(rows[11:, 0], rows[10, 0])  # an unseen hand holds where it was seen
    assert rows[-1, 6] == pytest.approx(0.5 / 3, abs=0.02)  # unseen for 0.5 s
    assert np.allclose(obs.history[:4, 6], 1.0)  # before the first report: never seen
    assert np.allclose(obs.anchors[0], [0.0, -0.2, 0.03])
    assert np.allclose(rows[:, 13], 1.0)  # the right hand was never seen


def test_workpiece_rows_say_what_the_board_and_the_person_are_doing():
    b = ObservationBuilder(CELL)
    b.observe(report(0.0, [*CELL.workpieces[0].position, 0.03]), TOOL)  # the left hand on 0
    work = WorkState(True, 8, 2, (OpenUnit(1, 3, 7, True), OpenUnit(2, 1, 7, False)), (1,),
                     (HandStep("workpiece", 2, 0.5, 1.0, True), HandStep()), (0, 1, 2, 3))  # fmt: skip
    f = b.observation(2.0, work).workpieces
    assert list(f[:, 2]) == [0, 0, 1, 0]  # the newest open unit is at workpiece 2
    assert list(f[:, 3]) == [0, 1, 1, 0] and list(f[:, 4]) == [0, 1, 0, 0]  # open, gated
    assert list(f[:, 5]) == [0, 1, 0, 0] and list(f[:, 6]) == [0, 0, 1, 0]  # pending, a step
    assert list(f[:, 7]) == [0.25, 0.5, 0.75, 0.0]  # after 2 comes 3, then 0, 1
    assert f[0, 8] == pytest.approx(0.0) and f[0, 10] == pytest.approx(0.2)  # near 2 s ago
    centres = np.array([w.position for w in CELL.workpieces])
    assert np.allclose(f[:, 0:2], (centres - MID) / FRAME_SCALE)  # the person's frame


def test_the_person_order_is_the_one_that_explains_their_units():
    orders = {"rows": (0, 1, 2, 3), "rows_reversed": (3, 2, 1, 0)}
    assert estimated_order(orders, [3, 2, 1]) == (3, 2, 1, 0)
    assert estimated_order(orders, []) == (0, 1, 2, 3)  # ties: the first name's


def test_labels_are_what_happened_after_the_snapshot():
    t = 300
    history = np.full((t, 2, 3), np.nan)
    history[:, 0] = [0.7, -0.35, 0.03]  # the left hand far from every workpiece...
    history[90:150, 0] = [*CELL.workpieces[1].position, 0.03]  # ...on workpiece 1 at 3-5 s
    near = occupied_frames(CELL, history)
    assert near[1, 90:150].all() and not near[1, :80].any()
    labels = label_snapshots(CELL, history, [30], np.array([90, 200]))
    assert labels.truth.shape == (1, 2, len(GRID), 3)
    assert np.isnan(labels.truth[0, 1]).all()  # the right hand never in view
    assert labels.contact[0] == pytest.approx(2.0)  # the arrival 60 frames later
    assert np.allclose(labels.contact_truth[0, 0], history[90, 0])
    occ = labels.occupied[0]
    assert occ.shape == (4, OCCUPANCY_BINS)
    busy = np.flatnonzero(occ[1])  # frames 90-149 are 2.0-3.97 s after frame 30: bins 8-15
    assert list(busy) == list(range(8, 16)) and not occ[[0, 3]].any()


def test_the_features_of_a_scene_moved_with_the_person_are_the_same_on_any_table():
    """One scene on the default 1.5 x 0.8 m table and moved with its person onto a 1.9 x 0.9 m
    table whose person stands 0.15 m to the right: the person's edge is 0.05 m further out, so
    everything moves by (0.15, -0.05) m. Feature version 2 (the person's frame) sees the same
    thing; the old table-normalised features would not."""
    from dataclasses import replace

    from forehand.hrc.cell.person import PersonStance
    from forehand.hrc.cell.workcell import Table

    shift = np.array([0.15, -0.05])
    moved = Workcell(
        table=Table(length=1.9, width=0.9),
        workpieces=tuple(replace(w, position=tuple(np.add(w.position, shift)))
                         for w in CELL.workpieces),  # fmt: skip
        person=PersonStance(shoulders=(*(MID + shift), 0.4)),
    )
    assert np.allclose(moved.shoulders.mean(axis=0)[:2], MID + shift)
    move3 = np.array([*shift, 0.0])
    builders = ObservationBuilder(CELL), ObservationBuilder(moved)
    work = WorkState(True, 8, 2, (OpenUnit(1, 3, 7, True),), (2,),
                     (HandStep("workpiece", 1, 0.5, 1.0, True), HandStep()), (0, 1, 2, 3))  # fmt: skip
    for k in range(60):  # 2 s at 30 Hz: the left hand reaching for workpiece 1, the right unseen
        t = k / 30
        left = np.array([-0.3 + 0.1 * t, -0.35 + 0.08 * t, 0.03])
        tool = TOOL + np.array([0.05 * t, -0.02 * t, 0.0])
        for b, d in zip(builders, (np.zeros(3), move3), strict=True):
            b.observe(report(t, left + d, [np.nan] * 3 if k < 40 else left + d + 0.2), tool + d)
    a, b = (x.observation(2.0, work) for x in builders)
    assert np.allclose(a.history, b.history, atol=1e-5)
    assert np.allclose(a.context, b.context, atol=1e-5)
    assert np.allclose(a.workpieces, b.workpieces, atol=1e-5)
    assert np.allclose(b.anchors, a.anchors + move3)
    assert np.abs(a.history[-1, :2]).max() > 0.1  # positions are in the features at all
    # a never-seen hand rests at the same place before the person on either table
    fresh = [ObservationBuilder(c).anchors for c in (CELL, moved)]
    assert np.allclose(fresh[1], fresh[0] + move3)
