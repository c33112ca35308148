"""How long a newcomer waits: ``forehand demo`` the first time after the install and warm, and
the first ``forehand solve --time-limit 2``, each on a fresh clone.

    python benchmarks/demo_time.py            # 3 fresh clones of HEAD (about 10 minutes on 2 cores)
    python benchmarks/demo_time.py --clones 1 --warm 1 --allow-dirty   # a quick look

Per clone: ``git clone`` of this repository's HEAD into a temporary folder, then what
``./install.sh`` does after pip, ``forehand warmup`` (the clone's own kernel cache, in its
``__pycache__`` folders, starts empty), then ``forehand solve --time-limit 2`` (the first
solve after the install), then ``forehand demo`` (the first demo), then ``--warm`` more demos.
pip itself is not rerun: the clone runs on this environment's packages through ``PYTHONPATH``
(an install would re-point this environment's editable forehand at the clone). Each command
is its own process, timed from outside, wall clock. Medians over the clones (first runs) and
over every warm run. Writes ``benchmarks/results/demo_time.{md,json}``; the README's demo time
is generated from the json (``scripts/results_tables.py``).
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from _results import RESULTS, ROOT, parse_args, provenance, write_report

from forehand.atomic import write_atomic

TARGET_FIRST_S = 75.0  # issue 25: the first demo after ./install.sh
TARGET_WARM_S = 60.0
TARGET_SOLVE_S = 4.0  # the first `forehand solve --time-limit 2` after ./install.sh


def _timed(argv: list[str], cwd: Path, env: dict) -> tuple[float, str]:
    started = time.perf_counter()
    done = subprocess.run(argv, cwd=cwd, env=env, capture_output=True, text=True)
    seconds = time.perf_counter() - started
    if done.returncode:
        raise SystemExit(f"{' '.join(argv)} failed ({done.returncode}):\n{done.stderr[-3000:]}")
    return seconds, done.stdout


def _demo_breakdown(stdout: str) -> str:
    return next((line for line in stdout.splitlines() if line.startswith("time ")), "")


def one_clone(index: int, warm: int) -> dict:
    with tempfile.TemporaryDirectory(prefix="forehand-demo-time-") as folder:
        clone = Path(folder) / "forehand"
        subprocess.run(["git", "clone", "-q", str(ROOT), str(clone)], check=True)
        env = {**os.environ, "PYTHONPATH": str(clone / "src")}
        env.pop("NUMBA_CACHE_DIR", None)  # the clone's own, empty cache
        forehand = [sys.executable, "-m", "forehand.cli.main"]
        work = Path(folder) / "work"
        work.mkdir()
        run = {"clone": index}
        run["warmup_s"], _ = _timed([*forehand, "warmup", "--quiet"], work, env)
        run["first_solve_s"], _ = _timed([*forehand, "solve", "--time-limit", "2"], work, env)
        demos = []
        for k in range(1 + warm):
            seconds, out = _timed([*forehand, "demo", "--out", f"demo{k}", "--no-progress"],
                                  work, env)  # fmt: skip
            demos.append({"seconds": seconds, "breakdown": _demo_breakdown(out)})
            print(f"  clone {index}: demo {'first' if k == 0 else f'warm {k}'} {seconds:.1f} s  "
                  f"({demos[-1]['breakdown']})", flush=True)  # fmt: skip
        run["first_demo_s"] = demos[0]["seconds"]
        run["warm_demo_s"] = [d["seconds"] for d in demos[1:]]
        run["breakdowns"] = [d["breakdown"] for d in demos]
        print(f"  clone {index}: warmup {run['warmup_s']:.0f} s, first solve "
              f"{run['first_solve_s']:.2f} s", flush=True)  # fmt: skip
        return run


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--clones", type=int, default=3, help="fresh clones (first runs)")
    parser.add_argument("--warm", type=int, default=1, help="warm demos after each first one")
    args = parse_args(parser, argv)
    meta = provenance()
    runs = []
    for index in range(args.clones):
        runs.append(one_clone(index + 1, args.warm))
    first = [r["first_demo_s"] for r in runs]
    warm = [s for r in runs for s in r["warm_demo_s"]]
    solves = [r["first_solve_s"] for r in runs]
    warmups = [r["warmup_s"] for r in runs]
    result = {
        **meta,
        "first_s": first,
        "warm_s": warm,
        "median_first_s": statistics.median(first),
        "median_warm_s": statistics.median(warm) if warm else None,
        "first_solve_s": solves,
        "median_first_solve_s": statistics.median(solves),
        "warmup_s": warmups,
        "median_warmup_s": statistics.median(warmups),
        "targets": {"first_s": TARGET_FIRST_S, "warm_s": TARGET_WARM_S,
                    "first_solve_s": TARGET_SOLVE_S},  # fmt: skip
        "runs": runs,
    }
    write_atomic(RESULTS / "demo_time.json", json.dumps(result, indent=2) + "\n")

    def row(what, values, target):
        median = statistics.median(values)
        mark = "met" if median <= target else "**missed**"
        shown = ", ".join(f"{v:.1f}" for v in values)
        return f"| {what} | {median:.1f} | {shown} | <= {target:g} ({mark}) |"

    lines = [
        "| what | median s | runs s | target s |",
        "| --- | ---: | --- | --- |",
        row("`forehand demo`, first after install", first, TARGET_FIRST_S),
    ]
    if warm:
        lines.append(row("`forehand demo`, warm", warm, TARGET_WARM_S))
    lines += [
        row("`forehand solve --time-limit 2`, first after install", solves, TARGET_SOLVE_S),
        f"| `forehand warmup` on an empty cache | {statistics.median(warmups):.0f} | "
        + ", ".join(f"{v:.0f}" for v in warmups) + " | |",
        "",
        f"{args.clones} fresh clones of {meta['commit']}; each command a process of its own, wall "
        "clock from outside. Where the demo's time went, per run:",
        "",
        *[f"- clone {r['clone']}: " + "; ".join(r["breakdowns"]) for r in runs],
    ]
    write_report("demo_time", "A newcomer's wait: the demo and the first solve",
                 "\n".join(lines), meta=meta)  # fmt: skip
    print("\n".join(lines))
    return 0


if __name__ == "__main__":
    sys.exit(main())
