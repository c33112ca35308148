"""Known board poses for synthetic calibration sessions (tests, and checking the pipeline).

:func:`board_facing_camera` holds the board up to a camera as a person does for the intrinsics
step: its centre on the ray through a chosen pixel, at a distance, tilted and rolled;
:func:`intrinsics_views` spreads such views over the image (centre and the four quadrants,
tilted different ways), the coverage a calibration needs to separate focal length, principal
point and distortion. Render them with :class:`~.render.BoardRenderer`.
"""

from __future__ import annotations

import math

import numpy as np

from forehand.hrc.arm.ur10e import rotation_matrix
from forehand.hrc.calibration.board import CharucoBoardSpec
from forehand.hrc.cell.camera import Camera


def board_facing_camera(
    camera: Camera,
    spec: CharucoBoardSpec,
    pixel: tuple[float, float],
    distance: float,
    tilt_degrees: tuple[float, float] = (0.0, 0.0),
    roll_degrees: float = 0.0,
) -> np.ndarray:
    """4x4 board -> world with the board's centre ``distance`` metres along the ray through
    ``pixel``, its face towards the camera (board z along the optical axis) turned by
    ``tilt_degrees`` about the camera's x and y axes and ``roll_degrees`` about its z."""
    tilt = np.radians([tilt_degrees[0], tilt_degrees[1], 0.0])
    roll = rotation_matrix(np.array([0.0, 0.0, math.radians(roll_degrees)]))
    board_in_camera = rotation_matrix(tilt) @ roll  # board axes in the optical frame
    origin, direction = camera.ray(np.asarray(pixel, dtype=np.float64))
    centre = origin + distance * direction
    R = camera.R.T @ board_in_camera  # optical -> world
    width, height = spec.size
    T = np.eye(4)
    T[:3, :3] = R
    T[:3, 3] = centre - R @ [width / 2, height / 2, 0.0]
    return T


def intrinsics_views(
    camera: Camera, spec: CharucoBoardSpec, distance: float, count: int = 8
) -> list[np.ndarray]:
    """``count`` (<= 9) board poses over the image: the centre, then the quadrants (a quarter
    of the image in from the corners) and the edges, each tilted by 20-30 degrees a different
    way and rolled, all ``distance`` metres from the camera."""
    if not 3 <= count <= 9:
        raise ValueError(f"count must be 3 to 9, got {count}")
    height, width = camera.size
    fractions = [(0.5, 0.5), (0.3, 0.3), (0.7, 0.3), (0.3, 0.7), (0.7, 0.7),
                 (0.5, 0.3), (0.5, 0.7), (0.3, 0.5), (0.7, 0.5)]  # fmt: skip
    tilts = [(0, 0), (25, -20), (25, 20), (-25, -20), (-25, 20),
             (30, 0), (-30, 0), (0, -30), (0, 30)]  # fmt: skip
    views = []
    for k in range(count):
        pixel = (fractions[k][0] * width, fractions[k][1] * height)
        views.append(
            board_facing_camera(camera, spec, pixel, distance, tilts[k], roll_degrees=7.0 * k)
        )
    return views
