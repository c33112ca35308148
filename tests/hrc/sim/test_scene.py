"""The MuJoCo workcell: the arm is the DH arm, the cameras are our cameras, the hands show."""

import math
import os
from dataclasses import replace

import numpy as np
import pytest

from forehand.hrc.arm.ur10e import base_transform, forward_kinematics
from forehand.hrc.cell.camera import CameraConfig
from forehand.hrc.cell.workcell import Workcell
from forehand.hrc.sim.scene import (
    UR10E_A,
    UR10E_ALPHA,
    UR10E_D,
    Appearance,
    HandPose,
    SimScene,
    random_appearance,
    scene_xml,
)
from forehand.hrc.sim.snapshot import png_bytes, snapshot

os.environ.setdefault("MUJOCO_GL", "egl")  # before mujoco is first imported
pytest.importorskip("mujoco")


def dh_flange(q, base_position, base_yaw) -> np.ndarray:
    """World pose of the flange: base transform times prod Rz(q) Tz(d) Tx(a) Rx(alpha)."""
    c, s = math.cos(base_yaw), math.sin(base_yaw)
    pose = np.array([[c, -s, 0, 0], [s, c, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1.0]])
    pose[:3, 3] = base_position
    for theta, a, d, alpha in zip(q, UR10E_A, UR10E_D, UR10E_ALPHA):
        ct, st, ca, sa = math.cos(theta), math.sin(theta), math.cos(alpha), math.sin(alpha)
        pose = pose @ np.array(
            [
                [ct, -st * ca, st * sa, a * ct],
                [st, ct * ca, -ct * sa, a * st],
                [0, sa, ca, d],
                [0, 0, 0, 1],
            ]
        )
    return pose


@pytest.fixture(scope="module")
def scene():
    with SimScene(Workcell()) as sim:
        yield sim


def magenta_centroid(image: np.ndarray) -> np.ndarray:
    """Weighted (u, v) centroid, pixel centres at +0.5, of the magenta marker pixels."""
    rgb = image.astype(np.float64) / 255
    weight = np.clip(np.minimum(rgb[..., 0], rgb[..., 2]) - rgb[..., 1], 0, None)
    weight[weight < 0.3] = 0
    rows, cols = np.indices(weight.shape)
    total = weight.sum()
    assert total > 0, "marker not visible"
    return np.array([(weight * (cols + 0.5)).sum(), (weight * (rows + 0.5)).sum()]) / total


def test_flange_is_the_dh_product(scene):
    """The flange site equals the DH forward kinematics (with the base mount) to 1e-9."""
    robot = scene.workcell.robot
    rng = np.random.default_rng(0)
    for q in [np.zeros(6), *rng.uniform(-math.pi, math.pi, size=(20, 6))]:
        scene.set_robot(q)
        expected = dh_flange(q, robot.base_position, robot.base_yaw)
        np.testing.assert_allclose(scene.flange_pose(), expected, atol=1e-9)
        np.testing.assert_allclose(
            scene.flange_pose(), forward_kinematics(q, base_transform(robot)), atol=1e-9
        )
    scene.set_robot(robot.home_joints)


def test_flange_at_zero_matches_the_published_position():
    """At q = 0 the flange is at (-1.18425, -0.2907, 0.06085) in the base frame."""
    cell = Workcell(robot=replace(Workcell().robot, base_position=(0.0, 0.55, 0.0), base_yaw=0.0))
    with SimScene(cell) as sim:
        sim.set_robot(np.zeros(6))
        offset = sim.flange_pose()[:3, 3] - [0.0, 0.55, 0.0]
    np.testing.assert_allclose(offset, [-1.18425, -0.2907, 0.06085], atol=1e-12)


