"""Readers against every shared benchmark instance, and their errors on malformed files."""

from __future__ import annotations

import csv
import re
from pathlib import Path

import numpy as np
import pytest

from forehand.sequencing.plan import evaluate
from forehand.sequencing.problem import ProblemData
from forehand.sequencing.read import InstanceFormatError, read, read_lib

SHARED = Path(__file__).resolve().parents[3] / "shared"
TSPTW = SHARED / "tsptw"
SETS = (
    "AFG",
    "DaSilvaUrrutia",
    "Dumas",
    "GendreauDumasExtended",
    "Langevin",
    "OhlmannThomas",
    "SolomonPesant",
    "SolomonPotvinBengio",
)


def _best_known() -> dict[tuple[str, str], dict[str, str]]:
    with open(TSPTW / "best_known.csv", newline="") as stream:
        return {(row["set"], row["instance"]): row for row in csv.DictReader(stream)}


def _best_tours(set_name: str) -> list[tuple[str, str, tuple[int, ...]]]:
    """(instance, cost as written, tour) per line of best_known_tours/<set>.txt."""
    tours = []
    for line in (TSPTW / "best_known_tours" / f"{set_name}.txt").read_text().splitlines():
        if not line.strip() or line.startswith("#"):
            continue
        name, cost, *tour = line.split()
        tours.append((name, cost, tuple(int(c) for c in tour)))
    return tours


@pytest.fixture(scope="module")
def best_known() -> dict[tuple[str, str], dict[str, str]]:
    return _best_known()


@pytest.fixture(scope="module")
def instances(best_known) -> dict[tuple[str, str], ProblemData]:
    """Every listed instance, parsed once for the whole module (about 5 s)."""
    return {key: read(TSPTW / key[0] / key[1]) for key in best_known}


def test_shared_folder_is_where_the_tests_expect_it():
    """SHARED resolves to the folder holding the benchmark sets and best_known.csv."""
    assert (TSPTW / "best_known.csv").is_file()
    assert all((TSPTW / name).is_dir() for name in SETS)


@pytest.mark.parametrize("set_name", SETS)
def test_every_instance_parses_with_listed_size(set_name, best_known, instances):
    """Every file of the set is listed in best_known.csv and parses with N = n + 1 nodes."""
    files = sorted(p.name for p in (TSPTW / set_name).iterdir() if p.is_file())
    listed = sorted(name for s, name in best_known if s == set_name)
    assert files == listed
    for name in listed:
        data = instances[(set_name, name)]
        assert data.num_nodes == int(best_known[(set_name, name)]["n"]) + 1, name
        assert data.name == name


@pytest.mark.parametrize("set_name", SETS)
def test_best_known_tours_are_feasible_at_listed_cost(set_name, best_known, instances):
    """Every shipped best tour evaluates feasible and to exactly its listed cost."""
    tours = _best_tours(set_name)
    assert len(tours) == sum(1 for s, _ in best_known if s == set_name)
    for name, written, tour in tours:
        data = instances[(set_name, name)]
        plan = evaluate(data, tour)
        assert plan.feasible, (name, plan.late_nodes)
        listed = float(written)
        assert listed == float(best_known[(set_name, name)]["best_known_cost"]), name
        if np.array_equal(data.durations, np.round(data.durations)):  # sums of ints are exact
            assert plan.cost == listed, name
        else:
            assert round(plan.cost, 4) == listed, name


IMPROVED_TOURS = Path(__file__).parent / "data" / "improved_tours.txt"


def test_improved_tours_are_feasible_and_below_the_listed_best_known(best_known, instances):
    """Tours forehand found below the shared best-known costs (LKH-3's, for da Silva-Urrutia)
    evaluate feasible, to exactly the cost their file gives, and below the listed value."""
    lines = [line.split() for line in IMPROVED_TOURS.read_text().splitlines()]
    entries = [line for line in lines if line and not line[0].startswith("#")]
    assert entries
    for set_name, name, written, *tour in entries:
        data = instances[(set_name, name)]
        plan = evaluate(data, tuple(int(c) for c in tour))
        assert plan.feasible, (name, plan.late_nodes)
        assert plan.cost == float(written), name
        assert plan.cost < float(best_known[(set_name, name)]["best_known_cost"]), name


def _raw_floor_problem(path: Path) -> ProblemData:
    """A da Silva instance with floor(euclid) distances and no triangle pass."""
    table = np.loadtxt(path, comments="#")
    x, y, service = table[:, 1], table[:, 2], table[:, 6]
    matrix = np.floor(np.hypot(x[:, None] - x[None, :], y[:, None] - y[None, :]))
    matrix += service[:, None]
    np.fill_diagonal(matrix, 0.0)
    return ProblemData.from_windows(matrix, table[:, 4], table[:, 5], name=path.name)


