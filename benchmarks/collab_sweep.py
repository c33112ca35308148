"""The map: the collaboration benchmark over cells of the family, and what the full map costs.

    python benchmarks/collab_sweep.py                         # 3 modes x 2 spacings, 3 shifts a cell
    python benchmarks/collab_sweep.py --episodes 100 --spacing 0.10,0.12,0.14,0.15 \\
        --order adjacent,spread,assigned --executor ray --ray-address HEAD:6379   # the full map
    python benchmarks/collab_sweep.py --resume                # continue an interrupted run
    python benchmarks/collab_sweep.py --quick                 # 1 one-unit dev shift a cell, no
                                                              # references, nothing kept

What ``forehand bench collab --sweep safety=... --sweep spacing=... [--sweep order=...]`` does
(:mod:`forehand.hrc.bench.sweep`): every cell on the same held-out shifts, every planner and the
clairvoyant reference on the same shift within a cell (paired). Writes
``benchmarks/results/collab_sweep.md`` (the per-cell numbers with their intervals, where it
ran, how long it took, the CPU time a shift took per planner and reference, and from those the
CPU-hours of the full map: 3 modes x 4 spacings x 3 orders x 100 shifts), ``collab_sweep.json``
(``--resume`` continues it) and the heat map ``collab_sweep.png``.
"""

from __future__ import annotations

import argparse
import math

import numpy as np
from _results import RESULTS, parse_args, provenance, write_report
from _sweeps import run_recorded

from forehand.hrc.bench.collab import BenchSettings
from forehand.hrc.bench.executors import make_executor
from forehand.hrc.bench.sweep import (
    check_cells,
    format_map,
    parse_axis,
    sweep_sections,
)
from forehand.hrc.reports.collab_plots import plot_sweep_map
from forehand.hrc.scenario.shift import ShiftConfig
from forehand.hrc.scenario.splits import split_seeds

PLANNERS = ("reactive", "proactive:track")
REFERENCES = ("clairvoyant",)
FULL_MAP = {"safety": 3, "spacing": 4, "order": 3, "episodes": 100}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--modes", default="pfl,ssm,strict")
    parser.add_argument("--spacing", default="0.10,0.15", help="m between workpieces")
    parser.add_argument("--order", default=None, help="the person's orders (default: drawn)")
    parser.add_argument("--episodes", type=int, default=3, help="held-out shifts a cell")
    parser.add_argument("--planners", default=",".join(PLANNERS))
    parser.add_argument("--references", default=",".join(REFERENCES))
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--executor", choices=("local", "ray"), default="local")
    parser.add_argument("--ray-address", default=None)
    parser.add_argument("--resume", action="store_true")
    parser.add_argument("--quick", action="store_true", help="1 dev shift a cell, nothing kept")
    args = parse_args(parser)
    meta = None if args.quick else provenance()

    axes = [parse_axis(f"safety={args.modes}"), parse_axis(f"spacing={args.spacing}")]
    if args.order:
        axes.append(parse_axis(f"order={args.order}"))
    seeds = split_seeds("dev", 1) if args.quick else split_seeds("heldout", args.episodes)
    references = () if args.quick else tuple(r for r in args.references.split(",") if r)
    shift = ShiftConfig(units=1, max_seconds=60.0) if args.quick else ShiftConfig(units=8)
    base = BenchSettings(seeds=seeds, planners=tuple(args.planners.split(",")), shift=shift,
                         references=references)  # fmt: skip
    sections = sweep_sections(base, axes)
    check_cells(sections)
    name = "collab_sweep_quick" if args.quick else "collab_sweep"
    path = (RESULTS / f"{name}.json") if not args.quick else RESULTS.parent / f".{name}.json"
    executor = make_executor(args.executor, workers=args.workers, address=args.ray_address)
    document = run_recorded(sections, path, axes, executor=executor, resume=args.resume,
                            meta=meta)  # fmt: skip
    if args.quick:
        path.unlink()
        print(format_map(document))
        return
    runs = document["runs"]
    png = RESULTS / f"{name}.png"
    plot_sweep_map(document, png)
    write_report(name, "The map: where anticipation pays, per cell",
                 _body(document, args, runs), meta=meta)  # fmt: skip


def _body(document: dict, args, runs: list[dict]) -> str:
    rows = [r for s in document["sections"].values() for r in s["episodes"]]
    per: dict[str, list[float]] = {}
    for r in rows:
        if math.isfinite(r.get("wall_seconds", math.nan)):
            per.setdefault(r["planner"], []).append(r["wall_seconds"])
    shift_seconds = sum(float(np.mean(v)) for v in per.values())
    cells = FULL_MAP["safety"] * FULL_MAP["spacing"] * FULL_MAP["order"]
    full = cells * FULL_MAP["episodes"] * shift_seconds / 3600
    first = next(iter(document["sections"].values()))
    n_cells, episodes = len(document["sections"]), len(first["seeds"])
    timing = "\n".join(f"| {p} | {np.mean(v):.1f} | {np.median(v):.1f} | {len(v)} |"
                       for p, v in per.items())  # fmt: skip
    return f"""`forehand bench collab --sweep safety={args.modes} --sweep spacing={args.spacing}{f' --sweep order={args.order}' if args.order else ''} --split heldout --episodes {episodes} --planners {args.planners} --references {args.references}`: {n_cells} cells x {episodes} held-out shifts (seeds {first['seeds'][0]}..), 8 units a shift, shifts end unfinished after 300 s; the person's order drawn per person unless swept; the same shifts in every cell and, within a cell, for every planner and reference (paired).

Where it ran and how long it took: {_runs(runs)}. The machine was shared with other work (2 cores, a load of 4-10 while it ran), so these wall times and the CPU seconds below are upper bounds.

## The map

Room = clairvoyant - reactive (throughput, % of reactive's); shipped share = (proactive:track - reactive) / room; paired bootstrap 95 % intervals over the cell's shifts. {episodes} shifts a cell give wide intervals: this run shows the machinery and the cost, not the map's answer.

{format_map(document)}

![the map](collab_sweep.png)

## What the full map costs

Seconds per shift on this machine: each planner's and reference's run of a shift, timed in the worker process that ran it (wall time, one process per core; with other work on the machine it is more than the run's CPU time):

| run | mean (s) | median (s) | shifts |
| --- | ---: | ---: | ---: |
{timing}

One shift of all of them: {shift_seconds:.0f} s of one core. The full target, {FULL_MAP['safety']} modes x {FULL_MAP['spacing']} spacings x {FULL_MAP['order']} orders x {FULL_MAP['episodes']} shifts = {cells * FULL_MAP['episodes']} shifts with these runs: about **{full:.0f} core-hours** at most ({full / 2:.0f} h on 2 cores; {full / 64:.1f} h on 64 Ray CPUs, shifts being independent tasks). More planners add their own rows' seconds (the proactive planners about {np.mean(per.get('proactive:track', [0])):.0f} s each).
"""


def _runs(runs: list[dict]) -> str:
    parts = [f"{r['shifts']} shifts in {r['wall_s'] / 60:.1f} min on {r['executor']} "
             f"(started {r['started']}, commit {r['commit']})" for r in runs]
    total = sum(r["wall_s"] for r in runs) / 60
    return "; ".join(parts) + f"; {total:.1f} min in all"


if __name__ == "__main__":
    main()
