"""forehand's JSON formats: exact round trips, infinity, overwrite refusal, malformed files."""

from __future__ import annotations

import json
import math
import os
from pathlib import Path

import numpy as np
import pytest

from forehand.sequencing.dynamic import Cycle, DynamicInstance
from forehand.sequencing.io_json import (
    Solution,
    read_dynamic_json,
    read_instance_json,
    read_solution_json,
    write_dynamic_json,
    write_instance_json,
    write_solution_json,
)
from forehand.sequencing.plan import Plan, evaluate
from forehand.sequencing.problem import ProblemData
from forehand.sequencing.read import InstanceFormatError, read
from forehand.sequencing.result import Result

SHARED = Path(__file__).resolve().parents[3] / "shared"

# Values chosen to break naive float formatting: non-representable decimals, tiny, huge.
AWKWARD = np.array(
    [
        [0.0, 0.1, 1 / 3, 2.0**60],
        [1e-300, 0.0, 7.0, 123456.789012345678],
        [np.nextafter(1.0, 2.0), 5e-324, 0.0, 3.0],
        [2.0, 2.0**53 + 2, 9.5, 0.0],
    ]
)


def _awkward_problem(name: str = "awkward") -> ProblemData:
    windows = (
        ((0.0, math.inf),),
        ((0.5, 1.25), (2.0, 3.0), (1e9, math.inf)),
        ((0.1, 0.30000000000000004),),
        ((0.0, 1e308),),
    )
    return ProblemData(AWKWARD, windows, name, service_times=np.array([0.0, 0.1, 2.5, 1e-9]))


def _same_problem(a: ProblemData, b: ProblemData) -> bool:
    same_service = (a.service_times is None and b.service_times is None) or (
        a.service_times is not None
        and b.service_times is not None
        and np.array_equal(a.service_times, b.service_times)
    )
    return (
        np.array_equal(a.durations, b.durations)
        and a.windows == b.windows
        and a.name == b.name
        and same_service
    )


def test_instance_round_trip_is_exact(tmp_path):
    """Writing then reading an instance reproduces every float bit for bit, inf included."""
    data = _awkward_problem()
    path = write_instance_json(data, tmp_path / "a.json")
    back = read_instance_json(path)
    assert _same_problem(data, back)
    assert back.windows[1][2][1] == math.inf


def test_benchmark_instance_round_trip_and_read_dispatch(tmp_path):
    """A real-valued benchmark instance survives the round trip, and read() accepts .json."""
    data = read(SHARED / "tsptw" / "SolomonPotvinBengio" / "rc_201.1.txt")
    path = write_instance_json(data, tmp_path / "rc.json")
    assert _same_problem(data, read(path))


def test_infinity_is_written_as_string_and_file_is_strict_json(tmp_path):
    """Infinite due times are written as the string "inf"; the file has no NaN/Infinity literal."""
    path = write_instance_json(_awkward_problem(), tmp_path / "inf.json")

    def refuse(name: str) -> None:
        raise AssertionError(f"non-standard literal {name}")

    document = json.loads(path.read_text(), parse_constant=refuse)
    assert document["windows"][0] == [[0, "inf"]]
    assert document["format"] == "forehand.tsptw/1"


def test_dynamic_round_trip_is_exact(tmp_path):
    """A D-TSPTW with several cycles, multi-windows and inf round-trips exactly."""
    inst = DynamicInstance(
        AWKWARD,
        (
            Cycle((0, 1, 2, 3), (((0.0, math.inf),),) * 4),
            Cycle((0, 3), (((0.0, 50.0),), ((0.25, 1.0), (4.0, 1 / 3 + 4)))),
        ),
        name="dyn",
    )
    back = read_dynamic_json(write_dynamic_json(inst, tmp_path / "d.json"))
    assert np.array_equal(back.durations, inst.durations) and back.name == "dyn"
    assert [c.nodes for c in back.cycles] == [c.nodes for c in inst.cycles]
    assert [c.windows for c in back.cycles] == [c.windows for c in inst.cycles]


def _result(data: ProblemData, tour, solver="gvns", seed=7, runtime=0.123) -> Result:
    return Result(plan=evaluate(data, tour), runtime=runtime, solver=solver, seed=seed)


def test_solution_round_trip_and_verify(tmp_path):
    """A solution file keeps every field and re-evaluates to its own cost and feasibility."""
    data = read(SHARED / "tsptw" / "SolomonPotvinBengio" / "rc_201.1.txt")
    tour = tuple(range(1, data.num_nodes))
    result = _result(data, tour)
    path = write_solution_json(result, tmp_path / "s.json", data.name)
    back = read_solution_json(path)
    assert isinstance(back, Solution)
    assert back.tour == tour and back.cost == result.cost and back.solver == "gvns"
    assert back.seed == 7 and back.runtime == 0.123 and back.instance == data.name
    assert back.feasible == result.is_feasible()
    assert back.late_nodes == result.plan.late_nodes  # int keys again, exact floats
    assert back.late_nodes, "identity tour of rc_201.1 is expected to be late somewhere"
    plan = back.verify(data)
    assert plan.cost == result.cost


