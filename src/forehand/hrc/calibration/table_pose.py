"""The camera's pose in the table frame from one image of the board lying on the table.

The board's corners have known table-frame positions (:class:`~.placement.BoardPlacement`); with
the camera's calibrated intrinsics and distortion, ``cv2.solvePnP`` (IPPE, the planar solver,
then Levenberg-Marquardt refinement) gives the world -> optical rotation and translation
directly, which :func:`~forehand.hrc.cell.camera.pose_as_look_at` turns into the
``position`` / ``look_at`` / ``up`` of the workcell file without loss.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from forehand.hrc.calibration.board import CharucoBoardSpec
from forehand.hrc.calibration.detect import CornerDetection
from forehand.hrc.calibration.placement import BoardPlacement
from forehand.hrc.cell.camera import Camera, CameraConfig, pose_as_look_at

MIN_TABLE_CORNERS = 6


@dataclass(frozen=True, eq=False)
class TablePose:
    """The camera's pose found, and how well it explains the corners."""

    R: np.ndarray  # 3x3 world -> optical rotation
    position: np.ndarray  # (3,) camera centre in the table frame, metres
    rms: float  # px, reprojection error of the corners through the posed camera
    corners: int

    def apply(self, camera: CameraConfig) -> CameraConfig:
        """``camera`` with this pose (exact, as position / look_at / up)."""
        position, look_at, up = pose_as_look_at(self.R, self.position)
        return replace(camera, position=position, look_at=look_at, up=up)


def calibrate_table(
    detection: CornerDetection,
    camera: CameraConfig,
    spec: CharucoBoardSpec,
    placement: BoardPlacement,
    min_corners: int = MIN_TABLE_CORNERS,
) -> TablePose:
    """Pose ``camera`` (calibrated intrinsics required) from the board corners in one image."""
    import cv2

    if camera.intrinsics is None:
        raise ValueError(
            "the workcell's camera has no calibrated intrinsics: run `forehand calibrate "
            "camera` first (a pose from the simulated field of view would be meaningless)"
        )
    width, height = detection.image_size
    if (width, height) != (camera.width, camera.height):
        raise ValueError(
            f"{detection.name}: image is {width}x{height} but the calibrated camera is "
            f"{camera.width}x{camera.height}"
        )
    if detection.count < min_corners:
        raise ValueError(
            f"{detection.name}: {detection.count} ChArUco corners found, at least "
            f"{min_corners} are needed (is the whole board in view and in focus?)"
        )
    world = placement.corner_positions(spec, detection.ids)
    K, dist = opencv_camera_matrix(camera), np.array(camera.distortion or (0.0,) * 5)
    pixels = detection.pixels.reshape(-1, 1, 2)
    ok, rvec, tvec = cv2.solvePnP(world, pixels, K, dist, flags=cv2.SOLVEPNP_IPPE)
    if not ok:
        raise ValueError(f"{detection.name}: solvePnP found no pose for the board corners")
    rvec, tvec = cv2.solvePnPRefineLM(world, pixels, K, dist, rvec, tvec)
    R = cv2.Rodrigues(rvec)[0]
    position = -R.T @ tvec.ravel()
    pose = TablePose(R, position, 0.0, detection.count)
    posed = Camera(pose.apply(camera))
    if posed.world_to_camera(world)[:, 2].min() <= 0:
        raise ValueError(f"{detection.name}: the pose found puts the board behind the camera")
    residual = posed.project(world) - 0.5 - detection.pixels  # camera module -> OpenCV pixels
    rms = float(np.sqrt(np.mean(np.sum(residual**2, axis=-1))))
    return TablePose(R, position, rms, detection.count)


def opencv_camera_matrix(camera: CameraConfig) -> np.ndarray:
    """3x3 K in OpenCV's pixel convention (this project's cx, cy minus 0.5)."""
    fx, fy, cx, cy = camera.intrinsics
    return np.array([[fx, 0.0, cx - 0.5], [0.0, fy, cy - 0.5], [0.0, 0.0, 1.0]])


def viewing_angles(R: np.ndarray) -> tuple[float, float]:
    """(tilt from straight down, heading of the image's up direction) in degrees, for reports."""
    forward, up = R[2], -R[1]
    tilt = math.degrees(math.acos(float(np.clip(-forward[2], -1.0, 1.0))))
    heading = math.degrees(math.atan2(up[1], up[0]))
    return tilt, heading
