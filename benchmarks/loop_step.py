"""One proactive planning step: occupancy + DynamicVNS replan + rollouts, wall time per call.

    python benchmarks/loop_step.py [--episodes 10] [--seconds 40] [--profile] [--no-write]

The proactive planner runs the seeded collaboration suite (``forehand.hrc.bench.suite.run_suite``,
default workcell, seeds 0..N-1) with *perfect* forecasts, so every step plans against real hand
motion without a forecaster's cost; every ``plan()`` call the loop makes is timed
(``EpisodeLog.solve_seconds``: the whole step, from the forecast handed in to the decision). A
short episode first loads or compiles the sequencer's kernels and is not timed. Where the planner
reports them (``PlanDecision.extras["seconds"]``), the step is split into its stages. The
suite's makespan and safety stops are printed too, so a faster step that plans worse shows.

``--profile`` runs the timed suite under cProfile and prints the functions that take the most
cumulative time (timings are then inflated by the profiler; the table still prints).
"""

from __future__ import annotations

import argparse
import cProfile
import io
import pstats
import statistics
import time

import numpy as np
from _results import write_report

from forehand.hrc.bench.suite import run_suite
from forehand.hrc.cell.workcell import Workcell

PLANNER = "proactive"


def percentile(values: list[float], q: float) -> float:
    return float(np.percentile(values, q)) if values else float("nan")


def stage_rows(decisions) -> list[tuple[str, list[float]]]:
    """Per stage (the planner's ``extras["seconds"]``), the milliseconds of every step."""
    stages: dict[str, list[float]] = {}
    for _, decision in decisions:
        for stage, seconds in decision.extras.get("seconds", {}).items():
            stages.setdefault(stage, []).append(1e3 * seconds)
    return list(stages.items())


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=int, default=10)
    parser.add_argument("--seconds", type=float, default=40.0)
    parser.add_argument("--profile", action="store_true", help="cProfile the timed suite")
    parser.add_argument("--no-write", action="store_true", help="print only, no results file")
    args = parser.parse_args()
    workcell = Workcell()
    run_suite(workcell, episodes=1, seconds=5.0, first_seed=10_000, planners=(PLANNER,))
    profiler = cProfile.Profile() if args.profile else None
    started = time.perf_counter()
    if profiler is not None:
        profiler.enable()
    run = run_suite(
        workcell, episodes=args.episodes, seconds=args.seconds, planners=(PLANNER,),
        keep=range(args.episodes),
    )  # fmt: skip
    if profiler is not None:
        profiler.disable()
    wall = time.perf_counter() - started
    logs = [run.logs[(PLANNER, seed)] for seed in run.seeds]
    steps = [1e3 * s for log in logs for s in log.solve_seconds]
    decisions = [d for log in logs for d in log.decisions]
    metrics = run.metrics[PLANNER]
    rows = [("step (plan call)", steps), *stage_rows(decisions)]
    lines = [
        f"{len(steps)} proactive planning steps, {args.episodes} episodes of {args.seconds:g} s "
        f"(seeds 0..{args.episodes - 1}), perfect forecasts, default workcell; suite wall "
        f"{wall:.1f} s{' (under cProfile)' if profiler else ''}.",
        "",
        "| stage | median ms | p90 ms | max ms |",
        "| --- | ---: | ---: | ---: |",
    ]
    for name, values in rows:
        lines.append(
            f"| {name} | {statistics.median(values):.2f} | {percentile(values, 90):.2f} | "
            f"{max(values):.2f} |"
        )
    makespans = [m.makespan for m in metrics]
    lines += [
        "",
        f"planning quality: makespan mean {statistics.fmean(makespans):.2f} s, safety stops "
        f"{sum(m.safety_stops for m in metrics)}, paused {sum(m.paused_seconds for m in metrics):.1f} s "
        f"over the {args.episodes} episodes",
    ]
    body = "\n".join(lines)
    print(body)
    if profiler is not None:
        text = io.StringIO()
        pstats.Stats(profiler, stream=text).sort_stats("cumulative").print_stats(40)
        print(text.getvalue())
    if not args.no_write:
        write_report("loop_step", "One proactive planning step (perfect-forecast suite)", body)


if __name__ == "__main__":
    main()
