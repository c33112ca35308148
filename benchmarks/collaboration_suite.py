"""Planners on a seeded scenario suite: makespan, safety stops, interferences (simulation time).

    python benchmarks/collaboration_suite.py [--episodes 40] [--seconds 60] [--workers 2]
    python benchmarks/collaboration_suite.py --forecaster src/forehand/data/forecaster_sim_xxs.pt

Every planner meets the same seeded hand episodes (``people.generate_episode``, seeds 0..N-1) on
the default workcell, under the same safety supervisor (``forehand.hrc.bench.suite.run_suite``). The
forecast-driven planners (proactive, paper) get *perfect* forecasts by default: the true hands at
the FHP key times, which measures the planning side alone. With ``--forecaster`` they get the
learned forecaster on frames rendered from the overhead camera (160 x 120) instead.

Seeds 0-19 are the ones the planners were developed on; the table reports them, the held-out
seeds 20-39 and all of them separately, so a reader can see what tuning bought.
"""

from __future__ import annotations

import argparse
import statistics
import time

from _results import parse_args, write_report

from forehand.hrc.bench.suite import run_suite
from forehand.hrc.cell.workcell import Workcell
from forehand.hrc.runtime.metrics import aggregate, format_table, paired_difference
from forehand.hrc.scenario.episode_frames import with_image_size

DEVELOPMENT_SEEDS = 20


def differences(metrics: dict, index) -> str:
    """Every planner against reactive, paired by episode: makespan (s) and safety stops, the
    mean with a bootstrap 95 % interval, and the best and the worst episode."""
    lines = [
        "| vs reactive | makespan diff (s) [95 % CI] | best / worst episode | stops diff "
        "[95 % CI] | best / worst episode |",
        "| --- | --- | --- | --- | --- |",
    ]
    base = metrics["reactive"]
    for name, rows in metrics.items():
        if name == "reactive":
            continue
        cells = [name]
        for key in ("makespan", "safety_stops"):
            d = paired_difference([getattr(rows[i], key) for i in index],
                                  [getattr(base[i], key) for i in index])  # fmt: skip
            cells += [f"{d.mean:+.2f} [{d.low:+.2f}, {d.high:+.2f}]",
                      f"{d.best:+.2f} / {d.worst:+.2f}"]  # fmt: skip
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


def targets(rows: dict) -> str:
    """Issue 5's targets for proactive, measured on ``rows`` ({planner: aggregate})."""

    def change(planner, other, key):
        return 100 * (rows[planner][key] - rows[other][key]) / rows[other][key]

    return (
        f"proactive vs reactive: stops {change('proactive', 'reactive', 'safety_stops_sum'):+.1f} % "
        f"(target <= -50 %), makespan {change('proactive', 'reactive', 'makespan_mean'):+.1f} % "
        f"(target <= -10 %); vs the oracle (a reference, not a bound) makespan "
        f"{change('proactive', 'oracle', 'makespan_mean'):+.1f} %; vs paper stops "
        f"{change('proactive', 'paper', 'safety_stops_sum'):+.1f} %, makespan "
        f"{change('proactive', 'paper', 'makespan_mean'):+.1f} %"
    )


def main() -> None:  # (run as a script: the workers are spawned and re-import this module)
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=int, default=40)
    # 60 s: under speed and separation monitoring the robot's 4 inspections take about as long,
    # so the person is there for the whole of the robot's work
    parser.add_argument("--seconds", type=float, default=60.0)
    parser.add_argument("--workers", type=int, default=2, help="episodes in this many processes")
    parser.add_argument("--forecaster", help="checkpoint: learned forecasts instead of perfect")
    args = parse_args(parser)
    workcell, forecaster = Workcell(), None
    if args.forecaster:
        from forehand.forecasting.predictor import Forecaster

        forecaster = Forecaster.from_checkpoint(args.forecaster, device="cpu")
        workcell = with_image_size(workcell, (160, 120))  # the default forecaster's frames
    started = time.monotonic()
    run = run_suite(workcell, episodes=args.episodes, seconds=args.seconds, forecaster=forecaster,
                    workers=args.workers)  # fmt: skip
    wall = time.monotonic() - started
    groups = {"all": range(args.episodes)}
    if args.episodes > DEVELOPMENT_SEEDS:
        groups = {
            f"development seeds 0-{DEVELOPMENT_SEEDS - 1}": range(DEVELOPMENT_SEEDS),
            f"held-out seeds {DEVELOPMENT_SEEDS}-{args.episodes - 1}": range(
                DEVELOPMENT_SEEDS, args.episodes
            ),
            f"all {args.episodes}": range(args.episodes),
        }
    sections = []
    for title, index in groups.items():
        rows = {name: aggregate([m[i] for i in index]) for name, m in run.metrics.items()}
        sections.append(f"### {title}\n\n{format_table(rows)}\n\n{targets(rows)}\n\n"
                        f"{differences(run.metrics, list(index))}")  # fmt: skip
    steps = run.loop_step_ms
    source = "learned" if forecaster else "perfect"
    body = (
        f"{args.episodes} seeded episodes of {args.seconds:.0f} s, default workcell (4 workpieces), "
        f"planning every 1 s, {source} forecasts for proactive and paper; hands seen through the "
        f"default simulated tracker (1 cm noise, 50 ms latency, 2 % dropouts, occlusion by the "
        f"arm); speed and separation monitoring (ISO/TS 15066) under every planner; "
        f"{wall:.0f} s wall.\n\n"
        + "\n\n".join(sections)
        + f"\n\nProactive loop step (forecast + occupancy + DynamicVNS + rollouts): median "
        f"{statistics.median(steps):.1f} ms, 90th percentile "
        f"{sorted(steps)[int(0.9 * len(steps))]:.1f} ms over {len(steps)} steps.\n"
    )
    print(body)
    name = "collaboration_suite_learned" if forecaster else "collaboration_suite"
    write_report(name, "Planners on a seeded scenario suite", body)


if __name__ == "__main__":
    main()
