"""The shipped A3 board (configs/charuco_a3.toml) works from the default overhead camera."""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import numpy as np
import pytest

from forehand.hrc.calibration.board import CharucoBoardSpec
from forehand.hrc.calibration.detect import detect_corners
from forehand.hrc.calibration.placement import BoardPlacement
from forehand.hrc.calibration.render import render_board
from forehand.hrc.calibration.table_pose import calibrate_table
from forehand.hrc.cell.camera import Camera, intrinsics
from forehand.hrc.cell.workcell import Workcell

pytest.importorskip("cv2")

BOARD = Path(__file__).resolve().parents[3] / "configs" / "charuco_a3.toml"


def _table_calibration(width: int, height: int):
    """(true camera, calibrated camera, corners found) for the board flat on the table."""
    spec = CharucoBoardSpec.from_toml(BOARD)
    cell = Workcell()
    K = intrinsics(cell.camera.fovy_degrees, width, height)
    camera = dataclasses.replace(cell.camera, width=width, height=height,
                                 intrinsics=(K[0, 0], K[1, 1], K[0, 2], K[1, 2]))  # fmt: skip
    placement = BoardPlacement(origin=(0.05, -0.02), yaw_degrees=4.0)
    image = render_board(Camera(camera), spec, placement.board_to_world(spec), noise=1.0,
                         rng=np.random.default_rng(1))  # fmt: skip
    found = detect_corners(image, spec, "flat board")
    pose = calibrate_table(found, camera, spec, placement)
    return Camera(camera), Camera(pose.apply(camera)), found.count


def test_at_640x480_the_shipped_board_maps_the_table_within_a_centimetre():
    """From 1.3 m at 640x480 a single flat board leaves the camera centre a few cm off along
    the viewing ray, but points on the table (palm height) come back within 1 cm everywhere."""
    true, calibrated, corners = _table_calibration(640, 480)
    assert corners >= 18  # of 24; a few may fail the sub-pixel refinement
    grid = np.stack(np.meshgrid(np.linspace(-0.7, 0.7, 8), np.linspace(-0.35, 0.35, 5), [0.03]),
                    axis=-1).reshape(-1, 3)  # fmt: skip
    back = calibrated.pixel_to_plane(true.project(grid), 0.03)
    assert np.abs(back - grid).max() < 0.01


def test_at_1280x960_the_shipped_board_gives_the_camera_pose():
    """At 1280x960 the same board gives the camera within 10 mm and 0.5 degree."""
    true, calibrated, corners = _table_calibration(1280, 960)
    assert corners == 24
    assert np.linalg.norm(np.asarray(calibrated.config.position) - true.config.position) < 0.01
    cos = np.clip((np.trace(calibrated.R @ true.R.T) - 1) / 2, -1, 1)
    assert math.degrees(math.acos(cos)) < 0.5
