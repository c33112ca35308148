"""The README and the docs site: short, built without a warning, their numbers generated from
benchmarks/results/, and the commands they mark as runnable run.

The docs build needs MkDocs (the `docs` and `test` extras); without it those tests skip and
say so. The marked commands run in an empty folder with this environment's `forehand` first
on PATH. `forehand demo` itself is not run here: tests/hrc/reports/test_demo.py runs the demo's
code (`run_demo`) on small settings, and its wall time is benchmarks/demo_time.py's business.
"""

from __future__ import annotations

import importlib.util
import json
import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "scripts"))
import results_tables  # noqa: E402

RUNNABLE = "<!-- docs-test: run -->"
RUNNABLE_PAGES = ("README.md", "docs/getting-started.md")
# What a marked block may not need: an install, a robot, a camera, a GPU, Ego4D data.
NOT_RUNNABLE_HERE = ("install.sh", "pip install", "ur://", "--camera", "--robot", "cuda",
                     "torchrun", "ego4d", "fhp prepare")  # fmt: skip
TWO_COMMANDS = ("./install.sh && forehand demo", "./install.sh --test && python -m pytest")


def has_mkdocs() -> bool:
    return all(importlib.util.find_spec(m) is not None
               for m in ("mkdocs", "material", "mkdocstrings", "mkdocstrings_handlers.python"))  # fmt: skip


needs_mkdocs = pytest.mark.skipif(
    not has_mkdocs(),
    reason="MkDocs, mkdocs-material or mkdocstrings-python is not installed "
    "(./install.sh --docs or --test installs them)",
)


def build(config: Path, site: Path) -> subprocess.CompletedProcess:
    env = {**os.environ, "NO_MKDOCS_2_WARNING": "1"}
    return subprocess.run(
        [sys.executable, "-m", "mkdocs", "build", "--strict", "-f", str(config), "-d", str(site)],
        capture_output=True, text=True, env=env, timeout=300,
    )  # fmt: skip


def problems(out: subprocess.CompletedProcess) -> str:
    lines = (out.stdout + out.stderr).splitlines()
    return "\n".join(line for line in lines if "WARNING" in line or "ERROR" in line) or out.stderr


# --- the README ----------------------------------------------------------------------------


def test_the_readme_is_read_to_the_end():
    lines = (ROOT / "README.md").read_text().splitlines()
    assert len(lines) <= 200, f"README.md has {len(lines)} lines (at most 200: move detail to docs/)"


def test_the_readme_keeps_the_two_commands_and_ci_runs_the_second():
    readme = (ROOT / "README.md").read_text()
    for command in TWO_COMMANDS:
        assert f"```bash\n{command}\n```" in readme, f"README.md lost its command {command!r}"
    ci = (ROOT / ".ci" / "run").read_text().strip().splitlines()
    assert ci[-1] == TWO_COMMANDS[1], ".ci/run no longer runs the README's test command"


def test_the_readme_links_to_files_that_exist():
    readme = (ROOT / "README.md").read_text()
    targets = re.findall(r"\]\(([^)#\s]+)(?:#[^)]*)?\)", readme)
    assert targets, "README.md links to nothing"
    missing = [t for t in targets if "://" not in t and not (ROOT / t).exists()]
    assert not missing, f"README.md links to missing files: {missing}"


# --- the generated tables ------------------------------------------------------------------


def test_every_table_agrees_with_its_results_file():
    found = results_tables.differences()
    assert not found, "\n".join(found) + "\nrun: python scripts/results_tables.py"


def test_the_readme_and_the_docs_hold_the_generated_tables():
    readme = (ROOT / "README.md").read_text()
    assert "<!-- results:headline -->" in readme
    results = (ROOT / "docs" / "results.md").read_text()
    for name in results_tables.TABLES:
        assert f"<!-- results:{name} -->" in results, f"docs/results.md lacks the table {name}"


def test_the_headline_keeps_the_rows_that_lose():
    """Every safety mode's row and every planner in it, the losing ones included."""
    table = results_tables.headline()
    for mode in ("PFL", "SSM", "strict"):
        assert f"Real cell, {mode}" in table
    assert table.count("constant velocity -") == 3  # it loses to reactive in every mode
    assert "SSM: separation violations" in table


