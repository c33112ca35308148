"""forehand's own JSON formats: TSPTW instances, D-TSPTW instances and solutions.

Three documents, each tagged by its ``"format"`` key::

    {"format": "forehand.tsptw/1", "name": ..., "durations": [[...], ...],
     "windows": [[[a, b], ...], ...],            # one list of windows per node, depot first
     "service_times": [...]}                     # optional (absent or null = not given)

    {"format": "forehand.dtsptw/1", "name": ..., "durations": [[...], ...],
     "cycles": [{"nodes": [0, ...], "windows": [[[a, b], ...], ...]}, ...]}

    {"format": "forehand.solution/1", "instance": ..., "solver": ..., "tour": [...],
     "cost": ..., "feasible": ..., "runtime": ..., "seed": ...,
     "late_nodes": {"node": lateness, ...}}      # JSON keys are strings; read back as ints

Infinity: JSON has no literal for it, so an infinite number (in practice an open due time) is
written as the *string* ``"inf"`` (``"-inf"`` for minus infinity) and read back as ``math.inf``.
NaN is never written and the literals ``NaN``/``Infinity`` some encoders emit are rejected.
Finite numbers are written with Python's shortest round-trip repr (integral values as
integers), so ``read(write(x))`` reproduces every float bit for bit.

Writers refuse to replace an existing file unless ``overwrite=True`` and write atomically
(:mod:`forehand.atomic`: a temporary file in the same folder, then a rename), so a crash never
leaves half a file.
Readers raise :class:`~forehand.sequencing.read.InstanceFormatError` naming the file and the
field, e.g. ``inst.json: windows[3][0]: ready time 5 is after due time 2``.
"""

from __future__ import annotations

import json
import math
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from forehand.atomic import file_exists_error, write_atomic

from .dynamic import Cycle, DynamicInstance
from .plan import Plan, evaluate
from .problem import ProblemData
from .read import InstanceFormatError
from .result import Result

INSTANCE_FORMAT = "forehand.tsptw/1"
DYNAMIC_FORMAT = "forehand.dtsptw/1"
SOLUTION_FORMAT = "forehand.solution/1"

_INSTANCE_KEYS = {"format", "name", "durations", "windows", "service_times"}
_DYNAMIC_KEYS = {"format", "name", "durations", "cycles"}
_CYCLE_KEYS = {"nodes", "windows"}
_SOLUTION_KEYS = {
    "format",
    "instance",
    "solver",
    "tour",
    "cost",
    "feasible",
    "runtime",
    "seed",
    "late_nodes",
}


@dataclass(frozen=True)
class Solution:
    """A solution file read back: what a solver reported, to be checked against an instance."""

    instance: str
    solver: str
    tour: tuple[int, ...]
    cost: float
    feasible: bool
    runtime: float
    seed: int
    late_nodes: dict[int, float] = field(default_factory=dict)

    def evaluate(self, data: ProblemData) -> Plan:
        """Re-time the stored tour on ``data`` (raises ``ValueError`` if it is not a tour of it)."""
        return evaluate(data, self.tour)

    def verify(self, data: ProblemData, tolerance: float = 1e-6) -> Plan:
        """Re-evaluate and raise ``ValueError`` unless cost and feasibility match the file."""
        plan = self.evaluate(data)
        if abs(plan.cost - self.cost) > tolerance * max(1.0, abs(self.cost)):
            raise ValueError(
                f"solution for {self.instance!r}: file says cost {self.cost!r}, "
                f"the tour evaluates to {plan.cost!r}"
            )
        if plan.feasible != self.feasible:
            raise ValueError(
                f"solution for {self.instance!r}: file says feasible={self.feasible}, "
                f"the tour evaluates to feasible={plan.feasible} (late: {plan.late_nodes})"
            )
        return plan


# ----------------------------------------------------------------------------- writers


def write_instance_json(data: ProblemData, path: str | Path, *, overwrite: bool = False) -> Path:
    """Write ``data`` as a ``forehand.tsptw/1`` document; returns the path written."""
    document: dict[str, Any] = {
        "format": INSTANCE_FORMAT,
        "name": data.name,
        "durations": _matrix_out(data.durations),
        "windows": _windows_out(data.windows),
    }
    if data.service_times is not None:
        document["service_times"] = [_number_out(x) for x in data.service_times]
    return _write_document(document, path, overwrite)


def write_dynamic_json(inst: DynamicInstance, path: str | Path, *, overwrite: bool = False) -> Path:
    """Write a D-TSPTW as a ``forehand.dtsptw/1`` document; returns the path written."""
    document = {
        "format": DYNAMIC_FORMAT,
        "name": inst.name,
        "durations": _matrix_out(inst.durations),
        "cycles": [
            {"nodes": list(cycle.nodes), "windows": _windows_out(cycle.windows)}
            for cycle in inst.cycles
        ],
    }
    return _write_document(document, path, overwrite)


