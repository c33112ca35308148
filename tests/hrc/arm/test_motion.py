import math

import numpy as np
import pytest

from forehand.hrc.arm.motion import movej, timeline
from forehand.hrc.arm.ur10e import VELOCITY_LIMITS

HOME = np.array([0.0, -math.pi / 2, math.pi / 2, -math.pi / 2, -math.pi / 2, 0.0])


def _single(distance: float, joint: int = 0) -> tuple[np.ndarray, np.ndarray]:
    q1 = HOME.copy()
    q1[joint] += distance
    return HOME, q1


def test_single_joint_trapezoid_duration():
    """1 rad at 1.05 rad/s and 1.4 rad/s^2 takes 1/1.05 + 1.05/1.4 s (cruise + one ramp)."""
    traj = movej(*_single(1.0), speed=1.05, acceleration=1.4)
    assert traj.duration == pytest.approx(1 / 1.05 + 1.05 / 1.4, abs=1e-12)
    assert traj.accel_time == pytest.approx(0.75)


def test_short_move_is_triangular():
    """0.5 rad (< v^2/a = 0.7875 rad) never reaches cruise: 2 sqrt(d/a) s."""
    traj = movej(*_single(-0.5, joint=3), speed=1.05, acceleration=1.4)
    assert traj.duration == pytest.approx(2 * math.sqrt(0.5 / 1.4), abs=1e-12)
    peak = np.abs(traj.velocity(traj.duration / 2)).max()
    assert peak == pytest.approx(math.sqrt(0.5 * 1.4)) and peak < 1.05


def test_joint_velocity_limit_caps_speed():
    """Above a joint's limit the speed setting is capped by it (shoulder: 120 deg/s)."""
    traj = movej(*_single(3.0), speed=5.0, acceleration=4.0)
    v = VELOCITY_LIMITS[0]
    assert traj.duration == pytest.approx(3.0 / v + v / 4.0)


@pytest.mark.parametrize("seed", range(5))
@pytest.mark.parametrize("speed,acceleration", [(1.05, 1.4), (3.0, 4.0)])
def test_limits_continuity_and_endpoints(seed, speed, acceleration):
    """Sampled finely, no joint exceeds its velocity cap or the acceleration; q is continuous."""
    rng = np.random.default_rng(seed)
    q0, q1 = rng.uniform(-3, 3, 6), rng.uniform(-3, 3, 6)
    traj = movej(q0, q1, speed, acceleration)
    t, q = traj.sample(1e-3)
    caps = np.minimum(speed, VELOCITY_LIMITS)
    assert np.all(np.abs(traj.velocity(t)) <= caps + 1e-9)
    assert np.all(np.abs(traj.acceleration(t)) <= acceleration + 1e-9)
    assert np.all(np.abs(np.diff(q, axis=0)) <= caps * 1e-3 + 1e-9)  # continuous
    np.testing.assert_allclose(np.diff(q, axis=0) / 1e-3, traj.velocity(t[:-1] + 5e-4), atol=2e-3)
    assert np.array_equal(traj.position(0.0), q0) and np.array_equal(
        traj.position(traj.duration), q1
    )
    assert t[-1] == traj.duration
    # the leading joint runs at a cap: the move is as short as the limits allow
    assert np.any(np.isclose(np.abs(traj.velocity(t)).max(axis=0), caps)) or np.any(
        np.isclose(np.abs(traj.acceleration(t)).max(axis=0), acceleration)
    )


def test_joints_start_and_stop_together():
    """All joints move on one profile: at rest at both ends, all moving in between."""
    traj = movej(HOME, HOME + [0.3, -0.8, 1.2, 0.1, -0.2, 2.0])
    assert np.all(traj.velocity(0.0) == 0) and np.all(traj.velocity(traj.duration) == 0)
    assert np.all(np.abs(traj.velocity(traj.duration * np.array([0.1, 0.5, 0.9]))) > 0)
    assert traj.position(np.array([[0.1, 0.2]])).shape == (1, 2, 6)


def test_zero_move():
    """A move to the same pose takes no time."""
    traj = movej(HOME, HOME)
    assert traj.duration == 0.0
    np.testing.assert_array_equal(traj.position(np.array([0.0, 1.0])), [HOME, HOME])


def test_timeline_arrivals_dwells_and_return():
    """home -> a (dwell) -> b (dwell) -> home: arrivals, departures and positions line up."""
    a, b = HOME + [1.0, 0.2, -0.3, 0, 0, 0], HOME + [-0.5, 0.1, 0.4, 0.2, 0, 0.5]
    plan = timeline(HOME, [(a, 2.0), (b, 1.5)], start=10.0)
    d1, d2, d3 = movej(HOME, a).duration, movej(a, b).duration, movej(b, HOME).duration
    np.testing.assert_allclose(plan.arrivals, [10 + d1, 10 + d1 + 2 + d2])
    np.testing.assert_allclose(plan.departures, plan.arrivals + [2.0, 1.5])
    assert plan.end == pytest.approx(10 + d1 + d2 + d3 + 3.5)
    np.testing.assert_allclose(plan.position(plan.arrivals[0] + np.array([0, 1, 2])), [a] * 3)
    np.testing.assert_allclose(plan.velocity(plan.arrivals[1] + 0.7), 0)
    np.testing.assert_allclose(plan.position(np.array([0.0, plan.end, 100.0])), [HOME] * 3)
    t, q = plan.sample(1e-3)
    assert t[0] == 10.0 and t[-1] == plan.end
    assert np.abs(np.diff(q, axis=0)).max() <= 1.05e-3 + 1e-9  # continuous across segments


def test_timeline_rejects_negative_service():
    """A negative service time is refused."""
    with pytest.raises(ValueError, match="service"):
        timeline(HOME, [(HOME, -1.0)])