@pytest.mark.parametrize(
    "camera",
    [
        CameraConfig(),
        CameraConfig(position=(0.3, -0.7, 1.1), look_at=(0.1, 0.1, 0.0), fovy_degrees=50.0),
    ],
    ids=["default", "oblique"],
)
def test_overhead_camera_agrees_with_camera_project(camera):
    """A marker's image centroid lies within 1 px of Camera.project of its centre."""
    points = [(0.42, -0.18, 0.05), (-0.5, 0.2, 0.15), (0.1, 0.25, 0.02)]
    cell = replace(Workcell(), camera=camera)
    expected = cell.make_camera().project(np.array(points))
    for point, uv in zip(points, expected):
        with SimScene(cell, markers=[point]) as sim:
            sim.model.body_pos[sim.model.body("robot_base").id] = (0.0, 0.0, -50.0)  # out of view
            sim.set_hands(None, None)
            centroid = magenta_centroid(sim.render())
        assert np.linalg.norm(centroid - uv) < 0.25, (point, centroid, uv)  # half a pixel shows
        assert np.linalg.norm(uv - [camera.width / 2, camera.height / 2]) > 20  # off-centre


def test_render_size_and_dtype(scene):
    """render returns uint8 (H, W, 3) at the camera's size or the one asked for."""
    image = scene.render()
    assert image.shape == (240, 320, 3) and image.dtype == np.uint8
    assert scene.render("side", 160, 120).shape == (120, 160, 3)
    with pytest.raises(ValueError, match="offscreen"):
        scene.render(width=4000, height=3000)


def test_hands_appear_where_projected(scene):
    """Showing the hands changes the image at the projected palms and not at the far edge."""
    scene.set_hands(None, None)
    empty = scene.render().astype(int)
    palms = [(-0.3, -0.12, 0.06), (0.25, -0.08, 0.06)]
    scene.set_hands(HandPose(palms[0]), HandPose(palms[1], yaw=0.3))
    shown = scene.render().astype(int)
    diff = np.abs(shown - empty).sum(axis=-1)
    for u, v in scene.workcell.make_camera().project(np.array(palms)):
        assert diff[int(v) - 2 : int(v) + 3, int(u) - 2 : int(u) + 3].min() > 30
    rows = np.nonzero(diff.max(axis=1) > 30)[0]
    assert rows.min() > 0.35 * diff.shape[0]  # the hands come in from the bottom (-y) edge
    scene.set_hands(None, None)
    np.testing.assert_array_equal(scene.render(), empty.astype(np.uint8))


def test_hands_need_valid_positions():
    """A HandPose names the bad field."""
    with pytest.raises(ValueError, match="hand position"):
        HandPose((0.0, float("nan"), 0.0))


def test_appearance_is_seeded():
    """Equal seeds give equal appearances, other seeds other ones; the image changes with it."""
    first = random_appearance(np.random.default_rng(7))
    assert first == random_appearance(np.random.default_rng(7))
    other = random_appearance(np.random.default_rng(8))
    assert first != other
    assert scene_xml(Workcell(), first) != scene_xml(Workcell(), other)
    with SimScene(Workcell(), first) as a, SimScene(Workcell(), other) as b:
        assert not np.array_equal(a.render(width=160, height=120), b.render(width=160, height=120))


def test_appearance_validates():
    """Colours outside [0, 1] are refused with the field's name."""
    with pytest.raises(ValueError, match="colour"):
        Appearance(table_rgb=(2.0, 0.0, 0.0))


def test_snapshot_writes_once(tmp_path):
    """snapshot writes a PNG of both views and refuses to overwrite it unless told to."""
    path = tmp_path / "scene.png"
    snapshot(Workcell(), path, size=(160, 120))
    assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    with pytest.raises(FileExistsError, match="already exists"):
        snapshot(Workcell(), path, size=(160, 120))
    snapshot(Workcell(), path, size=(160, 120), overwrite=True)


def test_png_writer_round_trips():
    """The zlib PNG writer produces a file pillow decodes to the same pixels."""
    image_module = pytest.importorskip("PIL.Image")
    import io

    image = np.random.default_rng(1).integers(0, 256, size=(5, 7, 3), dtype=np.uint8)
    decoded = np.asarray(image_module.open(io.BytesIO(png_bytes(image))).convert("RGB"))
    np.testing.assert_array_equal(decoded, image)
