"""The workcell description: defaults, TOML round trip, errors that name the field."""

import pytest

from forehand.hrc.cell.camera import CameraConfig
from forehand.hrc.cell.workcell import Workcell, Workpiece


def test_default_is_the_papers_cell():
    """Four workpieces in a row on a 1.5 x 0.8 m table, all seen by the camera in one row."""
    cell = Workcell()
    assert [w.position for w in cell.workpieces] == [
        (-0.45, 0.0),
        (-0.15, 0.0),
        (0.15, 0.0),
        (0.45, 0.0),
    ]
    pixels = cell.workpiece_pixels()
    assert (pixels[:, 0] == sorted(pixels[:, 0])).all()
    assert abs(pixels[:, 1] - pixels[0, 1]).max() < 1e-9


def test_toml_round_trip(tmp_path):
    """to_toml then from_toml gives back an equal workcell, 20 workpieces included."""
    pieces = tuple(
        Workpiece(f"p{i}", (-0.6 + 0.13 * (i % 10), -0.1 + 0.2 * (i // 10)), size=0.06)
        for i in range(20)
    )
    cell = Workcell(workpieces=pieces)
    path = tmp_path / "cell.toml"
    path.write_text(cell.to_toml())
    assert Workcell.from_toml(path) == cell


def test_workpiece_off_the_table_is_named():
    """A footprint beyond the table edge names the workpiece."""
    with pytest.raises(ValueError, match=r"workpieces\[1\] \(far\): footprint .* off the table"):
        Workcell(workpieces=(Workpiece("a", (0.0, 0.0)), Workpiece("far", (0.74, 0.0))))


def test_overlapping_workpieces_are_named():
    """Two footprints that intersect are refused, naming both."""
    with pytest.raises(ValueError, match=r"workpieces\[1\] \(b\): overlaps workpieces\[0\] \(a\)"):
        Workcell(workpieces=(Workpiece("a", (0.0, 0.0)), Workpiece("b", (0.05, 0.05))))


def test_workpiece_out_of_reach_is_named():
    """An inspection point beyond the UR10e's 1.3 m reach is refused with the distance."""
    cell = Workcell()
    robot = cell.robot.__class__(base_position=(0.0, 1.6, 0.0))
    with pytest.raises(
        ValueError, match=r"workpieces\[0\] \(wp0\): .* m from the robot's shoulder"
    ):
        Workcell(robot=robot)


def test_camera_that_sees_no_table_is_refused():
    """A camera looking away from the table is an error naming the camera."""
    away = CameraConfig(position=(0.0, 0.0, 1.3), look_at=(0.0, 0.0, 2.3), up=(0.0, 1.0, 0.0))
    with pytest.raises(ValueError, match="camera"):
        Workcell(camera=away)


def test_bad_field_in_a_file_names_file_and_field(tmp_path):
    """A negative service time in TOML names the file and the workpiece field."""
    path = tmp_path / "cell.toml"
    path.write_text('[[workpieces]]\nname = "a"\nposition = [0.0, 0.0]\nservice_time = -1.0\n')
    with pytest.raises(ValueError, match=r"cell.toml.*service_time must be non-negative"):
        Workcell.from_toml(path)