def write_solution_json(
    result: Result, path: str | Path, instance_name: str, *, overwrite: bool = False
) -> Path:
    """Write a solver's ``Result`` as a ``forehand.solution/1`` document; returns the path."""
    return _write_document(solution_dict(result, instance_name), path, overwrite)


def solution_dict(result: Result, instance_name: str) -> dict:
    """The ``forehand.solution/1`` document of a ``Result``, as a JSON-ready dict."""
    plan = result.plan
    return {
        "format": SOLUTION_FORMAT,
        "instance": instance_name,
        "solver": result.solver,
        "tour": [int(c) for c in plan.tour],
        "cost": _number_out(plan.cost),
        "feasible": bool(plan.feasible),
        "runtime": _number_out(result.runtime),
        "seed": int(result.seed),
        "late_nodes": {str(node): _number_out(late) for node, late in plan.late_nodes.items()},
    }


def _number_out(value: float) -> int | float | str:
    value = float(value)
    if math.isnan(value):
        raise ValueError("NaN cannot be written to a forehand JSON file")
    if math.isinf(value):
        return "inf" if value > 0 else "-inf"
    # Integral values as ints keep the files readable; below 2**53 the conversion is exact,
    # and -0.0 stays a float so its sign survives.
    if value.is_integer() and abs(value) < 2**53 and math.copysign(1.0, value) > 0:
        return int(value)
    return value


def _matrix_out(matrix: np.ndarray) -> list[list[int | float | str]]:
    return [[_number_out(x) for x in row] for row in np.asarray(matrix)]


def _windows_out(windows: Any) -> list[list[list[int | float | str]]]:
    return [[[_number_out(a), _number_out(b)] for a, b in ws] for ws in windows]


def _write_document(document: dict[str, Any], path: str | Path, overwrite: bool) -> Path:
    path = Path(path)
    # Serialise first: an unserialisable value must fail before anything touches the disk.
    text = _dumps(document)
    if not overwrite and path.exists():
        raise file_exists_error(path)
    return write_atomic(path, text, overwrite=overwrite)


def _dumps(document: dict[str, Any]) -> str:
    """JSON with one key per line and one matrix row / node / cycle per line.

    ``indent=`` would put every matrix entry on its own line (160,000 lines for 400 nodes).
    """

    def compact(value: Any) -> str:
        return json.dumps(value, allow_nan=False, separators=(", ", ": "))

    lines = []
    for key, value in document.items():
        if isinstance(value, list) and value and isinstance(value[0], list | dict):
            rows = ",\n".join(f"  {compact(item)}" for item in value)
            text = f"[\n{rows}\n ]"
        else:
            text = compact(value)
        lines.append(f" {compact(key)}: {text}")
    return "{\n" + ",\n".join(lines) + "\n}\n"


# ----------------------------------------------------------------------------- readers


def read_instance_json(path: str | Path) -> ProblemData:
    """Read a ``forehand.tsptw/1`` document (a missing ``name`` defaults to the file name)."""
    path = Path(path)
    document = _load_document(path, INSTANCE_FORMAT, _INSTANCE_KEYS)
    fields = _Fields(path)
    name = fields.text(document, "name") if "name" in document else path.name
    durations = fields.matrix(_required(path, document, "durations"), "durations")
    num_nodes = durations.shape[0]
    windows = fields.node_windows(_required(path, document, "windows"), "windows", num_nodes)
    service = None
    if document.get("service_times") is not None:
        service = fields.vector(document["service_times"], "service_times", num_nodes)
        bad = np.flatnonzero(~np.isfinite(service) | (service < 0))
        if bad.size:
            k = int(bad[0])
            raise fields.error(f"service_times[{k}]", f"{service[k]} is not a finite time >= 0")
    return _construct(path, lambda: ProblemData(durations, windows, name, service))


def read_dynamic_json(path: str | Path) -> DynamicInstance:
    """Read a ``forehand.dtsptw/1`` document (a missing ``name`` defaults to the file name)."""
    path = Path(path)
    document = _load_document(path, DYNAMIC_FORMAT, _DYNAMIC_KEYS)
    fields = _Fields(path)
    name = fields.text(document, "name") if "name" in document else path.name
    durations = fields.matrix(_required(path, document, "durations"), "durations")
    raw_cycles = _required(path, document, "cycles")
    if not isinstance(raw_cycles, list) or not raw_cycles:
        raise fields.error("cycles", "expected a non-empty list of cycles")
    cycles = [
        fields.cycle(raw, f"cycles[{k}]", durations.shape[0]) for k, raw in enumerate(raw_cycles)
    ]
    return _construct(path, lambda: DynamicInstance(durations, tuple(cycles), name))


