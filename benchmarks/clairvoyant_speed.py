"""How long the clairvoyant reference takes per shift, this tree against another checkout.

    python benchmarks/clairvoyant_speed.py --against /tmp/wt_clair_base
    python benchmarks/clairvoyant_speed.py --against /tmp/old --seeds 0,1,2 --units 4 --long 8

Each measurement is one :func:`~forehand.hrc.bench.clairvoyant.run_clairvoyant` shift (dev
seeds of the default cell family, its default settings) in a fresh process of its own after a
warm-up shift of one unit (compile caches and imports are not counted); the two trees
alternate shift by shift so that a busy machine slows both alike. Reported: per seed the
seconds in each tree and their ratio, the medians over the seeds, and (``--long``) the seconds
of one longer shift in each tree (the benchmark's 8-unit shift). Each shift's throughput and
search stats must agree between the trees (the speed-up changes no result; the full check is
``benchmarks/clairvoyant_equality.py``). Writes ``benchmarks/results/clairvoyant_speed.md``.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
from pathlib import Path

from _results import ROOT, parse_args, provenance, write_report

WORKER = r"""
import json, sys, time
from forehand.hrc.cell.layouts import LayoutFamily, make_layout
try:  # the packages since the layout; a checkout before it: hrc.loop
    from forehand.hrc.bench.clairvoyant import run_clairvoyant
    from forehand.hrc.bench.shift_metrics import shift_metrics
    from forehand.hrc.scenario.shift import ShiftConfig
except ImportError:
    from forehand.hrc.loop.clairvoyant import run_clairvoyant
    from forehand.hrc.loop.shift import ShiftConfig
    from forehand.hrc.loop.shift_metrics import shift_metrics
seed, units, mode = int(sys.argv[1]), int(sys.argv[2]), sys.argv[3] or None
run_clairvoyant(make_layout(seed, LayoutFamily()), seed, ShiftConfig(units=1), safety_mode=mode)
cell = make_layout(seed, LayoutFamily())
started = time.perf_counter()
run, stats = run_clairvoyant(cell, seed, ShiftConfig(units=units), safety_mode=mode)
wall = time.perf_counter() - started
print(json.dumps({"wall": wall, "throughput": repr(shift_metrics(run).throughput),
                  "stats": [stats.choices, stats.forks, stats.completions, stats.switches]}))
"""


def measure(tree: Path, seed: int, units: int, mode: str) -> dict:
    env = dict(os.environ, PYTHONPATH=str(tree / "src"), OMP_NUM_THREADS="1")
    done = subprocess.run([sys.executable, "-c", WORKER, str(seed), str(units), mode], env=env,
                          capture_output=True, text=True, check=False, cwd=tree)  # fmt: skip
    if done.returncode != 0:
        raise RuntimeError(f"{tree}: seed {seed} failed:\n{done.stderr[-2000:]}")
    return json.loads(done.stdout.strip().splitlines()[-1])


def pair(trees: dict[str, Path], seed: int, units: int, mode: str) -> dict[str, dict]:
    got = {name: measure(tree, seed, units, mode) for name, tree in trees.items()}
    a, b = got["before"], got["after"]
    if (a["throughput"], a["stats"]) != (b["throughput"], b["stats"]):
        raise RuntimeError(f"seed {seed}, {units} units: the trees disagree: {a} vs {b}")
    print(f"seed {seed}, {units} units: before {a['wall']:.1f} s, after {b['wall']:.1f} s "
          f"({a['wall'] / b['wall']:.2f}x); {a['stats']}", flush=True)  # fmt: skip
    return got


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--against", type=Path, required=True,
                        help="the checkout before the change")  # fmt: skip
    parser.add_argument("--seeds", default="0,1,2", help="dev seeds (the median is over them)")
    parser.add_argument("--units", type=int, default=4)
    parser.add_argument("--long", type=int, default=8, help="units of the one long shift (0: none)")
    parser.add_argument("--long-seed", type=int, default=0)
    parser.add_argument("--mode", default="", help="safety mode (default: the cell's)")
    parser.add_argument("--quick", action="store_true", help="one 2-unit shift, no file written")
    args = parse_args(parser)
    meta = None if args.quick else provenance()
    trees = {"before": args.against.resolve(), "after": ROOT}
    seeds = [0] if args.quick else [int(s) for s in args.seeds.split(",")]
    units = 2 if args.quick else args.units
    rows = [(seed, pair(trees, seed, units, args.mode)) for seed in seeds]
    before = statistics.median(r["before"]["wall"] for _, r in rows)
    after = statistics.median(r["after"]["wall"] for _, r in rows)
    ratio = statistics.median(r["before"]["wall"] / r["after"]["wall"] for _, r in rows)
    lines = [f"| seed | units | choices, forks, completions, switches | before (s) | after (s) "
             "| before / after |", "| ---: | ---: | --- | ---: | ---: | ---: |"]  # fmt: skip
    for seed, r in rows:
        a, b = r["before"], r["after"]
        lines.append(f"| {seed} | {units} | {', '.join(map(str, a['stats']))} | {a['wall']:.1f} "
                     f"| {b['wall']:.1f} | {a['wall'] / b['wall']:.2f} |")  # fmt: skip
    lines.append(f"| median | {units} | | {before:.1f} | {after:.1f} | {ratio:.2f} |")
    text = (f"run_clairvoyant (default ClairvoyantConfig), dev seeds {args.seeds} of the default "
            f"cell family, safety mode {args.mode or 'the cell default'}; one process per shift "
            f"after a 1-unit warm-up, the trees alternated; every shift's throughput and search "
            f"stats equal in both trees.\n\n" + "\n".join(lines)
            + f"\n\nSpeed-up (median over the seeds of before / after): **{ratio:.2f}x** "
            f"(ratio of the medians {before / after:.2f}x).")  # fmt: skip
    if args.long and not args.quick:
        r = pair(trees, args.long_seed, args.long, args.mode)
        a, b = r["before"]["wall"], r["after"]["wall"]
        text += (f"\n\nOne {args.long}-unit shift (seed {args.long_seed}): before {a:.0f} s, "
                 f"after {b:.0f} s ({a / b:.2f}x); stats {r['before']['stats']}.")  # fmt: skip
    text += (f"\n\n`before`: {trees['before']} (the code before the change); `after`: this "
             f"tree. Seconds are wall clock on a machine shared with other work: compare the "
             f"ratio, not the seconds.")  # fmt: skip
    print(text)
    if not args.quick:
        write_report("clairvoyant_speed", "Clairvoyant reference: seconds per shift", text,
                     meta=meta)  # fmt: skip


if __name__ == "__main__":
    main()
