"""Frozen-dataclass settings <-> TOML: loading with field-naming errors, and writing back.

A run's configuration is a tree of frozen dataclasses. :func:`from_mapping` builds one from a
TOML table and rejects unknown keys by their dotted name (``optim.lr_max: unknown key``) so a
typo never silently falls back to a default; :func:`to_toml` writes the resolved tree back, so
every run folder holds exactly the settings it ran with.

Standard library only, and shared by every part (the forecaster's training config, the workcell,
the planners' settings): it must not import anything from the forehand subpackages.
"""

from __future__ import annotations

import dataclasses
import math
import tomllib
import types
import typing
from pathlib import Path
from typing import Any, TypeVar

T = TypeVar("T")


class SettingsError(ValueError):
    """A settings file or table that does not match the dataclass it configures."""


def from_mapping(cls: type[T], values: dict[str, Any], where: str = "") -> T:
    """Build the dataclass ``cls`` from a (nested) mapping, converting lists to tuples."""
    hints = typing.get_type_hints(cls)
    fields = {field.name: field for field in dataclasses.fields(cls) if field.init}
    unknown = sorted(set(values) - set(fields))
    if unknown:
        names = ", ".join(f"{where}{key}" for key in unknown)
        raise SettingsError(f"{names}: unknown key (known: {', '.join(sorted(fields))})")
    kwargs = {}
    for name, value in values.items():
        kind = hints[name]
        if dataclasses.is_dataclass(kind):
            if not isinstance(value, dict):
                raise SettingsError(f"{where}{name}: expected a table, got {value!r}")
            value = from_mapping(kind, value, f"{where}{name}.")
        else:
            value = _convert(value, kind, f"{where}{name}")
        kwargs[name] = value
    try:
        return cls(**kwargs)
    except (TypeError, ValueError) as error:
        raise SettingsError(f"{where.rstrip('.') or cls.__name__}: {error}") from None


def _convert(value: Any, kind: Any, where: str) -> Any:
    """Lists become tuples; ints are accepted for floats; "none" for optional fields."""
    origin = typing.get_origin(kind)
    args = typing.get_args(kind)
    if origin in (typing.Union, types.UnionType) and type(None) in args:
        if value is None or (isinstance(value, str) and value.lower() == "none"):
            return None
        kind = next(arg for arg in args if arg is not type(None))
        origin, args = typing.get_origin(kind), typing.get_args(kind)
    if dataclasses.is_dataclass(kind):
        if not isinstance(value, dict):
            raise SettingsError(f"{where}: expected a table, got {value!r}")
        return from_mapping(kind, value, f"{where}.")
    if origin is tuple:
        if not isinstance(value, list | tuple):
            raise SettingsError(f"{where}: expected a list, got {value!r}")
        element = args[0] if args else Any
        return tuple(_convert(v, element, f"{where}[{i}]") for i, v in enumerate(value))
    if kind is float and isinstance(value, int) and not isinstance(value, bool):
        return float(value)
    if kind in (float, int, str, bool) and not isinstance(value, kind):
        raise SettingsError(f"{where}: expected {kind.__name__}, got {value!r}")
    return value


def load_toml(
    cls: type[T], path: str | Path, table: str | None = None, what: str = "settings"
) -> T:
    """Load ``cls`` from a TOML file (optionally from one of its tables); ``what`` names the
    kind of file in the error for a missing one (``routine file not found``)."""
    path = Path(path)
    try:
        with path.open("rb") as handle:
            document = tomllib.load(handle)
    except FileNotFoundError:
        raise FileNotFoundError(f"{path}: {what} file not found") from None
    except tomllib.TOMLDecodeError as error:
        raise SettingsError(f"{path}: {error}") from None
    if table is not None:
        if table not in document:
            raise SettingsError(f"{path}: no [{table}] table")
        document = document[table]
    try:
        return from_mapping(cls, document)
    except SettingsError as error:
        raise SettingsError(f"{path}: {error}") from None


def to_toml(settings: Any) -> str:
    """TOML text of a dataclass tree: scalars first, then one table per nested dataclass."""
    return "\n".join(_table_lines(settings, prefix="")) + "\n"


def _table_lines(settings: Any, prefix: str) -> list[str]:
    lines: list[str] = []
    nested: list[tuple[str, Any]] = []
    arrays: list[tuple[str, Any]] = []
    for field in dataclasses.fields(settings):
        value = getattr(settings, field.name)
        if dataclasses.is_dataclass(value):
            nested.append((field.name, value))
        elif isinstance(value, tuple) and value and all(dataclasses.is_dataclass(v) for v in value):
            arrays.append((field.name, value))
        elif value is None:  # TOML has no null; optional fields read "none" back as None
            lines.append(f'{field.name} = "none"')
        else:
            lines.append(f"{field.name} = {_value(value)}")
    for name, value in nested:
        lines += ["", f"[{prefix}{name}]"] + _table_lines(value, f"{prefix}{name}.")
    for name, values in arrays:  # arrays of tables: [[name]] once per element
        for value in values:
            lines += ["", f"[[{prefix}{name}]]"] + _table_lines(value, f"{prefix}{name}.")
    return lines


def _value(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        if math.isinf(value):
            return "inf" if value > 0 else "-inf"
        return repr(value)
    if isinstance(value, str):
        return '"' + value.replace("\\", "\\\\").replace('"', '\\"') + '"'
    if isinstance(value, list | tuple):
        return "[" + ", ".join(_value(v) for v in value) + "]"
    raise TypeError(f"cannot write {value!r} to TOML")
