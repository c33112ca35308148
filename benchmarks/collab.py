"""The collaboration benchmark on held-out shifts: planners, references, intervals, a sweep.

    python benchmarks/collab.py                       # held-out, 100 shifts, deviation 0.1
    python benchmarks/collab.py --sweep 0,0.25,0.5    # and the deviation sweep
    python benchmarks/collab.py --resume              # continue an interrupted run

Every planner meets the same 100 held-out shifts (``forehand.hrc.bench.collab``: a workcell of
the default family, a person with a routine, 8 units of work, the simulated tracker); the
differences against reactive get bootstrap 95 % intervals. The sweep runs reactive and the
proactive planner on the routine model and on knowable forecasts (without the hindsight
reference, which costs seven more shifts per seed) at other deviation rates. Writes
``benchmarks/results/collab.md``, ``collab.json`` (one row per shift and planner) and
``collab_deviation.png``.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

from _results import RESULTS, parse_args, provenance, write_report

from forehand.hrc.bench.collab import (
    BenchSettings,
    format_summary,
    relative_difference,
    run_to_file,
    section_results,
    summary,
    values,
    with_deviation,
)
from forehand.hrc.scenario.shift import ShiftConfig
from forehand.hrc.scenario.splits import split_seeds

SWEEP_PLANNERS = ("reactive", "proactive:routine", "proactive:knowable")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--episodes", type=int, default=100)
    parser.add_argument("--sweep-episodes", type=int, default=100)
    parser.add_argument("--units", type=int, default=8)
    parser.add_argument("--deviation", type=float, default=0.1)
    parser.add_argument("--sweep", default="0,0.25,0.5", help="other deviation rates ('' for none)")
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--split", default="heldout", choices=("dev", "heldout"))
    parser.add_argument("--resume", action="store_true")
    parser.add_argument("--quick", action="store_true", help="4 dev shifts, no file written")
    args = parse_args(parser)
    shift = ShiftConfig(units=args.units)
    split, episodes = ("dev", 4) if args.quick else (args.split, args.episodes)
    main_settings = with_deviation(
        BenchSettings(seeds=split_seeds(split, episodes), shift=shift), args.deviation
    )
    sections = {f"deviation={args.deviation:g}": main_settings}
    rates = [float(r) for r in args.sweep.split(",") if r.strip()] if not args.quick else []
    sweep_seeds = split_seeds(split, args.sweep_episodes)
    for rate in rates:
        if rate == args.deviation:
            continue
        base = BenchSettings(seeds=sweep_seeds, planners=SWEEP_PLANNERS, shift=shift,
                             references=())  # fmt: skip
        sections[f"deviation={rate:g}"] = with_deviation(base, rate)
    if args.quick:  # a smoke run: rows to a temporary file, nothing under results/
        import tempfile

        path = Path(tempfile.mkdtemp(prefix="forehand-collab-")) / "collab.json"
    else:
        path = RESULTS / "collab.json"
    meta = provenance() if not args.quick else {}
    started = time.perf_counter()

    def progress(section, result):
        print(f"{section} seed {result.seed} ({result.layout}) {result.seconds:.0f} s", flush=True)

    document = run_to_file(sections, path, workers=args.workers, resume=args.resume,
                           progress=progress)  # fmt: skip
    wall = time.perf_counter() - started
    document["provenance"] = meta
    parts = [
        f"Split {split}; {shift.units} units per shift, shifts end unfinished after "
        f"{shift.max_seconds:.0f} s; the layout family's workcells (4-16 workpieces in rows, grids "
        f"and random placements, service 0.5-5 s); the simulated tracker (50 ms latency, 1 cm "
        f"noise, dropouts, occlusion by the arm); wall {wall / 60:.1f} min on {args.workers} "
        "processes (resumed runs count only their own part).",
        "",
        "Throughput is inspections per minute; stops per minute and throughput are relative "
        "differences of the means (%), time to finish in seconds, person waiting in percentage "
        "points of the shift; every interval is a paired bootstrap 95 % interval over shifts.",
    ]
    for name, section in document["sections"].items():
        results = section_results(section)
        parts += ["", f"## {name} ({len(results)} shifts)", "", format_summary(results)]
        if "hindsight" in results[0].metrics:
            winners: dict[str, int] = {}
            for r in results:
                winners[r.hindsight_from] = winners.get(r.hindsight_from, 0) + 1
            ranked = ", ".join(
                f"{k} {v}" for k, v in sorted(winners.items(), key=lambda kv: -kv[1])
            )
            parts += ["", f"hindsight's best policy per shift: {ranked}"]
    parts += ["", targets(document)]
    if not args.quick:
        from forehand.hrc.reports.collab_plots import plot_deviation_sweep

        if len(document["sections"]) > 1:  # a sweep: its picture
            plot_deviation_sweep(document, RESULTS / "collab_deviation.png")
        (RESULTS / "collab.json").write_text(json.dumps(document, indent=1, allow_nan=True))
        write_report("collab", "Collaboration benchmark: planners on shifts of a person with a routine",
                     "\n".join(parts))  # fmt: skip
    else:
        print("\n".join(parts))


def targets(document: dict) -> str:
    """The issue's targets on the main section, met or not, with the measured numbers."""
    name = next(iter(document["sections"]))
    planners = summary(section_results(document["sections"][name]))["planners"]
    lines = ["## Targets (first section)", "", "| target | measured | met |", "| --- | --- | --- |"]

    def check(label, planner, key, bound, below=False):
        if planner not in planners:
            return
        mean, low, high = planners[planner][key]
        met = (high <= bound) if below else (low >= bound)
        lines.append(
            f"| {label} | {mean:+.1f} % [{low:+.1f}, {high:+.1f}] | {'yes' if met else 'no'} |"
        )

    check(
        "hindsight >= +20 % throughput vs reactive", "hindsight", "throughput_vs_reactive_pct", 20
    )
    check(
        "proactive:knowable >= +15 % throughput",
        "proactive:knowable",
        "throughput_vs_reactive_pct",
        15,
    )
    check(
        "proactive:knowable <= -50 % stops per minute",
        "proactive:knowable",
        "stops_vs_reactive_pct",
        -50,
        below=True,
    )
    # the track forecaster's (issue 12): the same bars, and within 5 % of knowable
    check("proactive:track >= +15 % throughput", "proactive:track",
          "throughput_vs_reactive_pct", 15)  # fmt: skip
    check("proactive:track <= -50 % stops per minute", "proactive:track",
          "stops_vs_reactive_pct", -50, below=True)  # fmt: skip
    results = section_results(document["sections"][name])
    if {"proactive:track", "proactive:knowable"} <= set(planners):
        mean, low, high = relative_difference(
            values(results, "proactive:track", "throughput"),
            values(results, "proactive:knowable", "throughput"),
        )
        lines.append(
            f"| proactive:track throughput within 5 % of proactive:knowable | {mean:+.1f} % "
            f"[{low:+.1f}, {high:+.1f}] | {'yes' if low >= -5 else 'no'} |"
        )
    return "\n".join(lines)


if __name__ == "__main__":
    main()