def test_dasilva_triangle_pass_is_needed_for_the_best_tours(instances):
    """With raw floor distances some DaSilva best tours are infeasible; the reader's are not."""
    infeasible = []
    for name, _, tour in _best_tours("DaSilvaUrrutia"):
        path = TSPTW / "DaSilvaUrrutia" / name
        raw = _raw_floor_problem(path)
        assert not np.array_equal(raw.durations, instances[("DaSilvaUrrutia", name)].durations)
        if not evaluate(raw, tour).feasible:
            infeasible.append(name)
    assert infeasible, "raw floor distances kept every best tour feasible"


GOOD = "3\n0 1 2\n1 0 3\n2 3 0\n0 100\n0 50\n5 60\n"


def _replace_line(text: str, number: int, new: str) -> str:
    lines = text.splitlines()
    lines[number - 1] = new
    return "\n".join(lines) + "\n"


def test_good_small_file_parses(tmp_path):
    """The template used for the malformed files below is itself valid."""
    path = tmp_path / "good.txt"
    path.write_text(GOOD)
    data = read_lib(path)
    assert data.num_nodes == 3 and data.durations[1, 2] == 3 and tuple(data.due) == (100, 50, 60)


MALFORMED = {
    "empty": ("", r"empty\.txt: empty file"),
    "non_numeric": (_replace_line(GOOD, 2, "0 x 2"), r"non_numeric\.txt:2: .*'x' is not a number"),
    "truncated_matrix": ("3\n0 1 2\n1 0 3\n2 3\n", r"truncated_matrix\.txt:4: matrix .* needs 9"),
    "few_window_rows": (
        GOOD.rsplit("5 60", 1)[0],
        r"few_window_rows\.txt:6: expected 3 time-window",
    ),
    "trailing_tokens": (GOOD + "7\n", r"trailing_tokens\.txt:8: unexpected '7'"),
    "nan": (_replace_line(GOOD, 3, "1 0 nan"), r"nan\.txt:3: .*NaN"),
    "row_entry_count": (
        "3\n0 1 2 1\n0 3\n2 3 0\n0 100\n0 50\n5 60\n",
        r"row_entry_count\.txt:2: matrix row has 4 entries, expected 3",
    ),
    "node_count_text": ("three\n", r"node_count_text\.txt:1: expected the number of nodes"),
}


@pytest.mark.parametrize("case", sorted(MALFORMED))
def test_malformed_lib_file_error_names_file_and_line(tmp_path, case):
    """A malformed LIB file raises InstanceFormatError naming the file and the line."""
    text, pattern = MALFORMED[case]
    path = tmp_path / f"{case}.txt"
    path.write_text(text)
    with pytest.raises(InstanceFormatError, match=pattern):
        read(path)


def test_missing_file_is_named(tmp_path):
    """Reading a file that does not exist raises FileNotFoundError naming it."""
    with pytest.raises(FileNotFoundError, match=r"nowhere\.txt"):
        read(tmp_path / "nowhere.txt")


VALUE_ERRORS = {
    "negative_ready": (_replace_line(GOOD, 6, "-1 50"), r"node 1: ready time -1(\.0)? is neg", 6),
    "ready_after_due": (_replace_line(GOOD, 7, "70 60"), r"node 2: ready time 70(\.0)? is aft", 7),
    "negative_duration": (_replace_line(GOOD, 3, "1 0 -3"), r"durations\[1\]\[2\].* negative", 3),
}


@pytest.mark.parametrize("case", sorted(VALUE_ERRORS))
def test_invalid_values_error_names_file_and_what(tmp_path, case):
    """Negative times and ready > due raise InstanceFormatError naming the file and node."""
    text, pattern, _ = VALUE_ERRORS[case]
    path = tmp_path / f"{case}.txt"
    path.write_text(text)
    with pytest.raises(InstanceFormatError, match=re.escape(str(path)) + ".*" + pattern):
        read(path)


@pytest.mark.parametrize("case", sorted(VALUE_ERRORS))
def test_invalid_values_error_names_line(tmp_path, case):
    """Negative times and ready > due name the offending line too."""
    text, _, line = VALUE_ERRORS[case]
    path = tmp_path / f"{case}.txt"
    path.write_text(text)
    with pytest.raises(InstanceFormatError, match=re.escape(f"{case}.txt:{line}:")):
        read(path)
