"""The overhead camera: intrinsics, a right-handed optical frame, exact round trips."""

import numpy as np
import pytest

from forehand.hrc.cell.camera import Camera, CameraConfig


def test_principal_point_is_the_image_centre():
    """The point looked at projects to (W/2, H/2) (pixel centres at +0.5)."""
    camera = Camera(CameraConfig(width=320, height=240))
    np.testing.assert_allclose(camera.project(np.array([0.0, 0.0, 0.0])), [160.0, 120.0], atol=1e-9)


def test_optical_frame_is_right_handed_with_y_down():
    """R is a rotation; +x of the world appears to the right, the person's side (-y) lower."""
    camera = Camera(CameraConfig())
    assert np.linalg.det(camera.R) == pytest.approx(1.0)
    centre = camera.project(np.zeros(3))
    right = camera.project(np.array([0.1, 0.0, 0.0]))
    person = camera.project(np.array([0.0, -0.1, 0.0]))
    assert right[0] > centre[0] and person[1] > centre[1]


@pytest.mark.parametrize("height", [0.0, 0.04, 0.3])
def test_pixel_to_plane_round_trips_to_a_micro_pixel(height):
    """project(pixel_to_plane(uv, h)) == uv to 1e-6 px over the whole image."""
    camera = Camera(CameraConfig(position=(0.2, -0.3, 1.2), look_at=(0.05, 0.0, 0.0)))
    u, v = np.meshgrid(np.linspace(0.5, 319.5, 9), np.linspace(0.5, 239.5, 7))
    uv = np.stack([u, v], axis=-1)
    points = camera.pixel_to_plane(uv, height)
    np.testing.assert_allclose(points[..., 2], height, atol=1e-12)
    np.testing.assert_allclose(camera.project(points), uv, atol=1e-6)


def test_focal_length_follows_the_vertical_field_of_view():
    """f = H / 2 / tan(fovy / 2): a 90 degree camera has f = H / 2."""
    camera = Camera(CameraConfig(fovy_degrees=90.0, width=320, height=240))
    assert camera.K[0, 0] == pytest.approx(120.0) and camera.K[1, 1] == pytest.approx(120.0)


def test_points_behind_the_camera_do_not_project():
    """A point behind the camera gives NaN, not a mirrored pixel."""
    camera = Camera(CameraConfig())
    assert np.isnan(camera.project(np.array([0.0, 0.0, 5.0]))).all()


@pytest.mark.parametrize(
    "changes,message",
    [
        ({"fovy_degrees": 0.5}, "fovy_degrees"),
        ({"width": 321}, "width"),
        ({"look_at": (0.0, -0.1, 1.3)}, "look_at"),
        ({"up": (0.0, 0.1, -1.3)}, "up"),
    ],
)
def test_bad_camera_settings_name_the_field(changes, message):
    """Invalid camera settings are refused by field name."""
    with pytest.raises(ValueError, match=message):
        CameraConfig(**changes)