def read_solution_json(path: str | Path) -> Solution:
    """Read a ``forehand.solution/1`` document; check it with :meth:`Solution.verify`."""
    path = Path(path)
    document = _load_document(path, SOLUTION_FORMAT, _SOLUTION_KEYS)
    fields = _Fields(path)
    for key in sorted(_SOLUTION_KEYS):
        _required(path, document, key)
    tour = fields.int_list(document["tour"], "tour")
    if len(set(tour)) != len(tour):
        raise fields.error("tour", "visits a node twice")
    feasible = document["feasible"]
    if not isinstance(feasible, bool):
        raise fields.error("feasible", f"expected true or false, got {feasible!r}")
    late = document["late_nodes"]
    if not isinstance(late, dict):
        raise fields.error("late_nodes", "expected an object {node: lateness}")
    late_nodes = {}
    for key, value in late.items():
        if not (key.isascii() and key.isdigit()):
            raise fields.error(f"late_nodes[{key!r}]", "node ids must be non-negative integers")
        late_nodes[int(key)] = fields.number(value, f"late_nodes[{key!r}]")
    return Solution(
        instance=fields.text(document, "instance"),
        solver=fields.text(document, "solver"),
        tour=tuple(tour),
        cost=fields.number(document["cost"], "cost"),
        feasible=feasible,
        runtime=fields.number(document["runtime"], "runtime"),
        seed=fields.integer(document["seed"], "seed"),
        late_nodes=late_nodes,
    )


def _reject_constant(name: str) -> float:
    # json accepts NaN/Infinity/-Infinity by default; they are not JSON and not our inf marker.
    raise ValueError(f'{name} is not valid JSON; write infinity as the string "inf"')


def _load_document(path: Path, expected_format: str, allowed_keys: set[str]) -> dict[str, Any]:
    if not path.exists():
        raise FileNotFoundError(f"{path}: no such file")
    if path.is_dir():
        raise InstanceFormatError(f"{path}: is a directory, expected a JSON file")
    try:
        text = path.read_text(encoding="utf-8")
    except UnicodeDecodeError as error:
        raise InstanceFormatError(f"{path}: not UTF-8 text ({error})") from None
    if not text.strip():
        raise InstanceFormatError(f"{path}: empty file, expected a JSON object")
    try:
        document = json.loads(text, parse_constant=_reject_constant)
    except json.JSONDecodeError as error:
        raise InstanceFormatError(
            f"{path}:{error.lineno}: invalid JSON: {error.msg} (column {error.colno})"
        ) from None
    except ValueError as error:  # from _reject_constant
        raise InstanceFormatError(f"{path}: {error}") from None
    if not isinstance(document, dict):
        raise InstanceFormatError(f"{path}: expected a JSON object, got {type(document).__name__}")
    tag = _required(path, document, "format")
    if tag != expected_format:
        raise InstanceFormatError(f"{path}: format: expected {expected_format!r}, got {tag!r}")
    unknown = sorted(set(document) - allowed_keys)
    if unknown:
        raise InstanceFormatError(
            f"{path}: unknown key {unknown[0]!r} (allowed: {', '.join(sorted(allowed_keys))})"
        )
    return document


def _required(path: Path, document: dict[str, Any], key: str, where: str = "") -> Any:
    if key not in document:
        raise InstanceFormatError(f"{path}: {where}missing key {key!r}")
    return document[key]


def _construct(path: Path, build: Callable[[], Any]) -> Any:
    # Fields are checked above with their exact location; whatever the data classes still
    # reject (e.g. overlapping windows found by their own checks) is reported against the file.
    try:
        return build()
    except ValueError as error:
        raise InstanceFormatError(f"{path}: {error}") from None


def _format(value: float) -> str:
    return str(int(value)) if value.is_integer() else repr(value)