def test_solution_verify_detects_tampering(tmp_path):
    """verify raises when the stored cost or feasibility does not match the instance."""
    data = ProblemData.from_windows([[0, 4], [6, 0]], [0, 0], [50, 50], name="two")
    path = write_solution_json(_result(data, (1,)), tmp_path / "s.json", "two")
    document = json.loads(path.read_text())
    document["cost"] = 9
    path.write_text(json.dumps(document))
    with pytest.raises(ValueError, match="cost 9"):
        read_solution_json(path).verify(data)
    document["cost"], document["feasible"] = 10, False
    path.write_text(json.dumps(document))
    with pytest.raises(ValueError, match="feasible=False"):
        read_solution_json(path).verify(data)


def test_writers_refuse_to_overwrite(tmp_path):
    """Writers raise FileExistsError naming the path and leave the old file untouched."""
    data = _awkward_problem()
    target = tmp_path / "x.json"
    target.write_text("precious")
    inst = DynamicInstance(AWKWARD, (Cycle((0,), (((0.0, 1.0),),)),))
    result = _result(ProblemData.from_windows([[0]], [0], [1]), ())
    for write in (
        lambda **kw: write_instance_json(data, target, **kw),
        lambda **kw: write_dynamic_json(inst, target, **kw),
        lambda **kw: write_solution_json(result, target, "i", **kw),
    ):
        with pytest.raises(FileExistsError, match="x.json"):
            write()
        assert target.read_text() == "precious"
    write_instance_json(data, target, overwrite=True)
    assert _same_problem(read_instance_json(target), data)
    assert sorted(os.listdir(tmp_path)) == ["x.json"]  # no temporary files left behind


def test_failed_write_leaves_nothing(tmp_path):
    """A value JSON cannot hold (NaN cost) fails before any file, temporary or final, appears."""
    plan = evaluate(ProblemData.from_windows([[0]], [0], [1]), ())
    broken = Plan(plan.tour, plan.arrival, plan.start, plan.lateness, math.nan)
    with pytest.raises(ValueError, match="NaN"):
        write_solution_json(Result(broken, 0.0, "x"), tmp_path / "s.json", "i")
    assert os.listdir(tmp_path) == []


GOOD = {
    "format": "forehand.tsptw/1",
    "name": "t",
    "durations": [[0, 1, 1, 1], [1, 0, 1, 1], [1, 1, 0, 1], [1, 1, 1, 0]],
    "windows": [[[0, 100]], [[0, 9]], [[0, 9]], [[0, 9], [20, "inf"]]],
}


def _variant(**changes) -> str:
    document = {k: v for k, v in GOOD.items() if changes.get(k, 0) is not None}
    document.update({k: v for k, v in changes.items() if v is not None})
    return json.dumps(document)


MALFORMED_INSTANCES = {
    "a_after_b": (
        _variant(windows=[[[0, 100]], [[0, 9]], [[0, 9]], [[5, 2]]]),
        r"a_after_b\.json: windows\[3\]\[0\]: ready time 5 is after due time 2$",
    ),
    "wrong_format": (_variant(format="forehand.dtsptw/1"), r"format: expected 'forehand.tsptw/1'"),
    "missing_durations": (
        _variant(durations=None),
        r"missing_durations\.json: missing key 'durations'",
    ),
    "missing_format": (_variant(format=None), r"missing key 'format'"),
    "few_rows": (_variant(durations=[[0, 1], [1, 0]]), r"windows: expected 2 entries .*got 4"),
    "short_row": (
        _variant(durations=[[0, 1, 1, 1], [1, 0, 1], [1, 1, 0, 1], [1, 1, 1, 0]]),
        r"durations\[1\]: row has 3 entries, expected 4",
    ),
    "negative": (
        _variant(durations=[[0, 1, 1, 1], [1, 0, -2, 1], [1, 1, 0, 1], [1, 1, 1, 0]]),
        r"durations\[1\]\[2\]: travel time -2 is negative",
    ),
    "text_entry": (
        _variant(durations=[[0, "x", 1, 1], [1, 0, 1, 1], [1, 1, 0, 1], [1, 1, 1, 0]]),
        r"durations\[0\]\[1\]: expected a number",
    ),
    "inf_duration": (
        _variant(durations=[[0, "inf", 1, 1], [1, 0, 1, 1], [1, 1, 0, 1], [1, 1, 1, 0]]),
        r"durations\[0\]\[1\]: travel time must be finite",
    ),
    "overlap": (
        _variant(windows=[[[0, 100]], [[0, 9], [5, 12]], [[0, 9]], [[0, 9]]]),
        r"windows\[1\]\[1\]: .*sorted and disjoint",
    ),
    "no_window": (
        _variant(windows=[[[0, 100]], [], [[0, 9]], [[0, 9]]]),
        r"windows\[1\]: expected a non-empty",
    ),
    "flat_window": (  # [a, b] instead of [[a, b]] for the depot
        _variant(windows=[[0, 100], [[0, 9]], [[0, 9]], [[0, 9]]]),
        r"windows\[0\]\[0\]: expected a \[ready, due\] pair",
    ),
    "unknown_key": (_variant(service_time=[0, 0, 0, 0]), r"unknown key 'service_time'"),
    "bad_service": (_variant(service_times=[0, 0, -1, 0]), r"service_times\[2\]"),
    "not_object": ("[1, 2]", r"not_object\.json: expected a JSON object, got list"),
    "empty": ("", r"empty\.json: empty file"),
    "nan_literal": (
        _variant().replace('"inf"', "NaN"),
        r"nan_literal\.json: NaN is not valid JSON",
    ),
    "invalid_json": (
        '{\n "format": "forehand.tsptw/1",\n "name": \n}',
        r"invalid_json\.json:4: invalid JSON",
    ),
}


