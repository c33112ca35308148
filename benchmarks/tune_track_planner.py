"""Tune the probabilistic planner's risk level on development shifts (never on held-out ones).

    python benchmarks/tune_track_planner.py [--seeds 50000-50019] [--risks 0.3,0.5,0.7]

Every risk level and the reactive baseline run the same development shifts (seeds away from
the ones the shipped track forecaster was trained on, 0-339); the table gives throughput and
stops per minute against reactive with paired bootstrap 95 % intervals. Writes
``benchmarks/results/track_planner_tuning.md``.
"""

from __future__ import annotations

import argparse
import multiprocessing as mp
import time

import numpy as np
from _results import parse_args, write_report


def _run(job):
    seed, risk, checkpoint, units = job
    from forehand.hrc.cell.layouts import make_layout
    from forehand.hrc.loop.shift import ShiftConfig, run_shift
    from forehand.hrc.loop.shift_metrics import shift_metrics
    from forehand.hrc.planning.probabilistic import ProbabilisticConfig, ProbabilisticPlanner
    from forehand.hrc.tracks.forecaster import LiveTrackForecast, TrackForecaster
    from forehand.hrc.tracks.record import ShiftObserver

    cell = make_layout(seed)
    config = ShiftConfig(units=units)
    if risk is None:
        return seed, None, shift_metrics(run_shift(cell, seed, "reactive", config))
    observer = ShiftObserver(4.0)
    live = LiveTrackForecast(TrackForecaster(checkpoint, cell), observer)
    settings = ProbabilisticConfig(risk=risk)

    def factory(wc, worker, board, hands):
        return ProbabilisticPlanner(wc, predict=live, settings=settings)

    run = run_shift(cell, seed, "track", config, planner_factory=factory, observer=observer)
    return seed, risk, shift_metrics(run)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--seeds", default="50000-50019")
    parser.add_argument("--risks", default="0.3,0.5,0.7")
    parser.add_argument("--checkpoint", default="track")
    parser.add_argument("--units", type=int, default=8)
    parser.add_argument("--workers", type=int, default=2)
    args = parse_args(parser)
    from forehand.cli.bench import _seed_list
    from forehand.hrc.loop.collab import check_purpose, relative_difference
    from forehand.hrc.loop.shift import track_checkpoint

    seeds = _seed_list(args.seeds)
    check_purpose(seeds, "tune")
    risks = [float(r) for r in args.risks.split(",")]
    checkpoint = track_checkpoint(args.checkpoint)
    jobs = [(s, r, checkpoint, args.units) for s in seeds for r in (None, *risks)]
    started = time.perf_counter()
    with mp.get_context("spawn").Pool(args.workers) as pool:
        results = pool.map(_run, jobs)
    wall = time.perf_counter() - started
    by = {(s, r): m for s, r, m in results}
    base_tp = np.array([by[(s, None)].throughput for s in seeds])
    base_st = np.array([by[(s, None)].stops_per_minute for s in seeds])
    lines = [f"{len(seeds)} development shifts (seeds {args.seeds}), {args.units} units; wall "
             f"{wall / 60:.1f} min on {args.workers} processes.", "",
             "| risk | throughput vs reactive | stops / min vs reactive |", "|---|---|---|"]  # fmt: skip
    for r in risks:
        tp = np.array([by[(s, r)].throughput for s in seeds])
        st = np.array([by[(s, r)].stops_per_minute for s in seeds])
        a, b = relative_difference(tp, base_tp), relative_difference(st, base_st)
        lines.append(f"| {r:g} | {a[0]:+.1f} % [{a[1]:+.1f}, {a[2]:+.1f}] | "
                     f"{b[0]:+.1f} % [{b[1]:+.1f}, {b[2]:+.1f}] |")  # fmt: skip
    lines.append(f"\nreactive: {base_tp.mean():.2f} inspections per minute")
    print("\n".join(lines))
    write_report("track_planner_tuning", "Probabilistic planner: the risk level, tuned on dev",
                 "\n".join(lines))  # fmt: skip


if __name__ == "__main__":
    main()
