"""forehand.settings: frozen dataclasses <-> TOML, with errors that name the file and field."""

from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass, field

import pytest

from forehand.settings import SettingsError, from_mapping, load_toml, to_toml


@dataclass(frozen=True)
class Gripper:
    name: str = "jaw"
    width: float = 0.08

    def __post_init__(self) -> None:
        if not self.width > 0:
            raise ValueError(f"width must be positive, got {self.width}")


@dataclass(frozen=True)
class Cell:
    count: int = 3
    speed: float = 1.5
    enabled: bool = True
    limit: float = math.inf
    timeout: float | None = None
    home: tuple[float, ...] = (0.0, -1.5)
    label: str = 'say "hi" \\ there'
    gripper: Gripper = field(default_factory=Gripper)
    spares: tuple[Gripper, ...] = (Gripper("a", 0.1), Gripper("b", 0.2))


def test_round_trip_through_toml_text_is_exact():
    """to_toml then from_mapping gives back an equal tree: inf, None, quotes, nested tables,
    arrays of tables, tuples."""
    cell = Cell(count=7, timeout=None, limit=-math.inf, home=(1.25, 2.0, 3.0))
    text = to_toml(cell)
    assert 'timeout = "none"' in text and "limit = -inf" in text and "[[spares]]" in text
    assert from_mapping(Cell, tomllib.loads(text)) == cell
    with_timeout = Cell(timeout=0.5)
    assert from_mapping(Cell, tomllib.loads(to_toml(with_timeout))) == with_timeout


def test_lists_become_tuples_and_ints_floats():
    """TOML arrays load as tuples and an integer is accepted where a float belongs."""
    cell = from_mapping(Cell, {"home": [1, 2], "speed": 2})
    assert cell.home == (1, 2) and isinstance(cell.home, tuple)
    assert cell.speed == 2.0 and isinstance(cell.speed, float)


def test_unknown_key_names_its_dotted_path():
    with pytest.raises(
        SettingsError, match=r"^gripper\.colour: unknown key \(known: name, width\)$"
    ):
        from_mapping(Cell, {"gripper": {"colour": "red"}})


def test_wrong_type_names_the_field():
    with pytest.raises(SettingsError, match=r"^count: expected int, got 'three'$"):
        from_mapping(Cell, {"count": "three"})
    with pytest.raises(SettingsError, match=r"^home\[1\]: expected float, got 'x'$"):
        from_mapping(Cell, {"home": [1.0, "x"]})
    with pytest.raises(SettingsError, match=r"^gripper: expected a table, got 3$"):
        from_mapping(Cell, {"gripper": 3})


def test_bad_toml_field_names_the_file_and_field(tmp_path):
    """A value __post_init__ rejects is reported with the file and the nested table's name."""
    path = tmp_path / "cell.toml"
    path.write_text("count = 2\n[gripper]\nwidth = -1.0\n")
    with pytest.raises(SettingsError) as error:
        load_toml(Cell, path)
    assert str(error.value) == f"{path}: gripper: width must be positive, got -1.0"


def test_toml_syntax_error_names_the_file_and_line(tmp_path):
    path = tmp_path / "broken.toml"
    path.write_text("count = 2\nspeed = = 1\n")
    with pytest.raises(SettingsError, match=r"broken\.toml: .*line 2"):
        load_toml(Cell, path)


def test_missing_file_and_missing_table_are_named(tmp_path):
    with pytest.raises(FileNotFoundError, match=r"nowhere\.toml: settings file not found"):
        load_toml(Cell, tmp_path / "nowhere.toml")
    path = tmp_path / "cell.toml"
    path.write_text("[other]\ncount = 1\n")
    with pytest.raises(SettingsError, match=r"cell\.toml: no \[cell\] table"):
        load_toml(Cell, path, table="cell")
    path.write_text("[cell]\ncount = 1\n")
    assert load_toml(Cell, path, table="cell") == Cell(count=1)
