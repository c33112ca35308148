"""``forehand warmup``: after it, the main commands compile nothing; without a cache it explains.

The coverage check runs the warm-up, then the commands a newcomer runs first, with numba's
cache log on (``NUMBA_DEBUG_CACHE``): numba logs ``data saved`` for every signature it had to
compile and save, so any such line after a warm-up is a kernel the warm-up missed. Both run on
the suite's own kernel cache (filled by the tests before, or by this test's warm-up), so the
test costs the commands' run time, not a compile, when the cache is already whole.
"""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

from forehand.hrc.warmup import WarmupFailed, WarmupStep, main_command_steps, run_warmup


def _forehand(*argv: str, env: dict | None = None, timeout: float = 600) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "forehand.cli.main", *argv],
        capture_output=True, text=True, timeout=timeout, env={**os.environ, **(env or {})},
    )  # fmt: skip


def test_after_a_warmup_the_first_commands_compile_nothing(tmp_path: Path):
    warm = _forehand("warmup")
    assert warm.returncode == 0, warm.stdout + warm.stderr
    assert "[1/7] forehand solve" in warm.stdout  # the progress lines
    assert "kernel signatures compiled" in warm.stdout

    demo_toml = tmp_path / "demo.toml"  # the demo's own code paths, two worker processes
    demo_toml.write_text("[demo]\nshift_units = 2\nepisodes = 2\nseconds = 12.0\n"
                         "video_seconds = 2.0\nworkers = 2\n")  # fmt: skip
    debug = {"NUMBA_DEBUG_CACHE": "1"}
    commands = [
        ("solve", "--time-limit", "1"),
        ("bench", "collab", "--episodes", "1", "--units", "1", "--seconds", "40",
         "--safety", "ssm", "--json", str(tmp_path / "collab.json")),  # and every reference
        ("demo", "--config", str(demo_toml), "--out", str(tmp_path / "demo"), "--no-progress"),
    ]  # fmt: skip
    for argv in commands:
        done = _forehand(*argv, env=debug)
        assert done.returncode == 0, f"forehand {' '.join(argv)}:\n{done.stderr[-3000:]}"
        compiled = [line for line in (done.stdout + done.stderr).splitlines()
                    if line.startswith("[cache] data saved")]  # fmt: skip
        assert not compiled, (
            f"forehand {' '.join(argv)} compiled kernels the warm-up did not:\n"
            + "\n".join(compiled)
        )


def test_without_a_writable_cache_warmup_explains_and_exits_0():
    # No locator that can place a cache (as on a read-only install with no writable home):
    # numba's own njit(cache=True) raises on import there; ours compiles without the cache.
    no_cache = {"NUMBA_CACHE_LOCATOR_CLASSES": "ZipCacheLocator"}
    done = _forehand("warmup", env=no_cache, timeout=60)
    assert done.returncode == 0, done.stderr
    assert "cannot write a kernel cache" in done.stdout
    assert "nothing to cache" in done.stdout
    imported = subprocess.run(
        [sys.executable, "-c", "import forehand.sequencing as s; print(s.read.__name__)"],
        capture_output=True, text=True, env={**os.environ, **no_cache}, timeout=60,
    )  # fmt: skip
    assert imported.returncode == 0, imported.stderr
    assert imported.stderr.count("cannot write a kernel cache") == 1  # said once, not per kernel


def test_a_failing_step_is_named(tmp_path: Path):
    bad = WarmupStep("forehand solve of a missing file", ("solve", str(tmp_path / "none.txt")))
    with pytest.raises(WarmupFailed, match=r"forehand solve of a missing file \(solve .*none\.txt\): exit 2"):
        run_warmup([bad])


def test_the_steps_cover_every_safety_mode_and_the_demo(tmp_path: Path):
    steps = main_command_steps(tmp_path)
    names = [step.name for step in steps]
    assert names[:3] == ["forehand solve", "forehand solve --time-limit",
                         "forehand solve --solver exact"]  # fmt: skip
    assert [n.split()[-1] for n in names if "collab" in n] == ["pfl", "ssm", "strict"]
    assert names[-1] == "forehand demo"
    collab = [s.argv for s in steps if s.argv[0] == "bench"]
    assert "--references" not in collab[0]  # pfl: the default references, clairvoyant too
    assert all(argv[argv.index("--references") + 1] == "none" for argv in collab[1:])
    assert all(str(tmp_path) in " ".join(s.argv) for s in steps if s.argv[0] in ("bench", "demo"))
