"""JIT start-up: compile time of the search kernels (cold cache) vs loading the cache.

    python benchmarks/jit_startup.py

Also the proactive planner's compiled rollout steps (``forehand.hrc.planning.rollout.load_steps``,
which a live run's warm-up calls), apart: a run of the sequencer alone never loads them.

Each measurement runs in a fresh interpreter; the cold one points NUMBA_CACHE_DIR at an empty
folder so nothing cached is reused.
"""

from __future__ import annotations

import argparse
import statistics
import subprocess
import sys
import tempfile

from _results import parse_args, write_report

SNIPPET = """
import time
t0 = time.perf_counter()
from forehand.sequencing import read, solve
from importlib.resources import files
data = read(str(files('forehand') / 'data' / 'n20w20.001.txt'))
t1 = time.perf_counter()
solve(data, seed=0)
t2 = time.perf_counter()
solve(data, seed=1)
t3 = time.perf_counter()
print(t1 - t0, t2 - t1, t3 - t2)
from forehand.hrc.cell.workcell import Workcell
from forehand.hrc.planning.rollout import load_steps
cell = Workcell()
print(load_steps(cell), load_steps(cell))
"""


def run(env_cache: str | None) -> tuple[float, ...]:
    import os

    env = dict(os.environ)
    if env_cache:
        env["NUMBA_CACHE_DIR"] = env_cache
    out = subprocess.run(
        [sys.executable, "-c", SNIPPET], capture_output=True, text=True, check=True, env=env
    ).stdout.split()
    return tuple(float(v) for v in out)  # import + read, solve, solve, steps, steps again


def main() -> None:
    parse_args(argparse.ArgumentParser(description=__doc__.split("\n")[0]))  # --allow-dirty
    cold = []
    for _ in range(2):
        with tempfile.TemporaryDirectory() as empty:
            cold.append(run(empty))
    with tempfile.TemporaryDirectory() as cache:
        run(cache)  # fill it
        warm = [run(cache) for _ in range(5)]
    forehand_help = []
    for _ in range(5):
        import time

        t = time.perf_counter()
        subprocess.run(
            [sys.executable, "-m", "forehand.cli.main", "--help"], capture_output=True, check=True
        )
        forehand_help.append(time.perf_counter() - t)
    rows = [
        ("import + read", [c[0] for c in cold], [w[0] for w in warm]),
        ("first solve (compile or load + 30 starts)", [c[1] for c in cold], [w[1] for w in warm]),
        ("second solve (30 starts, n20)", [c[2] for c in cold], [w[2] for w in warm]),
        ("rollout steps, first rollout (compile or load)", [c[3] for c in cold],
         [w[3] for w in warm]),
        ("rollout steps, second rollout", [c[4] for c in cold], [w[4] for w in warm]),
    ]  # fmt: skip
    table = ["| step | cold cache, median s | warm cache, median s |", "| --- | --- | --- |"]
    for name, c, w in rows:
        table.append(f"| {name} | {statistics.median(c):.3f} | {statistics.median(w):.3f} |")
    table.append(
        f"| `forehand --help` (whole process) | | {statistics.median(forehand_help):.3f} |"
    )
    body = "\n".join(table)
    print(body)
    write_report("jit_startup", "JIT start-up and cache", body)


if __name__ == "__main__":
    main()