@pytest.fixture
def results_copy(tmp_path, monkeypatch):
    copy = tmp_path / "results"
    shutil.copytree(results_tables.RESULTS, copy)
    monkeypatch.setattr(results_tables, "RESULTS", copy)
    return copy


def test_a_changed_result_names_the_pages_and_tables_that_now_differ(results_copy):
    path = results_copy / "real_cells.json"
    document = json.loads(path.read_text())
    track = document["sections"]["safety=pfl"]["summary"]["planners"]["proactive:track"]
    track["throughput_vs_reactive_pct"] = [12.3, 11.0, 13.6]
    path.write_text(json.dumps(document))
    found = results_tables.differences()
    assert "README.md: table 'headline' differs from benchmarks/results/" in found
    assert "docs/collaboration.md: table 'collab_real_cells' differs from benchmarks/results/" in found
    assert results_tables.main(["--check"]) == 1


def test_the_demo_time_reads_its_file_or_says_it_is_not_measured(results_copy):
    (results_copy / "demo_time.json").unlink(missing_ok=True)
    assert "*not measured yet*" in results_tables.demo_time()
    assert "*not measured yet*" in results_tables.headline()
    (results_copy / "demo_time.json").write_text(json.dumps({
        "date": "2026-12-23 19:00 UTC", "commit": "abcdef123456", "machine": "AMD EPYC, 2 cores",
        "first_s": [71.2, 70.1, 80.0], "warm_s": [61.0, 62.0],
        "median_first_s": 71.2, "median_warm_s": 61.5,
        "first_solve_s": [2.6, 2.5, 2.7], "median_first_solve_s": 2.6,
        "targets": {"first_s": 75.0, "warm_s": 60.0, "first_solve_s": 4.0},
    }))  # fmt: skip
    table = results_tables.demo_time()
    assert "| `forehand demo`, the first run after `./install.sh` | 71.2 s | 71.2, 70.1, 80.0 | <= 75 s (met) |" in table
    assert "| `forehand demo`, warm | 61.5 s | 61.0, 62.0 | <= 60 s (**missed**) |" in table
    assert "| `forehand solve --time-limit 2`, the first after `./install.sh` | 2.6 s |" in table
    assert "commit `abcdef1`, AMD EPYC, 2 cores, 2026-12-23 19:00 UTC" in table
    assert "warmup" not in table  # not measured in this file: no row
    headline = results_tables.headline()
    assert "first run 71.2 s (target <= 75 s: met); warm 61.5 s (target <= 60 s: **missed**)" in headline


def test_a_demo_time_without_warm_runs_shows_the_first_only(results_copy):
    (results_copy / "demo_time.json").write_text(json.dumps({
        "date": "d", "commit": "c", "machine": "m", "first_s": [70.0], "warm_s": [],
        "median_first_s": 70.0, "median_warm_s": None,
    }))  # fmt: skip
    assert "warm" not in results_tables.demo_time()
    assert "first run 70.0 s (one fresh clone; m)" in results_tables.headline()


def test_a_demo_time_file_without_a_field_is_named(results_copy):
    (results_copy / "demo_time.json").write_text(json.dumps({"date": "x", "commit": "y"}))
    with pytest.raises(results_tables.ResultsError, match=r"demo_time.json: no 'machine'"):
        results_tables.demo_time()


def test_a_missing_results_file_is_named(results_copy):
    (results_copy / "track_forecaster.md").unlink()
    with pytest.raises(results_tables.ResultsError, match=r"benchmarks/results/track_forecaster.md: missing"):
        results_tables.track_forecaster()
    assert results_tables.main(["--check"]) == 2


def test_sphinx_roles_become_code_in_the_api_pages():
    pytest.importorskip("griffe", reason="griffe (mkdocstrings-python's parser) is not installed")
    import griffe_roles

    assert griffe_roles.plain("see :func:`solve` and :class:`~forehand.sequencing.plan.Plan`") == (
        "see `solve` and `Plan`"
    )
    assert griffe_roles.plain(":meth:`ProblemData.from_windows`") == "`ProblemData.from_windows`"


def test_unknown_and_unclosed_markers_are_named():
    with pytest.raises(results_tables.ResultsError, match=r"page.md: unknown results table 'nope'"):
        results_tables.render("<!-- results:nope -->\n<!-- /results:nope -->\n", "page.md", {})
    with pytest.raises(results_tables.ResultsError, match=r"page.md: <!-- results:demo_time --> has no"):
        results_tables.render("<!-- results:demo_time -->\n| a |\n", "page.md", {})


