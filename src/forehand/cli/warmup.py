"""``forehand warmup``: compile and cache the numba kernels the main commands use (./install.sh runs it)."""

from __future__ import annotations

import argparse
import sys


def add_parser(commands: argparse._SubParsersAction) -> None:
    p = commands.add_parser(
        "warmup",
        help="compile and cache every numba kernel the main commands use (install.sh runs it)",
        description=(
            "Runs solve, bench collab (one short shift per safety mode) and demo on tiny "
            "settings in this process, so numba compiles every kernel they use and caches it: "
            "no command compiles at first use afterwards. A few minutes on 2 cores the first "
            "time, seconds once the cache is there. Where numba cannot write a cache (a "
            "read-only install) it says so and exits 0: kernels then compile on first use."
        ),
    )
    p.add_argument("--quiet", action="store_true", help="print only the summary line")
    p.set_defaults(run=run_warmup)


def run_warmup(args: argparse.Namespace) -> int:
    import time

    from forehand.jit import cache_folder

    folder = cache_folder()
    if folder is None:
        print(
            "forehand warmup: numba cannot write a kernel cache here (a read-only install, and "
            "neither NUMBA_CACHE_DIR nor the user's cache folder is writable): nothing to cache; "
            "kernels compile on first use in each process. Set NUMBA_CACHE_DIR to a writable "
            "folder and run forehand warmup again to keep them."
        )
        return 0

    from forehand.hrc.warmup import WarmupFailed
    from forehand.hrc.warmup import run_warmup as warm

    started = time.perf_counter()

    def on_step(index: int, count: int, step) -> None:
        if not args.quiet:
            print(f"[{index}/{count}] {step.name} ({time.perf_counter() - started:.0f} s)",
                  flush=True)  # fmt: skip

    try:
        report = warm(on_step=on_step)
    except WarmupFailed as failure:
        print(f"forehand warmup: error: {failure}", file=sys.stderr)
        print(failure.details.rstrip()[-4000:], file=sys.stderr)
        return 1
    print(f"forehand warmup: {report.compiled} kernel signatures compiled, {report.loaded} "
          f"loaded from the cache, in {time.perf_counter() - started:.0f} s; cache: {folder}")  # fmt: skip
    return 0
