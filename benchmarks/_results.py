"""Shared by the benchmark scripts: where results go and what each result file records.

A result is only as good as the record of the code that made it: :func:`write_report` writes
the commit it ran at and refuses a working tree with uncommitted changes to tracked files
(:class:`DirtyTreeError`), unless told otherwise by ``allow_dirty=True``, the environment
variable ``FOREHAND_ALLOW_DIRTY=1`` or a script's ``--allow-dirty`` (:func:`parse_args`); then
the commit is recorded as ``<sha>+dirty``. Changes under ``benchmarks/results/`` do not count:
they are earlier outputs, not the code that makes new ones.
"""

from __future__ import annotations

import argparse
import datetime as dt
import os
import platform
import subprocess
from pathlib import Path

from forehand.atomic import write_atomic

ROOT = Path(__file__).resolve().parents[1]
RESULTS = Path(__file__).resolve().parent / "results"
SHARED_TSPTW = Path(__file__).resolve().parents[2] / "shared" / "tsptw"
ALLOW_DIRTY_VARIABLE = "FOREHAND_ALLOW_DIRTY"


class DirtyTreeError(RuntimeError):
    """The working tree has uncommitted changes, so a result could not name the code it ran."""


def parse_args(
    parser: argparse.ArgumentParser, args: list[str] | None = None
) -> argparse.Namespace:
    """``parser.parse_args`` with ``--allow-dirty``, and the tree checked now, not after the run.

    Runs that write no result file are not checked: smoke runs (``--quick``) and a script's
    own worker processes (``--worker``).
    """
    parser.add_argument(
        "--allow-dirty",
        action="store_true",
        help=f"record results from a tree with uncommitted changes (also {ALLOW_DIRTY_VARIABLE}=1)",
    )
    namespace = parser.parse_args(args)
    if namespace.allow_dirty:
        os.environ[ALLOW_DIRTY_VARIABLE] = "1"  # the final write_report, and worker processes
    if not (getattr(namespace, "quick", False) or getattr(namespace, "worker", None)):
        commit(namespace.allow_dirty)
    return namespace


def commit(allow_dirty: bool | None = None, root: Path | None = None) -> str:
    """The commit checked out in ``root`` (``<sha>+dirty`` when allowed), or ``unknown``.

    Raises :class:`DirtyTreeError` listing the changed files when tracked files differ from
    the commit and neither ``allow_dirty`` nor ``FOREHAND_ALLOW_DIRTY=1`` allows it.
    """
    root = ROOT if root is None else root
    try:
        sha = _git(root, "rev-parse", "--short=12", "HEAD").strip()
        status = _git(root, "status", "--porcelain", "--untracked-files=no")
    except (OSError, subprocess.CalledProcessError):
        return "unknown"  # not a git checkout (an unpacked release): nothing to compare with
    changed = [
        line[3:] for line in status.splitlines() if not line[3:].startswith("benchmarks/results/")
    ]
    if not changed:
        return sha
    if allow_dirty is None:
        allow_dirty = os.environ.get(ALLOW_DIRTY_VARIABLE, "") == "1"
    if not allow_dirty:
        shown = ", ".join(changed[:5]) + (
            f" and {len(changed) - 5} more" if len(changed) > 5 else ""
        )
        raise DirtyTreeError(
            f"{root}: uncommitted changes to {shown}; commit them so the result names its code, "
            f"or allow it (--allow-dirty, {ALLOW_DIRTY_VARIABLE}=1) to record {sha}+dirty"
        )
    return f"{sha}+dirty"


def _git(root: Path, *args: str) -> str:
    return subprocess.run(
        ["git", *args], cwd=root, capture_output=True, text=True, check=True
    ).stdout


def provenance(allow_dirty: bool | None = None) -> dict[str, str]:
    """Date, commit and machine, written at the top of every result file (see :func:`commit`)."""
    sha = commit(allow_dirty)
    import numba
    import numpy

    cpu = platform.processor() or platform.machine()
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    return {
        "date": dt.datetime.now(dt.UTC).strftime("%Y-%m-%d %H:%M UTC"),
        "commit": sha,
        "machine": f"{cpu}, {os.cpu_count()} cores, {platform.system()} {platform.release()}",
        "python": platform.python_version(),
        "numpy": numpy.__version__,
        "numba": numba.__version__,
    }


def write_report(
    name: str, title: str, body: str, allow_dirty: bool | None = None, meta: dict | None = None
) -> Path:
    """Write benchmarks/results/<name>.md with provenance; returns the path.

    Refuses a tree with uncommitted changes (:class:`DirtyTreeError`, see :func:`commit`);
    ``meta``: the provenance taken when the run started (a long run records the code it
    started from, whatever was edited meanwhile).
    """
    meta = meta or provenance(allow_dirty)  # before anything is written
    RESULTS.mkdir(parents=True, exist_ok=True)
    lines = [f"# {title}", ""] + [f"- {k}: {v}" for k, v in meta.items()] + ["", body, ""]
    path = write_atomic(RESULTS / f"{name}.md", "\n".join(lines))
    print(f"\nwritten {path}")
    return path
