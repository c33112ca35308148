"""SSM's Z_d per hand: a report's own position bound replaces the settings' 4 cm."""

from dataclasses import replace

import numpy as np
import pytest

from forehand.hrc.arm.ik import inspection_joints
from forehand.hrc.arm.ur10e import base_transform
from forehand.hrc.cell.workcell import Workcell
from forehand.hrc.perception.hands import HandReport
from forehand.hrc.safety.ssm import SsmSupervisor, hand_fractions, ssm_separation
from forehand.hrc.safety.supervisor import arm_segments, hand_arm_distance

SEEN = np.array([True, False])


@pytest.fixture(scope="module")
def workcell():
    return Workcell()


def with_z_d(workcell: Workcell, z_d: float) -> Workcell:
    ssm = replace(workcell.safety.ssm, position_uncertainty=z_d)
    return replace(workcell, safety=replace(workcell.safety, mode="ssm", ssm=ssm))


def hand_near_arm(workcell, q, gap):
    """(2, 3) hands: one ``gap`` m beside link 2's middle (horizontally), the other unseen."""
    starts, ends, _ = arm_segments(q, base_transform(workcell.robot))
    a, b = starts[2], ends[2]
    side = np.cross((b - a) / np.linalg.norm(b - a), [0.0, 0.0, 1.0])
    side /= np.linalg.norm(side)
    hands = np.array([(a + b) / 2, [np.nan] * 3])
    for _ in range(50):
        d = hand_arm_distance(q, hands, workcell)
        if abs(d - gap) < 1e-4:
            return hands
        hands[0] += side * (gap - d)
    raise AssertionError("could not place the hand")


def test_hand_fractions_take_each_hands_own_z_d(workcell):
    """A stated bound b gives what the settings' position_uncertainty = b gives; NaN gives
    the settings' own; a larger bound allows less speed."""
    q = np.asarray(inspection_joints(workcell)[1], dtype=np.float64)
    qd = np.array([0.6, 0, 0, 0, 0, 0])
    hands = hand_near_arm(workcell, q, 0.5)
    reaction = np.array([0.1, 0.1])
    base = ssm_separation(workcell.safety.ssm, 1 / 30)
    wide = ssm_separation(with_z_d(workcell, 0.15).safety.ssm, 1 / 30)
    assert base.position_uncertainty == 0.04
    args = (q, qd, hands, reaction, workcell)
    plain = hand_fractions(*args, base, 3.0)
    stated = hand_fractions(*args, base, 3.0, 0.05, np.array([0.15, np.nan]))
    same = hand_fractions(*args, wide, 3.0)
    unstated = hand_fractions(*args, base, 3.0, 0.05, np.array([np.nan, np.nan]))
    np.testing.assert_allclose(stated[0], same[0], rtol=1e-12)
    np.testing.assert_allclose(stated[1], same[1], rtol=1e-12)
    np.testing.assert_allclose(unstated[0], plain[0], rtol=1e-12)
    assert stated[0][0] < plain[0][0] < 1.0


def test_the_supervisor_uses_the_reports_bound_and_keeps_a_lost_hands(workcell):
    """An SSM supervisor fed reports stating a 15 cm bound limits the arm as one whose settings
    say Z_d = 15 cm fed reports stating none, while the hand is seen and after it is lost (it
    keeps the bound it was last seen with); a report stating none uses the 4 cm."""
    q = np.asarray(inspection_joints(workcell)[1], dtype=np.float64)
    qd = np.array([0.6, 0, 0, 0, 0, 0])
    hands = hand_near_arm(workcell, q, 0.45)
    gone = np.full((2, 3), np.nan)
    cell = with_z_d(workcell, 0.04)
    stated, reference = SsmSupervisor(cell), SsmSupervisor(with_z_d(workcell, 0.15))
    plain = SsmSupervisor(cell)
    for step, where in enumerate([hands, hands, gone, gone]):
        t = step / 30
        seen = SEEN if step < 2 else np.zeros(2, bool)
        bound = np.array([0.15, np.nan])
        a = stated.update(t, q, None, HandReport(t - 0.05, where, seen, np.ones(2), bound), qd)
        b = reference.update(t, q, None, HandReport(t - 0.05, where, seen, np.ones(2)), qd)
        plain.update(t, q, None, HandReport(t - 0.05, where, seen, np.ones(2)), qd)
        assert a == b
        assert stated.allowed_fraction == reference.allowed_fraction
        assert stated.last_required == pytest.approx(reference.last_required, abs=1e-12)
        assert stated.allowed_fraction < plain.allowed_fraction  # 15 cm vs 4 cm
    assert stated.lost_hands[0]