@pytest.mark.parametrize("case", sorted(MALFORMED_INSTANCES))
def test_malformed_instance_errors_name_file_and_field(tmp_path, case):
    """A malformed instance file raises InstanceFormatError naming the file and the field."""
    text, pattern = MALFORMED_INSTANCES[case]
    path = tmp_path / f"{case}.json"
    path.write_text(text)
    with pytest.raises(InstanceFormatError, match=pattern):
        read_instance_json(path)


def test_good_instance_document_parses(tmp_path):
    """The template of the malformed cases is itself valid (so each case breaks one thing)."""
    path = tmp_path / "good.json"
    path.write_text(_variant())
    data = read_instance_json(path)
    assert data.num_nodes == 4 and data.windows[3] == ((0.0, 9.0), (20.0, math.inf))


def _dynamic_text(cycles) -> str:
    document = {"format": "forehand.dtsptw/1", "name": "d", "durations": [[0, 1], [1, 0]]}
    return json.dumps({**document, "cycles": cycles})


ONE = [[0, 1]]  # a single window [0, 1]

MALFORMED_DYNAMIC = {
    "no_depot": (
        [{"nodes": [1], "windows": [ONE]}],
        r"cycles\[0\]\.nodes: must start with the depot",
    ),
    "out_of_range": (
        [{"nodes": [0, 2], "windows": [ONE, ONE]}],
        r"cycles\[0\]\.nodes\[1\]: node 2 outside 0..1",
    ),
    "window_count": (
        [{"nodes": [0, 1], "windows": [ONE]}],
        r"cycles\[0\]\.windows: expected 2 entries",
    ),
    "missing_nodes": ([{"windows": [ONE]}], r"cycles\[0\]: missing key 'nodes'"),
    "no_cycles": ([], r"cycles: expected a non-empty list"),
    "duplicate": ([{"nodes": [0, 1, 1], "windows": [ONE] * 3}], r"cycles\[0\]: .*twice"),
    "bad_window": (
        [{"nodes": [0], "windows": [[[3, 1]]]}],
        r"cycles\[0\]\.windows\[0\]\[0\]: ready time 3 is after",
    ),
}


@pytest.mark.parametrize("case", sorted(MALFORMED_DYNAMIC))
def test_malformed_dynamic_errors_name_file_and_field(tmp_path, case):
    """A malformed D-TSPTW file raises InstanceFormatError naming the file and the cycle field."""
    cycles, pattern = MALFORMED_DYNAMIC[case]
    path = tmp_path / f"{case}.json"
    path.write_text(_dynamic_text(cycles))
    with pytest.raises(InstanceFormatError, match=f"{case}\\.json: {pattern}"):
        read_dynamic_json(path)


@pytest.mark.parametrize(
    "change, pattern",
    [
        ({"feasible": "yes"}, r"feasible: expected true or false"),
        ({"tour": [1, 1]}, r"tour: visits a node twice"),
        ({"late_nodes": {"x": 1}}, r"late_nodes\['x'\]: node ids"),
        ({"seed": 1.5}, r"seed: expected an integer"),
        ({"cost": None}, r"cost: expected a number"),
        ({"format": "forehand.tsptw/1"}, r"format: expected 'forehand.solution/1'"),
    ],
)
def test_malformed_solution_errors(tmp_path, change, pattern):
    """A malformed solution file raises InstanceFormatError naming the field."""
    data = ProblemData.from_windows([[0, 4], [6, 0]], [0, 0], [50, 50])
    path = write_solution_json(_result(data, (1,)), tmp_path / "s.json", "two")
    document = json.loads(path.read_text())
    document.update(change)
    path.write_text(json.dumps(document))
    with pytest.raises(InstanceFormatError, match=pattern):
        read_solution_json(path)


def test_solution_missing_key(tmp_path):
    """A solution file without one of its keys names the missing key."""
    data = ProblemData.from_windows([[0, 4], [6, 0]], [0, 0], [50, 50])
    path = write_solution_json(_result(data, (1,)), tmp_path / "s.json", "two")
    document = json.loads(path.read_text())
    del document["runtime"]
    path.write_text(json.dumps(document))
    with pytest.raises(InstanceFormatError, match=r"s\.json: missing key 'runtime'"):
        read_solution_json(path)
