"""The references that bound the room, measured on dev shifts (never held-out: this tunes).

    python benchmarks/references.py --allow-dirty               # 4 dev shifts, the ablation
    python benchmarks/references.py --episodes 8 --resume       # more shifts, continuing
    python benchmarks/references.py --quick                     # 1 short shift, nothing written

Every planner and the three references (``forehand.hrc.bench.references``: clairvoyant, ghost,
noise-floor) on the same dev shifts of the default cell family (pfl, 8 units). Reports per
shift the clairvoyant reference against its base policies and every planner, the share of
shifts where it is at least each planner (target >= 95 %), its seconds per shift, the cell's
four numbers with paired intervals, and an ablation of the clairvoyant's look-ahead (the next
1 or 2 visits against each candidate completed to the end of the shift) on shorter shifts.
Writes ``benchmarks/results/references.md`` and ``references.json`` (rows; ``--resume``).
"""

from __future__ import annotations

import argparse
import time
from dataclasses import replace

import numpy as np
from _results import RESULTS, parse_args, provenance, write_report

from forehand.hrc.bench.clairvoyant import ClairvoyantConfig, run_clairvoyant
from forehand.hrc.bench.collab import (
    BenchSettings,
    format_summary,
    run_to_file,
    section_results,
    values,
)
from forehand.hrc.bench.references import LABELS
from forehand.hrc.bench.room import at_least
from forehand.hrc.bench.shift_metrics import shift_metrics
from forehand.hrc.cell.layouts import LayoutFamily, make_layout
from forehand.hrc.scenario.shift import ShiftConfig, run_shift
from forehand.hrc.scenario.splits import split_seeds

PLANNERS = ("reactive", "gate-first", "proactive:constant-velocity", "proactive:track",
            "proactive:perfect")  # fmt: skip
LOOKAHEADS = (("next visit", dict(horizon=1)), ("next 2 visits", dict(horizon=2)),
              ("next 2, top 2 completed", dict(horizon=2, completions=2)),
              ("next 3 visits", dict(horizon=3)), ("whole shift", dict(horizon=None)))


def _track_ships() -> bool:
    from forehand.hrc.tracks.forecaster import DEFAULT_TRACK_CHECKPOINT

    return DEFAULT_TRACK_CHECKPOINT.is_file()


def _lookahead_row(job) -> dict:
    seed, units = job
    config = ShiftConfig(units=units)
    cell = make_layout(seed, LayoutFamily())
    base = ClairvoyantConfig()
    row = {"seed": seed}
    for spec in base.bases:
        row[spec] = shift_metrics(run_shift(cell, seed, spec, config)).throughput
    for name, change in LOOKAHEADS:
        began = time.perf_counter()
        run, _ = run_clairvoyant(cell, seed, config, replace(base, **change))
        row[name] = shift_metrics(run).throughput
        row["s " + name] = time.perf_counter() - began
    print(f"look-ahead seed {seed}: " + ", ".join(f"{n} {row[n]:.3f} ({row['s ' + n]:.0f} s)"
                                                  for n, _ in LOOKAHEADS), flush=True)  # fmt: skip
    return row


