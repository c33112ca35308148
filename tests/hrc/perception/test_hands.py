"""The simulated tracker: latency, noise, dropouts and occlusion by the arm, each as configured."""

import numpy as np
import pytest

from forehand.hrc.perception.hands import (
    HandReport,
    HandSourceConfig,
    SimulatedHandSource,
    segment_distance,
)

FPS = 30.0


def moving_truth(frame):
    """Left hand moving 1 cm per frame along x, right hand not in the scene."""
    return np.array([[0.01 * frame, -0.2, 0.03], [np.nan, np.nan, np.nan]])


def source(config, capsules=None, frames=300):
    camera = np.array([0.0, -0.1, 1.3])
    return SimulatedHandSource(moving_truth, frames, FPS, config, camera, capsules)


def test_perfect_source_reports_the_truth_now():
    report = source(HandSourceConfig.perfect()).read(2.0)
    assert report.time == 2.0
    np.testing.assert_array_equal(report.positions_m[0], moving_truth(60)[0])
    assert report.visible.tolist() == [True, False] and np.isnan(report.positions_m[1]).all()
    assert report.confidence.tolist() == [1.0, 0.0]


def test_latency_shows_an_older_frame():
    config = HandSourceConfig(latency=0.1, noise=0.0, dropout_rate=0.0, occlusion=False)
    report = source(config).read(2.0)
    assert report.time == pytest.approx(1.9)
    np.testing.assert_allclose(report.positions_m[0], moving_truth(57)[0])


def test_noise_has_the_configured_spread_and_is_seeded():
    config = HandSourceConfig(latency=0.0, noise=0.02, dropout_rate=0.0, occlusion=False, seed=4)
    a, b = source(config, frames=3000), source(config, frames=3000)
    errors = np.array([a.read(k / FPS).positions_m[0] - moving_truth(k)[0] for k in range(3000)])
    assert errors.std() == pytest.approx(0.02, rel=0.05)
    np.testing.assert_array_equal(a.read(1.0).positions_m, b.read(1.0).positions_m)


def test_dropouts_hide_the_configured_share_of_frames():
    config = HandSourceConfig(latency=0.0, noise=0.0, dropout_rate=0.05, dropout_frames=4.0,
                              occlusion=False)  # fmt: skip
    s = source(config, frames=20000)
    seen = np.array([s.read(k / FPS).visible[0] for k in range(20000)])
    # a run starts with p on a seen frame and lasts 4 frames on average: about 1 - 1/(1+4p)
    expected = 1 - 1 / (1 + 4 * 0.05 * 1.0)
    assert 1 - seen.mean() == pytest.approx(expected, abs=0.03)


def test_the_arm_between_camera_and_hand_hides_it():
    hand = moving_truth(0)[0]
    camera = np.array([0.0, -0.1, 1.3])
    mid = (camera + hand) / 2
    over = (mid[None] - [[0.1, 0, 0]], mid[None] + [[0.1, 0, 0]], np.array([0.05]))
    beside = (over[0] + [0.5, 0, 0], over[1] + [0.5, 0, 0], over[2])
    config = HandSourceConfig(latency=0.0, noise=0.0, dropout_rate=0.0, occlusion=True)
    assert not source(config, lambda: over).read(0.0).visible[0]
    assert source(config, lambda: beside).read(0.0).visible[0]


def test_segment_distance():
    d = segment_distance(np.zeros(3), np.array([0, 0, 1.0]), np.array([[0.1, -1, 0.5]]),
                         np.array([[0.1, 1, 0.5]]))  # fmt: skip
    assert d[0] == pytest.approx(0.1, abs=1e-3)  # sampled at 64 points along the ray


def test_bad_settings_and_reports_are_refused():
    with pytest.raises(ValueError, match="HandSourceConfig.noise"):
        HandSourceConfig(noise=-1)
    with pytest.raises(ValueError, match="dropout_rate must be < 1"):
        HandSourceConfig(dropout_rate=1.0)
    with pytest.raises(ValueError, match="occlusion needs camera_position"):
        SimulatedHandSource(moving_truth, 10, FPS, HandSourceConfig())
    with pytest.raises(ValueError, match=r"positions_m must be \(2, 3\)"):
        HandReport(0.0, np.zeros((3, 3)), np.ones(2, bool), np.ones(2))
    with pytest.raises(ValueError, match="visible hand must have a finite position"):
        HandReport(0.0, np.full((2, 3), np.nan), np.ones(2, bool), np.ones(2))