def test_a_table_is_regenerated_between_its_markers_and_nothing_else_moves(results_copy):
    page = "before\n<!-- results:demo_time -->\nstale\n<!-- /results:demo_time -->\nafter\n"
    new = results_tables.render(page, "page.md", {})
    assert new.startswith("before\n<!-- results:demo_time -->\n| wall time | median |")
    assert new.endswith("<!-- /results:demo_time -->\nafter\n")
    assert "stale" not in new
    assert results_tables.render(new, "page.md", {}) == new


# --- the site ------------------------------------------------------------------------------


@needs_mkdocs
def test_the_site_builds_without_a_warning(tmp_path):
    out = build(ROOT / "mkdocs.yml", tmp_path / "site")
    assert out.returncode == 0, f"mkdocs build --strict failed:\n{problems(out)}"
    assert (tmp_path / "site" / "reference" / "sequencing" / "index.html").exists()
    api = (tmp_path / "site" / "reference" / "sequencing" / "index.html").read_text()
    assert "forehand.sequencing.solve.solve" in api  # mkdocstrings rendered the docstrings
    assert "Use <code>from_windows</code> for" in api  # a Sphinx role, shown as code
    assert ":meth:" not in api and ":func:" not in api


@needs_mkdocs
def test_a_broken_link_fails_the_build_naming_the_page_and_the_link(tmp_path):
    shutil.copytree(ROOT / "docs", tmp_path / "docs")
    config = (ROOT / "mkdocs.yml").read_text().replace("paths: [src]", f"paths: [{ROOT / 'src'}]")
    config = config.replace("- scripts/griffe_roles.py", f"- {ROOT / 'scripts' / 'griffe_roles.py'}")
    (tmp_path / "mkdocs.yml").write_text(config)
    page = tmp_path / "docs" / "troubleshooting.md"
    page.write_text(page.read_text() + "\nSee [the missing page](no-such-page.md).\n")
    out = build(tmp_path / "mkdocs.yml", tmp_path / "site")
    assert out.returncode != 0
    assert "troubleshooting.md" in problems(out) and "no-such-page.md" in problems(out)


# --- the commands the pages mark as runnable -----------------------------------------------


def marked_blocks() -> list[tuple[str, str]]:
    """(page, block) for every ```bash block right after a docs-test marker, each block once."""
    found, seen = [], set()
    for page in RUNNABLE_PAGES:
        text = (ROOT / page).read_text()
        for block in re.findall(re.escape(RUNNABLE) + r"\n```bash\n(.*?)```", text, re.DOTALL):
            if block not in seen:
                seen.add(block)
                found.append((page, block))
    return found


def test_the_pages_mark_their_runnable_commands():
    pages = {page for page, _ in marked_blocks()}
    assert pages == set(RUNNABLE_PAGES), f"no runnable block marked in {set(RUNNABLE_PAGES) - pages}"
    for page in RUNNABLE_PAGES:
        text = (ROOT / page).read_text()
        markers = text.count(RUNNABLE)
        blocks = len(re.findall(re.escape(RUNNABLE) + r"\n```bash\n", text))
        assert markers == blocks, f"{page}: a {RUNNABLE} marker not right before a ```bash block"
    for page, block in marked_blocks():
        for word in NOT_RUNNABLE_HERE:
            assert word not in block.lower(), f"{page}: a runnable block needs {word!r}: {block}"


def block_id(page: str, block: str) -> str:
    first = block.splitlines()[0].split("#")[0].strip()
    return f"{page}:{re.sub(r'[^A-Za-z0-9_.-]+', '_', first)[:40]}"


@pytest.mark.parametrize(("page", "block"), marked_blocks(),
                         ids=[block_id(page, block) for page, block in marked_blocks()])  # fmt: skip
def test_a_marked_command_runs(page, block, tmp_path):
    env = {**os.environ, "PATH": f"{Path(sys.executable).parent}{os.pathsep}{os.environ['PATH']}"}
    out = subprocess.run(["bash", "-euo", "pipefail", "-c", block], cwd=tmp_path, env=env,
                         capture_output=True, text=True, timeout=300)  # fmt: skip
    assert out.returncode == 0, (
        f"{page}: this block exited {out.returncode}:\n{block}\n{(out.stdout + out.stderr)[-2000:]}"
    )
