"""Does ``solve`` keep its time limit? The overshoot on the largest instances of every set.

    python benchmarks/time_limit.py              # 3 largest instances per set, 0.5 / 2 / 5 s

The anytime settings of ``forehand solve --time-limit`` (unlimited starts). The target: a run returns within 2 % + 50 ms of its limit, the kernels' load (or
first compilation) excluded and reported apart (``Result.load_seconds``). The search checks the
deadline once a descent pass (the 1-shift and lateness descents, each VND round, each shake),
so a run can end mid-descent with the best tour found so far.
Writes ``benchmarks/results/time_limit.md``.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

from _results import parse_args, provenance, write_report

SHARED = Path(__file__).resolve().parents[2] / "shared" / "tsptw"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--limits", default="0.5,2,5")
    parser.add_argument("--per-set", type=int, default=3)
    args = parse_args(parser)
    meta = provenance(args.allow_dirty)
    from forehand.sequencing import read, solve
    from forehand.sequencing.params import GVNSParams

    anytime = GVNSParams.anytime()  # what `forehand solve --time-limit` runs: unlimited starts

    limits = [float(v) for v in args.limits.split(",")]
    tic = time.perf_counter()
    first = solve(read(SHARED / "Dumas" / "n20w20.001.txt"), time_limit=0.1)
    rows, worst = [], -1.0
    for folder in sorted(
        p for p in SHARED.iterdir() if p.is_dir() and p.name != "best_known_tours"
    ):
        instances = [f for f in folder.iterdir() if f.is_file() and f.suffix not in (".md", ".csv")]
        files = sorted(instances, key=lambda f: f.stat().st_size)[-args.per_set :]
        for path in files:
            data = read(path)
            for limit in limits:
                began = time.perf_counter()
                result = solve(data, time_limit=limit, seed=0, params=anytime)
                wall = time.perf_counter() - began
                allowance = 0.02 * limit + 0.05
                worst = max(worst, result.runtime - limit - allowance)
                rows.append((folder.name, path.stem, data.num_customers, limit, result.runtime,
                             wall, result.runtime - limit <= allowance))  # fmt: skip
    lines = [
        f"Kernels loaded (first call in the process) in {first.load_seconds:.3f} s, not counted "
        f"in any run's time; the whole script {time.perf_counter() - tic:.0f} s.", "",
        "| set | instance | n | limit (s) | runtime (s) | wall of the call (s) | within 2 % + 50 ms |",
        "|---|---|---|---|---|---|---|",
    ]  # fmt: skip
    for set_, name, n, limit, runtime, wall, ok in rows:
        lines.append(f"| {set_} | {name} | {n} | {limit:g} | {runtime:.3f} | {wall:.3f} | "
                     f"{'yes' if ok else 'NO'} |")  # fmt: skip
    met = sum(r[-1] for r in rows)
    lines += ["", f"{met} of {len(rows)} runs within the allowance; the worst run "
              f"{worst * 1000:+.0f} ms against its allowance (negative: inside it)."]  # fmt: skip
    body = "\n".join(lines)
    print(body)
    write_report("time_limit", "solve: the time limit kept", body, meta=meta)


if __name__ == "__main__":
    main()
