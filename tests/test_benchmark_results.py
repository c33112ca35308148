"""benchmarks/_results.py: results name their commit and refuse uncommitted code."""

from __future__ import annotations

import importlib.util
import subprocess
from pathlib import Path

import pytest

BENCHMARKS = Path(__file__).resolve().parents[1] / "benchmarks"


@pytest.fixture
def results(monkeypatch, tmp_path):
    """The _results module pointed at a fresh repository with one committed file."""
    spec = importlib.util.spec_from_file_location("_results", BENCHMARKS / "_results.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    repo = tmp_path / "repo"
    (repo / "benchmarks" / "results").mkdir(parents=True)
    (repo / "code.py").write_text("x = 1\n")
    (repo / "benchmarks" / "results" / "old.md").write_text("old result\n")
    _git(repo, "init", "-q")
    _git(repo, "add", ".")
    _git(repo, "commit", "-q", "-m", "first")
    monkeypatch.setattr(module, "ROOT", repo)
    monkeypatch.setattr(module, "RESULTS", repo / "benchmarks" / "results")
    monkeypatch.delenv(module.ALLOW_DIRTY_VARIABLE, raising=False)
    module.repo = repo
    module.sha = _git(repo, "rev-parse", "--short=12", "HEAD").strip()
    return module


def _git(repo: Path, *args: str) -> str:
    command = ["git", "-c", "user.name=t", "-c", "user.email=t@example.com", *args]
    return subprocess.run(command, cwd=repo, capture_output=True, text=True, check=True).stdout


def test_a_clean_tree_records_the_commit(results):
    (results.repo / "untracked.txt").write_text("scratch")  # untracked files do not count
    (results.repo / "benchmarks" / "results" / "old.md").write_text("newer result\n")  # outputs
    assert results.commit() == results.sha
    path = results.write_report("speed", "Speed", "| a |")
    lines = path.read_text().splitlines()
    assert lines[0] == "# Speed" and f"- commit: {results.sha}" in lines and lines[-1] == "| a |"


def test_a_dirty_tree_is_refused_and_nothing_is_written(results):
    (results.repo / "code.py").write_text("x = 2\n")
    with pytest.raises(results.DirtyTreeError) as error:
        results.write_report("speed", "Speed", "body")
    assert "uncommitted changes to code.py" in str(error.value)
    assert "--allow-dirty" in str(error.value) and "FOREHAND_ALLOW_DIRTY=1" in str(error.value)
    assert not (results.RESULTS / "speed.md").exists()


def test_allowed_dirty_results_say_so(results, monkeypatch):
    (results.repo / "code.py").write_text("x = 2\n")
    path = results.write_report("speed", "Speed", "body", allow_dirty=True)
    assert f"- commit: {results.sha}+dirty" in path.read_text().splitlines()
    monkeypatch.setenv(results.ALLOW_DIRTY_VARIABLE, "1")
    assert results.commit() == f"{results.sha}+dirty"
    monkeypatch.setenv(results.ALLOW_DIRTY_VARIABLE, "0")
    with pytest.raises(results.DirtyTreeError):
        results.commit()


def test_the_allow_dirty_flag_checks_the_tree_before_the_run(results, monkeypatch):
    """parse_args fails at once on a dirty tree; --allow-dirty lets the run (and its workers,
    through the environment) record +dirty."""
    import argparse

    (results.repo / "code.py").write_text("x = 2\n")
    with pytest.raises(results.DirtyTreeError):
        results.parse_args(argparse.ArgumentParser(), [])
    monkeypatch.setenv(results.ALLOW_DIRTY_VARIABLE, "")  # restored after the test
    args = results.parse_args(argparse.ArgumentParser(), ["--allow-dirty"])
    assert args.allow_dirty and results.commit() == f"{results.sha}+dirty"


def test_smoke_runs_are_not_checked(results):
    """--quick writes no result, so a dirty tree does not stop it."""
    import argparse

    (results.repo / "code.py").write_text("x = 2\n")

    def parser() -> argparse.ArgumentParser:
        parser = argparse.ArgumentParser()
        parser.add_argument("--quick", action="store_true")
        return parser

    assert results.parse_args(parser(), ["--quick"]).quick
    with pytest.raises(results.DirtyTreeError):
        results.parse_args(parser(), [])
