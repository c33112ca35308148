"""The robot base's pose from touched board corners (Kabsch), and the touched points' sources."""

from __future__ import annotations

import math

import numpy as np
import pytest

from forehand.hrc.arm.ur10e import base_transform, rotation_matrix
from forehand.hrc.calibration.board import CharucoBoardSpec
from forehand.hrc.calibration.placement import BoardPlacement
from forehand.hrc.calibration.robot_base import fit_base, kabsch, rotation_vector
from forehand.hrc.calibration.tcp_points import (
    TouchedPoint,
    check_distinct,
    parse_point,
    read_points_file,
    touch_points_over_rtde,
)
from forehand.hrc.cell.workcell import RobotConfig

BOARD = CharucoBoardSpec()
PLACEMENT = BoardPlacement(origin=(0.05, 0.1), yaw_degrees=-10.0, thickness=0.003)


def _touch(world_from_base: np.ndarray, ids, noise: float, seed: int = 0):
    """Table points of ``ids`` and the TCP positions (base frame) touching them, with noise."""
    table = PLACEMENT.corner_positions(BOARD, ids)
    R, t = world_from_base[:3, :3], world_from_base[:3, 3]
    tcp = (table - t) @ R  # base = R^T (world - t)
    return table, tcp + np.random.default_rng(seed).normal(0.0, noise, tcp.shape)


def test_recovers_a_tilted_base_from_noisy_points():
    """A base tilted by 1.9 degrees comes back within 1 mm and 0.1 degree from 8 points with 0.3 mm
    noise, the residual near the noise, and is written as base_rotation."""
    truth = RobotConfig(base_position=(0.02, 0.61, -0.01), base_rotation=(0.03, -0.02, 1.55))
    T = base_transform(truth)
    table, tcp = _touch(T, [0, 5, 18, 23, 3, 14, 9, 20], noise=0.0003)
    fit = fit_base(table, tcp)
    true_tilt = math.degrees(math.acos(T[2, 2]))  # about 1.9 degrees
    assert not fit.level and fit.tilt_degrees == pytest.approx(true_tilt, abs=0.1)
    np.testing.assert_allclose(fit.translation, truth.base_position, atol=0.001)
    angle = math.degrees(math.acos(np.clip((np.trace(fit.R @ T[:3, :3].T) - 1) / 2, -1, 1)))
    assert angle < 0.1
    assert 0.0001 < fit.rms < 0.0006
    written = fit.apply(RobotConfig())
    np.testing.assert_allclose(base_transform(written)[:3, :3], fit.R, atol=1e-12)


def test_level_base_is_written_as_yaw():
    """A level base (tilt of the free fit < 0.1 degree) is refitted about z only and written
    as base_yaw with no base_rotation."""
    truth = RobotConfig(base_position=(0.0, 0.55, 0.0), base_yaw=math.radians(93.0))
    table, tcp = _touch(base_transform(truth), [0, 5, 18, 23], noise=0.0001, seed=3)
    fit = fit_base(table, tcp)
    assert fit.level and fit.tilt_degrees < 0.1
    robot = fit.apply(RobotConfig())
    assert robot.base_rotation is None
    assert math.degrees(robot.base_yaw) == pytest.approx(93.0, abs=0.05)
    np.testing.assert_allclose(robot.base_position, truth.base_position, atol=0.0005)
    assert fit.rms < 0.0003


def test_exact_points_give_zero_residual():
    """Noise-free points fit exactly (residuals at rounding level)."""
    T = base_transform(RobotConfig(base_rotation=(0.1, 0.2, -2.0), base_position=(1, 2, 3)))
    table, tcp = _touch(T, [0, 5, 20], noise=0.0)
    assert fit_base(table, tcp).rms < 1e-12


def test_kabsch_never_returns_a_reflection():
    """For a point set mirrored in a plane, Kabsch still returns a proper rotation (det +1)."""
    source = np.array([[0.0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]])
    R, _ = kabsch(source, source * [1, 1, -1])
    assert np.linalg.det(R) == pytest.approx(1.0)