def ablation(seeds, units: int, workers: int) -> list[str]:
    """The clairvoyant's look-ahead on short shifts: per setting its throughput and seconds,
    and how far each falls short of completing every candidate to the end of the shift."""
    from concurrent.futures import ProcessPoolExecutor

    with ProcessPoolExecutor(max(1, workers)) as pool:
        rows = list(pool.map(_lookahead_row, [(s, units) for s in seeds]))
    names = [n for n, _ in LOOKAHEADS]
    bases = list(ClairvoyantConfig().bases)
    lines = ["| seed | " + " | ".join(bases + names) + " |",
             "| ---: |" + " ---: |" * (len(bases) + len(names))]  # fmt: skip
    for row in rows:
        cells = [f"{row[n]:.3f}" for n in bases] + [f"{row[n]:.3f} ({row['s ' + n]:.0f} s)"
                                                   for n in names]  # fmt: skip
        lines.append(f"| {row['seed']} | " + " | ".join(cells) + " |")
    full = np.array([r["whole shift"] for r in rows])
    lines += ["", "| look-ahead | mean vs whole shift (%) | shifts below it | mean seconds |",
              "| --- | ---: | ---: | ---: |"]  # fmt: skip
    for name in names:
        mine = np.array([r[name] for r in rows])
        gap = 100 * (mine.mean() / full.mean() - 1)
        seconds = np.mean([r["s " + name] for r in rows])
        lines.append(f"| {name} | {gap:+.2f} | {int(np.sum(mine < full))} of {len(rows)} | "
                     f"{seconds:.0f} |")  # fmt: skip
    return lines


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=int, default=4)
    parser.add_argument("--units", type=int, default=8)
    parser.add_argument("--ablation-episodes", type=int, default=2)
    parser.add_argument("--ablation-units", type=int, default=3)
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--resume", action="store_true")
    parser.add_argument("--quick", action="store_true", help="1 short shift, nothing written")
    parser.add_argument("--lookahead-only", action="store_true",
                        help="only the look-ahead ablation (results/references_lookahead.md)")
    args = parse_args(parser)
    meta = None if args.quick else provenance(args.allow_dirty)
    if args.lookahead_only:
        seeds = split_seeds("dev", args.ablation_episodes, first=args.episodes)
        lines = ablation(seeds, args.ablation_units, args.workers)
        text = "\n".join([
            f"Dev shifts {seeds[0]}..{seeds[-1]}, {args.ablation_units} units, the default cell "
            f"family (pfl), {args.workers} processes on 2 cores shared with other sessions. "
            f"Clairvoyant: {ClairvoyantConfig()}, the look-ahead changed. Throughput "
            "(inspections / min) and seconds per shift:", "", *lines])  # fmt: skip
        print(text)
        write_report("references_lookahead", "The clairvoyant reference's look-ahead (dev "
                     "shifts)", text, meta=meta)  # fmt: skip
        return
    planners = PLANNERS if _track_ships() else tuple(p for p in PLANNERS if p != "proactive:track")
    episodes, units = (1, 2) if args.quick else (args.episodes, args.units)
    seeds = split_seeds("dev", episodes)
    settings = BenchSettings(seeds=seeds, planners=planners, shift=ShiftConfig(units=units))
    path = RESULTS / "references.json" if not args.quick else RESULTS / "references_quick.json"
    if args.quick and path.exists():
        path.unlink()
    started = time.perf_counter()
    document = run_to_file({"dev": settings}, path, purpose="tune", workers=args.workers,
                           resume=args.resume,
                           progress=lambda name, r: print(f"seed {r.seed}: {r.seconds:.0f} s",
                                                          flush=True))  # fmt: skip
    wall = time.perf_counter() - started
    results = section_results(document["sections"]["dev"])
    cv = values(results, "clairvoyant", "throughput")
    lines = ["| seed | " + " | ".join(planners) + " | clairvoyant | ghost | noise-floor | "
             "clairvoyant s |", "| ---: |" + " ---: |" * (len(planners) + 4)]  # fmt: skip
    for r in results:
        cells = [f"{r.metrics[p].throughput:.2f}" for p in (*planners, "clairvoyant", "ghost",
                                                            "noise-floor")]  # fmt: skip
        lines.append(f"| {r.seed} | " + " | ".join(cells) +
                     f" | {r.metrics['clairvoyant'].wall_seconds:.0f} |")  # fmt: skip
    seconds = values(results, "clairvoyant", "wall_seconds")
    shares = [f"{p} {at_least(cv, values(results, p, 'throughput')):.0%}" for p in planners]
    parts = [
        f"Dev shifts {seeds[0]}..{seeds[-1]} ({len(seeds)}), {units} units, the default cell "
        f"family (pfl); wall {wall / 60:.1f} min on {args.workers} processes (2 cores shared with "
        "other sessions: seconds are upper bounds). Clairvoyant: "
        f"{ClairvoyantConfig()}.", "",
        "Throughput (inspections / min) per shift:", "", *lines, "",
        f"clairvoyant >= planner on: {', '.join(shares)} of shifts (target >= 95 %).", "",
        f"clairvoyant seconds per shift: mean {np.mean(seconds):.0f}, max {np.max(seconds):.0f} "
        f"(one process; the whole shift with every fork).", "",
        "## The benchmark's summary", "", format_summary(results), "",
        f"Labels: {'; '.join(f'{k}: {v}' for k, v in LABELS.items())}.",
    ]
    parts += ["", "The look-ahead's ablation: references_lookahead.md "
              "(`python benchmarks/references.py --lookahead-only`)."]
    text = "\n".join(parts)
    print(text)
    if not args.quick:
        write_report("references", "References that bound the room (dev shifts)", text,
                     meta=meta)  # fmt: skip


if __name__ == "__main__":
    main()