class _Fields:
    """Typed access to a parsed document; every error carries the file and the field path."""

    def __init__(self, path: Path) -> None:
        self.path = path

    def error(self, where: str, message: str) -> InstanceFormatError:
        return InstanceFormatError(f"{self.path}: {where}: {message}")

    def text(self, document: dict[str, Any], key: str) -> str:
        value = document[key]
        if not isinstance(value, str):
            raise self.error(key, f"expected a string, got {value!r}")
        return value

    def number(self, value: Any, where: str) -> float:
        if isinstance(value, bool) or not isinstance(value, int | float | str):
            raise self.error(where, f"expected a number, got {value!r}")
        if isinstance(value, str):
            if value not in ("inf", "-inf"):
                raise self.error(where, f'expected a number or "inf", got {value!r}')
            return math.inf if value == "inf" else -math.inf
        return float(value)

    def integer(self, value: Any, where: str) -> int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise self.error(where, f"expected an integer, got {value!r}")
        return value

    def int_list(self, value: Any, where: str) -> list[int]:
        if not isinstance(value, list):
            raise self.error(where, f"expected a list of node ids, got {value!r}")
        return [self.integer(v, f"{where}[{k}]") for k, v in enumerate(value)]

    def vector(self, value: Any, where: str, size: int) -> np.ndarray:
        if not isinstance(value, list):
            raise self.error(where, f"expected a list of {size} numbers")
        if len(value) != size:
            raise self.error(where, f"expected {size} entries (one per node), got {len(value)}")
        return np.array([self.number(v, f"{where}[{k}]") for k, v in enumerate(value)])

    def matrix(self, value: Any, where: str) -> np.ndarray:
        if not isinstance(value, list) or not value:
            raise self.error(where, "expected a non-empty square matrix (list of rows)")
        size = len(value)
        matrix = np.empty((size, size))
        for i, row in enumerate(value):
            if not isinstance(row, list):
                raise self.error(f"{where}[{i}]", f"expected a row of {size} numbers")
            if len(row) != size:
                raise self.error(
                    f"{where}[{i}]", f"row has {len(row)} entries, expected {size} ({size} rows)"
                )
            for j, entry in enumerate(row):
                x = self.number(entry, f"{where}[{i}][{j}]")
                if not math.isfinite(x):
                    raise self.error(f"{where}[{i}][{j}]", f"travel time must be finite, got {x}")
                if x < 0:
                    raise self.error(f"{where}[{i}][{j}]", f"travel time {_format(x)} is negative")
                matrix[i, j] = x
        return matrix

    def node_windows(
        self, value: Any, where: str, num_nodes: int
    ) -> tuple[tuple[tuple[float, float], ...], ...]:
        if not isinstance(value, list):
            raise self.error(where, "expected one list of [ready, due] windows per node")
        if len(value) != num_nodes:
            raise self.error(
                where, f"expected {num_nodes} entries (one per node), got {len(value)}"
            )
        return tuple(self.windows(ws, f"{where}[{node}]") for node, ws in enumerate(value))

    def windows(self, value: Any, where: str) -> tuple[tuple[float, float], ...]:
        if not isinstance(value, list) or not value:
            raise self.error(where, "expected a non-empty list of [ready, due] windows")
        windows: list[tuple[float, float]] = []
        for k, pair in enumerate(value):
            here = f"{where}[{k}]"
            if not isinstance(pair, list) or len(pair) != 2:
                raise self.error(here, f"expected a [ready, due] pair, got {pair!r}")
            a = self.number(pair[0], here)
            b = self.number(pair[1], here)
            if not math.isfinite(a) or a < 0:
                raise self.error(here, f"ready time {_format(a)} must be finite and >= 0")
            if a > b:
                raise self.error(here, f"ready time {_format(a)} is after due time {_format(b)}")
            if windows and a <= windows[-1][1]:
                raise self.error(
                    here,
                    f"window starts at {_format(a)}, before the previous one ends at "
                    f"{_format(windows[-1][1])}; windows must be sorted and disjoint",
                )
            windows.append((a, b))
        return tuple(windows)

    def cycle(self, value: Any, where: str, num_nodes: int) -> Cycle:
        if not isinstance(value, dict):
            raise self.error(where, 'expected an object {"nodes": [...], "windows": [...]}')
        for key in ("nodes", "windows"):
            _required(self.path, value, key, f"{where}: ")
        unknown = sorted(set(value) - _CYCLE_KEYS)
        if unknown:
            raise self.error(where, f"unknown key {unknown[0]!r} (allowed: nodes, windows)")
        nodes = self.int_list(value["nodes"], f"{where}.nodes")
        if not nodes or nodes[0] != 0:
            raise self.error(f"{where}.nodes", "must start with the depot (node 0)")
        for k, node in enumerate(nodes):
            if not 0 <= node < num_nodes:
                raise self.error(f"{where}.nodes[{k}]", f"node {node} outside 0..{num_nodes - 1}")
        windows = self.node_windows(value["windows"], f"{where}.windows", len(nodes))
        try:
            return Cycle(tuple(nodes), windows)
        except ValueError as error:
            raise self.error(where, str(error)) from None


__all__ = [
    "DYNAMIC_FORMAT",
    "INSTANCE_FORMAT",
    "SOLUTION_FORMAT",
    "Solution",
    "read_dynamic_json",
    "read_instance_json",
    "read_solution_json",
    "write_dynamic_json",
    "write_instance_json",
    "write_solution_json",
]
