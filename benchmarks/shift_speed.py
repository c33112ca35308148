"""How long one simulated shift takes, per planner, against another checkout of forehand.

    python benchmarks/shift_speed.py                          # this tree, 6 dev shifts
    python benchmarks/shift_speed.py --against /tmp/old_tree  # and an older checkout, alternated

Each measurement runs one shift (``run_shift``: the person, the simulated tracker, the arm, the
supervisor and the planner) in a fresh process of its own after a warm-up shift, so compile
caches and imports are not counted; the two trees alternate run by run so that a noisy
machine affects both alike. Reported per planner: the median wall time per shift and per
simulated second (the cells may differ between the trees: a shorter shift is not a faster
loop), and the ratio of the medians. Writes ``benchmarks/results/shift_speed.md``.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
from pathlib import Path

from _results import ROOT, parse_args, write_report

PLANNERS = ("reactive", "proactive:track")

WORKER = r"""
import json, sys, time
from forehand.hrc.cell.layouts import make_layout
from forehand.hrc.scenario.shift import ShiftConfig, run_shift
planner, seeds, units = sys.argv[1], [int(s) for s in sys.argv[2].split(",")], int(sys.argv[3])
config = ShiftConfig(units=units)
run_shift(make_layout(seeds[0]), seeds[0], planner, config)  # warm-up: caches, models
out = []
for seed in seeds:
    cell = make_layout(seed)
    started = time.perf_counter()
    run = run_shift(cell, seed, planner, config)
    out.append((time.perf_counter() - started, float(run.log.times[-1])))
print(json.dumps(out))
"""


def measure(tree: Path, planner: str, seeds: list[int], units: int) -> list[tuple[float, float]]:
    """(wall s, simulated s) per shift of ``planner`` in the checkout at ``tree``."""
    env = dict(os.environ, PYTHONPATH=str(tree / "src"), OMP_NUM_THREADS="1")
    done = subprocess.run(
        [sys.executable, "-c", WORKER, planner, ",".join(map(str, seeds)), str(units)],
        env=env, capture_output=True, text=True, check=False, cwd=tree,
    )  # fmt: skip
    if done.returncode != 0:
        raise RuntimeError(f"{tree}: {planner} failed:\n{done.stderr[-2000:]}")
    return [tuple(row) for row in json.loads(done.stdout.strip().splitlines()[-1])]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--against", type=Path, help="another checkout to compare with")
    parser.add_argument("--planners", default=",".join(PLANNERS))
    parser.add_argument("--shifts", type=int, default=6, help="dev shifts per planner and tree")
    parser.add_argument("--units", type=int, default=8)
    parser.add_argument("--quick", action="store_true", help="2 shifts, no file written")
    args = parse_args(parser)
    shifts = 2 if args.quick else args.shifts
    trees = {"this": ROOT} | ({"against": args.against.resolve()} if args.against else {})
    rows = []
    for planner in [p for p in args.planners.split(",") if p]:
        runs: dict[str, list[tuple[float, float]]] = {name: [] for name in trees}
        for seed in range(shifts):  # alternate the trees, one shift at a time
            for name, tree in trees.items():
                runs[name] += measure(tree, planner, [seed], args.units)
        for name, got in runs.items():
            wall = statistics.median(w for w, _ in got)
            per = statistics.median(w / s for w, s in got)
            rows.append((planner, name, wall, statistics.median(s for _, s in got), 1000 * per))
    lines = ["| planner | tree | wall per shift (s) | simulated (s) | wall per simulated s (ms) |",
             "| --- | --- | ---: | ---: | ---: |"]  # fmt: skip
    lines += [f"| {p} | {t} | {w:.2f} | {s:.1f} | {m:.1f} |" for p, t, w, s, m in rows]
    if args.against:
        lines += ["", "| planner | this / against, per shift | per simulated second |",
                  "| --- | ---: | ---: |"]  # fmt: skip
        for planner in dict.fromkeys(r[0] for r in rows):
            mine = next(r for r in rows if r[0] == planner and r[1] == "this")
            theirs = next(r for r in rows if r[0] == planner and r[1] == "against")
            lines.append(f"| {planner} | {mine[2] / theirs[2]:.2f} | {mine[4] / theirs[4]:.2f} |")
    text = (f"Median of {shifts} dev shifts (seeds 0..{shifts - 1}, {args.units} units) per "
            f"planner and tree, each tree's shifts in their own process after a warm-up shift, "
            f"the trees alternated.\n\n" + "\n".join(lines))  # fmt: skip
    if args.against:
        text += f"\n\n`against`: {args.against}"
    print(text)
    if not args.quick:
        write_report("shift_speed", "Shift speed: one simulated shift per planner", text)


if __name__ == "__main__":
    main()
