import math

import numpy as np
import pytest
from ur_analytic_ik import ur10e as analytic

from forehand.hrc.arm import ur10e
from forehand.hrc.cell.workcell import RobotConfig


def _dh(theta: float, d: float, a: float, alpha: float) -> np.ndarray:
    ct, st, ca, sa = math.cos(theta), math.sin(theta), math.cos(alpha), math.sin(alpha)
    return np.array(
        [
            [ct, -st * ca, st * sa, a * ct],
            [st, ct * ca, -ct * sa, a * st],
            [0, sa, ca, d],
            [0, 0, 0, 1],
        ]
    )


def _explicit_fk(q: np.ndarray) -> np.ndarray:
    T = np.eye(4)
    for i in range(6):
        T = T @ _dh(q[i], ur10e.D[i], ur10e.A[i], ur10e.ALPHA[i])
    return T


def test_published_parameters():
    """The DH table and limits are UR's published UR10e values."""
    assert ur10e.A.tolist() == [0, -0.6127, -0.57155, 0, 0, 0]
    assert ur10e.D.tolist() == [0.1807, 0, 0, 0.17415, 0.11985, 0.11655]
    np.testing.assert_allclose(ur10e.ALPHA, [math.pi / 2, 0, 0, math.pi / 2, -math.pi / 2, 0])
    np.testing.assert_allclose(np.degrees(ur10e.VELOCITY_LIMITS), [120, 120, 180, 180, 180, 180])
    np.testing.assert_allclose(
        ur10e.UPPER_LIMITS, [2 * math.pi] * 2 + [math.pi] + [2 * math.pi] * 3
    )
    np.testing.assert_allclose(ur10e.LOWER_LIMITS, -ur10e.UPPER_LIMITS)


def test_fk_at_zero_matches_reference_flange():
    """At q = 0 the flange is at (-1.18425, -0.2907, 0.06085) m in the base frame."""
    T = ur10e.forward_kinematics(np.zeros(6))
    np.testing.assert_allclose(T[:3, 3], [-1.18425, -0.2907, 0.06085], atol=1e-9)


def test_fk_equals_explicit_dh_product_and_library():
    """FK equals the explicit DH product and ur_analytic_ik's FK on random poses (also batched)."""
    rng = np.random.default_rng(0)
    q = rng.uniform(-math.pi, math.pi, size=(20, 6))
    batch = ur10e.forward_kinematics(q)
    for qi, Ti in zip(q, batch):
        np.testing.assert_allclose(Ti, _explicit_fk(qi), atol=1e-9)
        np.testing.assert_allclose(Ti, analytic.forward_kinematics(*qi), atol=1e-9)
        np.testing.assert_allclose(ur10e.forward_kinematics(qi), Ti, atol=1e-12)


def test_link_frames_chain():
    """link_frames starts at the base (or the given world pose) and ends at the flange."""
    rng = np.random.default_rng(1)
    q = rng.uniform(-3, 3, size=6)
    frames = ur10e.link_frames(q)
    assert frames.shape == (7, 4, 4)
    np.testing.assert_allclose(frames[0], np.eye(4))
    np.testing.assert_allclose(frames[1][:3, 3], [0, 0, 0.1807], atol=1e-12)
    np.testing.assert_allclose(frames[-1], _explicit_fk(q), atol=1e-9)
    base = ur10e.base_transform(RobotConfig())
    world = ur10e.link_frames(q, base)
    np.testing.assert_allclose(world, base @ frames, atol=1e-12)
    assert ur10e.link_frames(np.zeros((3, 2, 6))).shape == (3, 2, 7, 4, 4)


@pytest.mark.parametrize("yaw", [0.0, -math.pi / 2, 0.7])
def test_base_transform(yaw):
    """base_transform translates to the base position and rotates by the yaw about z."""
    T = ur10e.base_transform(RobotConfig(base_position=(0.1, 0.5, 0.02), base_yaw=yaw))
    np.testing.assert_allclose(T[:3, 3], [0.1, 0.5, 0.02])
    np.testing.assert_allclose(T[:3, 0], [math.cos(yaw), math.sin(yaw), 0], atol=1e-15)
    np.testing.assert_allclose(T[:3, 2], [0, 0, 1])


def test_within_limits():
    """The elbow is limited to +-pi, the other joints to +-2 pi."""
    assert ur10e.within_limits(np.array([6.0, -6.0, 3.0, 6.0, -6.0, 6.0]))
    assert not ur10e.within_limits(np.array([0, 0, 3.3, 0, 0, 0]))
    assert ur10e.within_limits(np.zeros((4, 6))).tolist() == [True] * 4