def test_fewer_than_three_points_are_refused():
    """Two points cannot fix a rotation: refused with that reason."""
    table, tcp = _touch(np.eye(4), [0, 5], noise=0.0)
    with pytest.raises(ValueError, match="2 point\\(s\\) given, at least 3 non-collinear"):
        fit_base(table, tcp)


def test_collinear_points_are_refused():
    """Corners on one board row are refused as collinear, with their spread."""
    table, tcp = _touch(np.eye(4), [0, 2, 4, 5], noise=0.0)
    with pytest.raises(ValueError, match="collinear: their RMS distance from one line is 0.0 mm"):
        fit_base(table, tcp)


def test_rotation_vector_inverts_rotation_matrix():
    """rotation_vector(rotation_matrix(r)) reproduces the rotation, half turns included."""
    rng = np.random.default_rng(1)
    vectors = list(rng.normal(size=(50, 3))) + [np.array([math.pi, 0, 0]),
                                                 np.array([0, 1, 1]) / math.sqrt(2) * math.pi]  # fmt: skip
    for r in vectors:
        R = rotation_matrix(r)
        np.testing.assert_allclose(rotation_matrix(np.array(rotation_vector(R))), R, atol=1e-12)


def test_points_file_and_point_options(tmp_path):
    """Points files take 'id, x, y, z' lines (a 6-value pose too), comments and blank lines;
    a bad line is refused with the file and line number."""
    path = tmp_path / "points.csv"
    path.write_text("# corner, x, y, z\n0, 0.1, -0.2, 0.05\n\n7,0.2,-0.1,0.05,3.14,0,0  # pose\n")
    assert read_points_file(path) == [TouchedPoint(0, (0.1, -0.2, 0.05)),
                                      TouchedPoint(7, (0.2, -0.1, 0.05))]  # fmt: skip
    assert parse_point("12:0.5,0.25,0.125") == TouchedPoint(12, (0.5, 0.25, 0.125))
    path.write_text("0, 0.1, -0.2, 0.05\n3, 0.1, x, 0.05\n")
    with pytest.raises(ValueError, match=r"points.csv:2: expected ID:X,Y,Z"):
        read_points_file(path)
    with pytest.raises(ValueError, match="--point: expected a corner id and 3 finite"):
        parse_point("1:0.1,0.2")


def test_repeated_corner_is_refused():
    """The same corner twice is refused, naming both points."""
    points = [TouchedPoint(4, (0, 0, 0)), TouchedPoint(5, (1, 0, 0)), TouchedPoint(4, (0, 1, 0))]
    with pytest.raises(ValueError, match="corner 4 is given twice \\(points 1 and 3\\)"):
        check_distinct(points)


class FakeReceive:
    """An RTDEReceiveInterface stand-in that reports one scripted TCP pose per read."""

    def __init__(self, poses):
        self.poses = list(poses)

    def getActualTCPPose(self):  # noqa: N802 (ur_rtde's name)
        return self.poses.pop(0)


def test_touching_over_rtde_reads_one_pose_per_enter():
    """Each corner prompts once and records the TCP position read right after Enter."""
    receive = FakeReceive([[0.1, 0.2, 0.3, 0.0, 3.14, 0.0], [0.4, 0.5, 0.6, 0.0, 3.14, 0.0]])
    prompts, said = [], []
    points = touch_points_over_rtde(receive, [3, 9], wait=prompts.append, say=said.append)
    assert points == [TouchedPoint(3, (0.1, 0.2, 0.3)), TouchedPoint(9, (0.4, 0.5, 0.6))]
    assert len(prompts) == 2 and "corner 9" in prompts[1]
    with pytest.raises(ValueError, match="no valid TCP pose"):
        touch_points_over_rtde(FakeReceive([[0.0, float("nan")]]), [1], lambda _: None, print)
