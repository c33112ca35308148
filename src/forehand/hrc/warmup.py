"""Compile and cache every numba kernel the main commands use, before a user runs one.

A fresh install has no kernel cache: the first ``forehand solve`` compiled the sequencer for
33 s and the first ``forehand demo`` spent about a minute compiling the planners' kernels.
numba compiles one machine-code version per argument-type signature, and which signatures a
command needs is decided by the command's own data (an int64 tour here, a read-only array
there), so this module does not list kernels and types by hand: it runs the main commands
themselves, in this process, on the smallest settings that reach every code path (one short
shift per safety mode, a one-episode demo, a solve per solver), with their output swallowed.
What they compile lands in numba's cache (``forehand.jit.cache_folder()``) and every later
process loads it in milliseconds. ``tests/test_warmup.py`` checks that the commands then find
every signature they need already here.
"""

from __future__ import annotations

import contextlib
import io
import sys
import tempfile
import time
import traceback
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path

SAFETY_MODES = ("pfl", "ssm", "strict")

# The smallest demo that runs every part of it (the shift, the paper scenario, the report).
_TINY_DEMO = """\
[demo]
shift_units = 1
episodes = 1
seconds = 8.0
video_seconds = 1.0
keyframes = 1
workers = 1
"""


@dataclass(frozen=True)
class WarmupStep:
    """One main command on tiny settings: ``forehand ARGV...``."""

    name: str
    argv: tuple[str, ...]


@dataclass
class WarmupReport:
    """What a warm-up did: seconds per step, kernel signatures compiled and loaded."""

    cache: str | None
    seconds: dict[str, float] = field(default_factory=dict)
    compiled: int = 0
    loaded: int = 0


def main_command_steps(scratch: Path) -> list[WarmupStep]:
    """The commands a warm-up runs, writing only under ``scratch``."""
    demo_toml = scratch / "demo.toml"
    demo_toml.write_text(_TINY_DEMO)
    steps = [
        WarmupStep("forehand solve", ("solve",)),
        WarmupStep("forehand solve --time-limit", ("solve", "--time-limit", "0.2")),
        WarmupStep("forehand solve --solver exact", ("solve", "--solver", "exact")),
    ]
    for mode in SAFETY_MODES:
        # The references (clairvoyant, ghost, noise-floor) once: they fork the same simulation
        # and reach no kernel of their own, and clairvoyant alone costs more than the rest.
        references = () if mode == SAFETY_MODES[0] else ("--references", "none")
        steps.append(WarmupStep(
            f"forehand bench collab --safety {mode}",
            ("bench", "collab", "--episodes", "1", "--units", "1", "--seconds", "40",
             "--workers", "1", "--safety", mode, *references,
             "--json", str(scratch / f"collab_{mode}.json")),
        ))  # fmt: skip
    steps.append(WarmupStep(
        "forehand demo",
        ("demo", "--config", str(demo_toml), "--out", str(scratch / "demo"), "--no-progress"),
    ))  # fmt: skip
    return steps


def run_warmup(
    steps: list[WarmupStep] | None = None,
    on_step: Callable[[int, int, WarmupStep], None] | None = None,
) -> WarmupReport:
    """Run ``steps`` (default: :func:`main_command_steps`) in this process. Raises
    ``WarmupFailed`` naming the step (and numba's message, which names the kernel) when a
    command fails. ``on_step(index, count, step)`` is called before each step."""
    from forehand.cli.main import main
    from forehand.jit import cache_folder

    report = WarmupReport(cache=cache_folder())
    with tempfile.TemporaryDirectory(prefix="forehand-warmup-") as folder:
        steps = steps or main_command_steps(Path(folder))
        for index, step in enumerate(steps, 1):
            if on_step is not None:
                on_step(index, len(steps), step)
            tic = time.perf_counter()
            with _quiet() as captured:
                try:
                    code = main(list(step.argv))
                except SystemExit as exit_:  # argparse refused the step's arguments
                    code = exit_.code if isinstance(exit_.code, int) else 2
                except Exception as error:  # a kernel that does not compile lands here
                    raise WarmupFailed(step, _first_line(error), traceback.format_exc()) from error
            if code:
                raise WarmupFailed(step, f"exit {code}", captured.getvalue())
            report.seconds[step.name] = time.perf_counter() - tic
    for stats in _dispatcher_stats():
        report.compiled += sum(stats.cache_misses.values())
        report.loaded += sum(stats.cache_hits.values())
    return report


class WarmupFailed(RuntimeError):
    """A warm-up step failed: ``step``, a one-line ``reason`` and the ``details``."""

    def __init__(self, step: WarmupStep, reason: str, details: str) -> None:
        super().__init__(f"{step.name} ({' '.join(step.argv)}): {reason}")
        self.step, self.reason, self.details = step, reason, details


def kernel_signatures() -> dict[str, list[str]]:
    """Every forehand kernel this process has compiled or loaded: its qualified name and the
    argument-type signatures it holds now."""
    return {
        f"{dispatcher.py_func.__module__}.{dispatcher.py_func.__qualname__}":
            sorted(str(sig) for sig in dispatcher.signatures)
        for dispatcher in _dispatchers()
        if dispatcher.signatures
    }  # fmt: skip


def _dispatchers() -> Iterator:
    from numba.core.registry import CPUDispatcher

    seen = set()
    for name, module in list(sys.modules.items()):
        if not name.startswith("forehand.") or module is None:
            continue
        for value in list(vars(module).values()):
            if isinstance(value, CPUDispatcher) and id(value) not in seen:
                if value.py_func.__module__ == name:
                    seen.add(id(value))
                    yield value


def _dispatcher_stats() -> Iterator:
    for dispatcher in _dispatchers():
        yield dispatcher.stats


@contextlib.contextmanager
def _quiet() -> Iterator[io.StringIO]:
    """The commands' tables, bars and warnings, kept for an error message, not shown."""
    import warnings

    captured = io.StringIO()
    with contextlib.redirect_stdout(captured), contextlib.redirect_stderr(captured):
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            yield captured


def _first_line(error: BaseException) -> str:
    text = str(error).strip().splitlines()
    return f"{type(error).__name__}: {text[0] if text else ''}"
