"""``forehand calibrate``: board, camera, table and robot steps end to end on rendered images."""

from __future__ import annotations

import dataclasses
import math
import subprocess
import sys
import types

import numpy as np
import pytest

cv2 = pytest.importorskip("cv2")

from forehand.cli.main import main  # noqa: E402
from forehand.hrc.arm.ur10e import base_transform  # noqa: E402
from forehand.hrc.calibration.board import CharucoBoardSpec  # noqa: E402
from forehand.hrc.calibration.detect import detect_corners  # noqa: E402
from forehand.hrc.calibration.placement import BoardPlacement  # noqa: E402
from forehand.hrc.calibration.render import BoardRenderer  # noqa: E402
from forehand.hrc.calibration.synthetic import intrinsics_views  # noqa: E402
from forehand.hrc.cell.camera import Camera, CameraConfig  # noqa: E402
from forehand.hrc.cell.workcell import RobotConfig, Workcell  # noqa: E402

BOARD = CharucoBoardSpec(7, 5, 0.06, 0.045, "DICT_4X4_50")
BOARD_TOML = "[board]\nsquares_x = 7\nsquares_y = 5\nsquare_length = 0.06\nmarker_length = 0.045\n" \
    'dictionary = "DICT_4X4_50"\n'  # fmt: skip
TRUE_CAMERA = CameraConfig(
    position=(-0.04, -0.3, 1.0),
    look_at=(0.02, 0.02, 0.0),
    up=(-0.1, 1.0, 0.0),
    width=640,
    height=480,
    intrinsics=(590.0, 592.0, 318.0, 243.0),
    distortion=(-0.12, 0.02, 0.0, 0.0005, 0.0),
)
PLACEMENT = BoardPlacement(origin=(-0.05, 0.02), yaw_degrees=-15.0, thickness=0.002)
PLACEMENT_ARGS = ["--board-origin=-0.05,0.02", "--board-yaw", "-15", "--board-thickness", "0.002"]
TRUE_ROBOT = RobotConfig(base_position=(0.01, 0.56, 0.002), base_yaw=math.radians(88.0))


@pytest.fixture(scope="module")
def session(tmp_path_factory):
    """A workcell file, the board file, six intrinsics photos and one table photo."""
    folder = tmp_path_factory.mktemp("calibration")
    camera = Camera(TRUE_CAMERA)
    renderer = BoardRenderer(camera, BOARD, supersample=2)
    photos = []
    for k, T in enumerate(intrinsics_views(camera, BOARD, distance=0.7, count=6)):
        photos.append(folder / f"view{k}.png")
        cv2.imwrite(str(photos[-1]), renderer.render(T, 1.0, np.random.default_rng(k)))
    table = renderer.render(PLACEMENT.board_to_world(BOARD), 1.0, np.random.default_rng(9))
    cv2.imwrite(str(folder / "table.png"), table)
    (folder / "board.toml").write_text(BOARD_TOML)
    return folder, photos, table


def _points_file(path, ids, noise=0.0002):
    table = PLACEMENT.corner_positions(BOARD, ids)
    T = base_transform(TRUE_ROBOT)
    tcp = (table - T[:3, 3]) @ T[:3, :3] + np.random.default_rng(5).normal(0, noise, table.shape)
    path.write_text("".join(f"{i}, {x:.6f}, {y:.6f}, {z:.6f}\n" for i, (x, y, z) in zip(ids, tcp)))
    return path


def test_round_trip_camera_table_robot(session, capsys):
    """The three steps write the workcell TOML (keeping .bak); the calibrated camera read back
    projects the board corners onto the detected ones within 0.5 px and the robot base lands
    within 1 mm of the truth."""
    folder, photos, table = session
    cell = folder / "cell.toml"
    original = Workcell().to_toml()
    cell.write_text(original)
    board = ["--board", str(folder / "board.toml")]
    assert main(["calibrate", "camera", "--workcell", str(cell), *map(str, photos), *board]) == 0
    out = capsys.readouterr().out
    assert "6 images, RMS reprojection error" in out and f"previous file kept as {cell}.bak" in out
    assert (folder / "cell.toml.bak").read_text() == original
    camera = Workcell.from_toml(cell).camera
    np.testing.assert_allclose(camera.intrinsics, TRUE_CAMERA.intrinsics, rtol=0.01)
    assert (camera.width, camera.height) == (640, 480) and len(camera.distortion) == 5

    table_args = ["calibrate", "table", "--workcell", str(cell), str(folder / "table.png")]
    assert main([*table_args, *PLACEMENT_ARGS, *board]) == 0
    assert "24 corners, RMS reprojection error" in capsys.readouterr().out
    posed = Workcell.from_toml(cell).make_camera()
    detection = detect_corners(table, BOARD)
    projected = posed.project(PLACEMENT.corner_positions(BOARD, detection.ids))
    assert np.abs(projected - (detection.pixels + 0.5)).max() < 0.5
    assert np.linalg.norm(np.subtract(posed.config.position, TRUE_CAMERA.position)) < 0.01

    points = _points_file(folder / "points.csv", [0, 5, 18, 23, 9])
    robot_args = ["calibrate", "robot", "--workcell", str(cell), "--points", str(points)]
    assert main([*robot_args, *PLACEMENT_ARGS, *board]) == 0
    out = capsys.readouterr().out
    assert "5 points, RMS residual" in out and "level, base_yaw 87.9" in out
    robot = Workcell.from_toml(cell).robot
    np.testing.assert_allclose(robot.base_position, TRUE_ROBOT.base_position, atol=0.001)
    assert robot.base_rotation is None and robot.base_yaw == pytest.approx(
        TRUE_ROBOT.base_yaw, abs=1e-3
    )
    # the robot step keeps the camera as the table step wrote it (now in the backup)
    assert Workcell.from_toml(cell).camera == Workcell.from_toml(f"{cell}.bak").camera


