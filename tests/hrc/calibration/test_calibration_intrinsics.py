"""Camera intrinsics from rendered board images of known poses."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

pytest.importorskip("cv2")

from forehand.hrc.calibration.board import CharucoBoardSpec  # noqa: E402
from forehand.hrc.calibration.detect import CornerDetection, detect_corners  # noqa: E402
from forehand.hrc.calibration.intrinsics import calibrate_intrinsics  # noqa: E402
from forehand.hrc.calibration.render import BoardRenderer  # noqa: E402
from forehand.hrc.calibration.synthetic import intrinsics_views  # noqa: E402
from forehand.hrc.cell.camera import Camera, CameraConfig  # noqa: E402

TRUE_CAMERA = CameraConfig(
    position=(0.0, -0.3, 1.0),
    look_at=(0.0, 0.0, 0.0),
    up=(0.0, 1.0, 0.0),
    width=640,
    height=480,
    intrinsics=(610.0, 606.0, 324.0, 236.0),  # this project's convention (OpenCV's + 0.5)
    distortion=(-0.18, 0.04, 0.0005, -0.0005, 0.0),
)
BOARD = CharucoBoardSpec(7, 5, 0.06, 0.045, "DICT_4X4_50")


@pytest.fixture(scope="module")
def views():
    """Eight rendered views (with sensor noise), their true poses and detections."""
    camera = Camera(TRUE_CAMERA)
    renderer = BoardRenderer(camera, BOARD, supersample=2)
    poses = intrinsics_views(camera, BOARD, distance=0.7, count=8)
    images = [renderer.render(T, 1.0, np.random.default_rng(k)) for k, T in enumerate(poses)]
    detections = [detect_corners(im, BOARD, f"view{k}.png") for k, im in enumerate(images)]
    return camera, poses, images, detections


def test_detected_corners_are_unbiased(views):
    """Refined corners lie within 0.25 px of the true projections, with no mean offset (the
    raw CharucoDetector corners of OpenCV <= 4.13 are off by about +0.5 px)."""
    camera, poses, _, detections = views
    errors = []
    for T, detection in zip(poses, detections):
        assert detection.count >= 15
        world = BOARD.corner_positions(detection.ids) @ T[:3, :3].T + T[:3, 3]
        errors.append(detection.pixels - (camera.project(world) - 0.5))
    errors = np.concatenate(errors)
    assert np.abs(errors).max() < 0.25
    assert np.abs(errors.mean(axis=0)).max() < 0.03


def test_recovers_intrinsics_and_distortion(views):
    """fx, fy, cx, cy within 1 % (in this project's pixel convention) and k1 within 15 %."""
    *_, detections = views
    result = calibrate_intrinsics(detections, BOARD)
    np.testing.assert_allclose(result.intrinsics, TRUE_CAMERA.intrinsics, rtol=0.01)
    assert result.distortion[0] == pytest.approx(TRUE_CAMERA.distortion[0], rel=0.15)
    assert result.rms < 0.15 and len(result.images) == 8
    assert all(fit.rms < 0.2 for fit in result.images)
    assert result.image_size == (640, 480)


def test_image_without_board_is_skipped_by_name(views):
    """A blank image is skipped, named with its corner count, while enough others remain."""
    *_, detections = views
    blank = detect_corners(np.full((480, 640), 90, np.uint8), BOARD, "blank.png")
    result = calibrate_intrinsics([blank, *detections[:4]], BOARD)
    assert result.skipped == (("blank.png", 0, "fewer than 8"),)
    assert [fit.name for fit in result.images] == [f"view{k}.png" for k in range(4)]


def test_too_few_usable_images_is_an_error(views):
    """With fewer than 3 usable images the error names the count and each unusable image."""
    *_, detections = views
    few = dataclasses.replace(detections[2], ids=detections[2].ids[:5],
                              pixels=detections[2].pixels[:5], name="edge.png")  # fmt: skip
    with pytest.raises(ValueError) as error:
        calibrate_intrinsics([detections[0], few, detections[1]], BOARD)
    assert str(error.value) == (
        "only 2 usable image(s), at least 3 are needed (not usable: edge.png: 5 corners, "
        "fewer than 8)"
    )


def test_collinear_corners_are_not_used():
    """An image whose corners all lie on one board row is skipped as 'all on one line'."""
    row = np.arange(6)
    line = CornerDetection("row.png", row, np.c_[row * 10.0, np.zeros(6)], (640, 480))
    with pytest.raises(ValueError, match="row.png: 6 corners, all on one line"):
        calibrate_intrinsics([line], BOARD, min_corners=4, min_images=1)


def test_mixed_image_sizes_are_refused(views):
    """Images of different sizes are refused, naming both."""
    *_, detections = views
    other = dataclasses.replace(detections[1], image_size=(1280, 720))
    with pytest.raises(ValueError, match="view1.png: image size 1280x720 differs from view0.png"):
        calibrate_intrinsics([detections[0], other], BOARD)
