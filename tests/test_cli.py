"""The forehand console command, run as a real subprocess like a user would."""

import json
import subprocess
import sys
from pathlib import Path

import pytest


def forehand(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "forehand.cli.main", *args], capture_output=True, text=True
    )


def test_help_imports_no_heavy_modules():
    """`forehand --help` must not import numpy or numba (it has to start instantly)."""
    code = (
        "import sys; from forehand.cli.main import build_parser; build_parser(); "
        "print(sorted(m for m in ('numpy', 'numba', 'torch') if m in sys.modules))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]"


def test_help_lists_commands():
    """The top-level help names the solve and bench commands."""
    out = forehand("--help")
    assert out.returncode == 0
    assert "solve" in out.stdout and "bench" in out.stdout


def test_solve_default_instance_is_optimal():
    """`forehand solve` with no file solves the shipped Dumas n20w20.001 to its optimum 378."""
    out = forehand("solve")
    assert out.returncode == 0, out.stderr
    assert "cost      378" in out.stdout
    assert "feasible  True" in out.stdout


def test_solve_json_output(tmp_path):
    """--json prints a solution whose tour is a permutation of the 20 customers."""
    out = forehand("solve", "--json", "--seed", "4")
    assert out.returncode == 0, out.stderr
    solution = json.loads(out.stdout)
    assert sorted(solution["tour"]) == list(range(1, 21))
    assert solution["cost"] == 378


def test_solve_missing_file_is_a_clear_error(tmp_path):
    """A missing instance file exits 2 with a message naming the path."""
    missing = tmp_path / "nope.txt"
    out = forehand("solve", str(missing))
    assert out.returncode == 2
    assert str(missing) in out.stderr and "Traceback" not in out.stderr


def test_solve_malformed_file_names_line(tmp_path):
    """A malformed matrix file exits 2 with file:line in the message."""
    bad = tmp_path / "bad.txt"
    bad.write_text("2\n0 1\n1 x\n0 10\n0 10\n")
    out = forehand("solve", str(bad))
    assert out.returncode == 2
    assert f"{bad}:3" in out.stderr


@pytest.mark.parametrize("flag", ["--init", "--solver"])
def test_solve_rejects_unknown_choice(flag):
    """Unknown --init or --solver values are refused by the parser."""
    out = forehand("solve", flag, "nonsense")
    assert out.returncode == 2
    assert "invalid choice" in out.stderr


def test_solve_infeasible_instance_reports_late_nodes(tmp_path):
    """An instance with no feasible tour exits 1 and names the late node and total lateness."""
    path = tmp_path / "infeasible.txt"
    path.write_text("3\n0 10 10\n10 0 10\n10 10 0\n0 100\n0 10\n0 10\n")
    out = forehand("solve", str(path))
    assert out.returncode == 1, out.stderr
    assert "feasible  False" in out.stdout
    assert "late      total 10" in out.stdout


def test_bench_tsptw_writes_csv_and_summary(tmp_path):
    """`forehand bench tsptw` on one instance writes a CSV row and prints the summary table."""
    shared = Path(__file__).resolve().parents[2] / "shared" / "tsptw"
    out_csv = tmp_path / "rows.csv"
    out = forehand(
        "bench",
        "tsptw",
        str(shared / "Dumas" / "n20w20.001.txt"),
        "--time-limit",
        "1",
        "--stop-at-best-known",
        "--output",
        str(out_csv),
    )
    assert out.returncode == 0, out.stderr
    assert "bk-hit%" in out.stdout and "Dumas" in out.stdout
    assert len(out_csv.read_text().splitlines()) == 2


def test_tracks_commands_say_what_is_wrong_with_their_input(tmp_path):
    """`forehand tracks`: an empty data folder, a missing checkpoint, a history out of range."""
    empty = forehand("tracks", "train", "--data", str(tmp_path), "--out", str(tmp_path / "r"))
    assert empty.returncode == 2 and "no shift_SEED.npz files" in empty.stderr
    missing = forehand("tracks", "evaluate", "--data", str(tmp_path), "--checkpoint",
                       str(tmp_path / "none.pt"))  # fmt: skip
    assert missing.returncode == 2 and "none.pt: checkpoint not found" in missing.stderr
    short = forehand("tracks", "record", "--out", str(tmp_path), "--history", "1")
    assert short.returncode == 2 and "--history must be within 2-30 s" in short.stderr
    help_text = forehand("tracks", "--help").stdout
    assert all(step in help_text for step in ("record", "train", "evaluate", "lasa"))


@pytest.mark.parametrize(
    "command",
    [
        ("demo", "--out", "{out}"),
        ("bench", "collab", "--json", "{out}/bench.json"),
        ("run", "--camera", "{out}/none.mp4", "--record", "{out}/session.mcap"),
    ],
    ids=["demo", "bench-collab", "run"],
)
def test_an_unknown_safety_mode_names_the_flag_and_writes_nothing(tmp_path, command):
    """`--safety` takes pfl, ssm or strict; anything else fails before anything is written."""
    out = tmp_path / "out"
    args = [a.format(out=out) for a in command]
    done = forehand(*args, "--safety", "fast")
    assert done.returncode != 0
    assert "--safety: unknown safety mode 'fast'; known: pfl, ssm, strict" in done.stderr
    assert not out.exists()


def test_bench_collab_defaults_to_the_benchmark_s_planners():
    """The CLI writes the default planner list out (so --help stays free of numpy); it must be
    the benchmark's own."""
    from forehand.cli.bench import _default_planners
    from forehand.hrc.bench.collab import DEFAULT_PLANNERS

    assert _default_planners() == DEFAULT_PLANNERS
