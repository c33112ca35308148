"""The board's placement on the table and the camera's pose from one rendered image of it."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

pytest.importorskip("cv2")

from forehand.hrc.calibration.board import CharucoBoardSpec  # noqa: E402
from forehand.hrc.calibration.detect import detect_corners  # noqa: E402
from forehand.hrc.calibration.placement import BoardPlacement  # noqa: E402
from forehand.hrc.calibration.render import render_board  # noqa: E402
from forehand.hrc.calibration.table_pose import calibrate_table  # noqa: E402
from forehand.hrc.cell.camera import Camera, CameraConfig, extrinsics  # noqa: E402

BOARD = CharucoBoardSpec(7, 5, 0.06, 0.045, "DICT_4X4_50")
TRUE_CAMERA = CameraConfig(
    position=(0.08, -0.32, 1.05),
    look_at=(-0.02, 0.03, 0.0),
    up=(0.15, 1.0, 0.1),
    width=640,
    height=480,
    intrinsics=(600.0, 603.0, 322.5, 238.5),
    distortion=(-0.15, 0.03, 0.001, 0.0, 0.0),
)
PLACEMENT = BoardPlacement(origin=(0.1, -0.05), yaw_degrees=20.0, thickness=0.003)
# What the workcell knows before this step: the calibrated intrinsics, a guessed pose.
BEFORE = dataclasses.replace(
    TRUE_CAMERA, position=(0.0, -0.1, 1.3), look_at=(0, 0, 0), up=(0, 1, 0)
)


@pytest.fixture(scope="module")
def detection():
    image = render_board(Camera(TRUE_CAMERA), BOARD, PLACEMENT.board_to_world(BOARD), noise=1.0,
                         supersample=2)  # fmt: skip
    return detect_corners(image, BOARD, "table.png")


def test_placement_frames():
    """The default placement centres the board on the table with board x along table x, board
    z pointing down into the table and y down the page (towards -y); yaw turns it about z."""
    T = BoardPlacement().board_to_world(BOARD)
    np.testing.assert_allclose(T[:3, :3], np.diag([1.0, -1.0, -1.0]), atol=1e-15)
    np.testing.assert_allclose(BoardPlacement().corner_positions(BOARD, [0])[0], [-0.15, 0.09, 0])
    centre = np.array([BOARD.size[0] / 2, BOARD.size[1] / 2, 0.0])
    turned = BoardPlacement((0.2, 0.1), yaw_degrees=90, thickness=0.004).board_to_world(BOARD)
    np.testing.assert_allclose(turned[:3, :3] @ centre + turned[:3, 3], [0.2, 0.1, 0.004])
    np.testing.assert_allclose(turned[:3, 0], [0, 1, 0], atol=1e-15)
    assert np.linalg.det(turned[:3, :3]) == pytest.approx(1.0)


def test_recovers_the_camera_pose(detection):
    """The camera's position within 5 mm and its rotation within 0.5 degree, with a sub-pixel
    reprojection error; the written look-at form reproduces the rotation exactly."""
    assert detection.count == BOARD.corner_count
    pose = calibrate_table(detection, BEFORE, BOARD, PLACEMENT)
    assert np.linalg.norm(pose.position - TRUE_CAMERA.position) < 0.005
    R_true, _ = extrinsics(TRUE_CAMERA.position, TRUE_CAMERA.look_at, TRUE_CAMERA.up)
    angle = math.degrees(math.acos(np.clip((np.trace(pose.R @ R_true.T) - 1) / 2, -1, 1)))
    assert angle < 0.5
    assert pose.rms < 0.2
    posed = Camera(pose.apply(BEFORE))
    np.testing.assert_allclose(posed.R, pose.R, atol=1e-12)
    np.testing.assert_allclose(posed.config.position, pose.position, atol=1e-12)


def test_uncalibrated_camera_is_refused(detection):
    """Without calibrated intrinsics the table step refuses and says what to run first."""
    with pytest.raises(
        ValueError, match="no calibrated intrinsics: run `forehand calibrate camera"
    ):
        calibrate_table(detection, dataclasses.replace(BEFORE, intrinsics=None), BOARD, PLACEMENT)


def test_image_without_board_is_refused(detection):
    """An image with too few corners is refused, naming the image and the count found."""
    blank = detect_corners(np.full((480, 640), 200, np.uint8), BOARD, "empty.png")
    with pytest.raises(ValueError, match="empty.png: 0 ChArUco corners found, at least 6"):
        calibrate_table(blank, BEFORE, BOARD, PLACEMENT)


def test_image_size_must_match_the_camera(detection):
    """An image of another size than the calibrated camera's is refused with both sizes."""
    small = dataclasses.replace(BEFORE, width=320, height=240)
    with pytest.raises(ValueError, match="table.png: image is 640x480 but the calibrated camera "
                       "is 320x240"):  # fmt: skip
        calibrate_table(detection, small, BOARD, PLACEMENT)
