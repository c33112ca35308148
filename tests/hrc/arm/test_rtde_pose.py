"""UR pose vectors of transforms: against scipy, round trips, and the angles near 0 and pi."""

import math

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from forehand.hrc.arm.robot import pose_from_axis_angle
from forehand.hrc.arm.ur10e import rotation_matrix
from forehand.hrc.arm.ur_pose import axis_angle_pose, rotation_vector


def test_matches_scipy_on_random_rotations():
    """rotation_vector equals scipy's as_rotvec (angle in [0, pi]) on 500 random rotations."""
    rotations = Rotation.random(500, random_state=np.random.default_rng(3))
    for matrix, expected in zip(rotations.as_matrix(), rotations.as_rotvec(), strict=True):
        np.testing.assert_allclose(rotation_vector(matrix), expected, atol=1e-12)


@pytest.mark.parametrize("angle", [0.0, 1e-12, 1e-6, 0.5, math.pi - 1e-6, math.pi - 1e-12])
def test_round_trip_near_zero_and_pi(angle):
    """A rotation vector survives matrix and back, at angles close to 0 and to pi."""
    axis = np.array([0.3, -0.5, 0.81])
    r = axis / np.linalg.norm(axis) * angle
    back = rotation_vector(rotation_matrix(r))
    np.testing.assert_allclose(rotation_matrix(back), rotation_matrix(r), atol=1e-12)
    if angle < math.pi - 1e-3:  # at pi, r and -r are the same rotation
        np.testing.assert_allclose(back, r, atol=1e-12)


def test_half_turn_angle_is_pi():
    """A half turn about z comes back with angle pi about +-z."""
    back = rotation_vector(np.diag([-1.0, -1.0, 1.0]))
    np.testing.assert_allclose(np.abs(back), [0.0, 0.0, math.pi], atol=1e-15)


def test_pose_round_trip_with_pose_from_axis_angle():
    """axis_angle_pose inverts pose_from_axis_angle."""
    pose = np.array([0.4, -0.2, 0.7, 1.2, -2.0, 0.3])
    np.testing.assert_allclose(axis_angle_pose(pose_from_axis_angle(pose)), pose, atol=1e-14)


def test_bad_shapes_are_refused():
    """Non-3x3 rotations and non-4x4 transforms are a ValueError naming the shape."""
    with pytest.raises(ValueError, match=r"3 x 3 finite numbers, got shape \(2, 2\)"):
        rotation_vector(np.eye(2))
    with pytest.raises(ValueError, match=r"4 x 4, got shape \(3, 3\)"):
        axis_angle_pose(np.eye(3))