def test_robot_over_rtde_with_a_fake_module(session, tmp_path, monkeypatch, capsys):
    """--robot ur://HOST reads one TCP pose per Enter from RTDEReceiveInterface(HOST)."""
    ids = [0, 5, 23]
    table = PLACEMENT.corner_positions(BOARD, ids)
    T = base_transform(TRUE_ROBOT)
    poses = [[*p, 0.0, math.pi, 0.0] for p in (table - T[:3, 3]) @ T[:3, :3]]
    hosts = []

    class Receive:
        def __init__(self, host):
            hosts.append(host)

        def getActualTCPPose(self):  # noqa: N802 (ur_rtde's name)
            return poses.pop(0)

    monkeypatch.setitem(
        sys.modules, "rtde_receive", types.SimpleNamespace(RTDEReceiveInterface=Receive)
    )
    monkeypatch.setattr("builtins.input", lambda prompt="": "")
    out = tmp_path / "robot.toml"
    args = ["calibrate", "robot", "--workcell", str(tmp_path / "none.toml"), "--new", "--out",
            str(out), "--robot", "ur://10.0.0.7", "--corners", "0,5,23", "--board",
            str(session[0] / "board.toml"), *PLACEMENT_ARGS]  # fmt: skip
    assert main(args) == 0
    assert hosts == ["10.0.0.7"] and "3 points, RMS residual 0.00 mm" in capsys.readouterr().out
    np.testing.assert_allclose(
        Workcell.from_toml(out).robot.base_position, TRUE_ROBOT.base_position, atol=1e-9
    )


def test_board_png_and_no_overwrite(tmp_path, capsys):
    """calibrate board writes the PNG at the asked resolution and refuses to replace it."""
    out = tmp_path / "board.png"
    assert main(["calibrate", "board", "--out", str(out), "--dpi", "150"]) == 0
    image = cv2.imread(str(out), cv2.IMREAD_GRAYSCALE)
    ppm = 150 / 0.0254
    assert image.shape == (
        round(0.2 * ppm) + 2 * round(0.01 * ppm),
        round(0.28 * ppm) + 2 * round(0.01 * ppm),
    )
    assert main(["calibrate", "board", "--out", str(out)]) == 2
    assert "file exists" in capsys.readouterr().err
    assert main(["calibrate", "board", "--out", str(out), "--overwrite", "--dpi", "100"]) == 0


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["camera", "--workcell", "{d}/missing.toml", "{d}/x.png"],
         "missing.toml: workcell file not found (pass --new"),
        (["camera", "--workcell", "{d}/cell.toml", "--new", "{d}/blank.png"],
         "only 0 usable image(s), at least 3 are needed (not usable: {d}/blank.png: 0 corners"),
        (["table", "--workcell", "{d}/cell.toml", "--new", "{d}/blank.png"],
         "no calibrated intrinsics"),
        (["robot", "--workcell", "{d}/cell.toml", "--new", "--point", "0:0,0,0", "--point",
          "1:0.04,0,0"], "2 point(s) given, at least 3 non-collinear"),
        (["robot", "--workcell", "{d}/cell.toml", "--new", "--robot", "10.0.0.2", "--corners", "1"],
         "--robot '10.0.0.2' must be ur://HOST"),
        (["robot", "--workcell", "{d}/cell.toml", "--new", "--point", "0:0,0,0", "--point",
          "5:0.2,0,0", "--point", "23:0.2,0.16,0.5"], "exceeds --max-residual 10 mm"),
    ],
)  # fmt: skip
def test_bad_input_exits_2_with_the_reason(tmp_path, capsys, args, message):
    """Each bad input exits with status 2 and an error that names the file or the reason."""
    cv2.imwrite(str(tmp_path / "blank.png"), np.full((480, 640), 128, np.uint8))
    filled = [a.format(d=tmp_path) for a in args]
    assert main(["calibrate", *filled]) == 2
    err = capsys.readouterr().err
    assert err.startswith("forehand calibrate: error: ") and message.format(d=tmp_path) in err
    assert not (tmp_path / "cell.toml").exists()  # nothing written on failure


def test_cli_module_does_not_import_opencv():
    """Loading the calibrate command (as `forehand --help` does) never imports cv2."""
    code = "import sys, forehand.cli.main; forehand.cli.main.build_parser(); print('cv2' in sys.modules)"
    result = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, check=True
    )
    assert result.stdout.strip() == "False"


def test_workcell_written_elsewhere_with_out(session, tmp_path):
    """--out leaves the input file untouched and refuses to replace an existing --out file."""
    cell = tmp_path / "cell.toml"
    cell.write_text(Workcell().to_toml())
    before = cell.read_text()
    photos = [str(p) for p in session[1]]
    out = tmp_path / "calibrated.toml"
    base = ["calibrate", "camera", "--workcell", str(cell), "--out", str(out), *photos,
            "--board", str(session[0] / "board.toml")]  # fmt: skip
    assert main(base) == 0
    assert cell.read_text() == before and not (tmp_path / "cell.toml.bak").exists()
    assert Workcell.from_toml(out).camera.intrinsics is not None
    assert main(base) == 2
    assert dataclasses.replace(Workcell.from_toml(out).camera, intrinsics=None).width == 640
