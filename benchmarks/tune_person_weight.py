"""Tune the proactive planner's ``person_weight`` on dev shifts (never held-out ones).

    python benchmarks/tune_person_weight.py [--seeds 6] [--weights 0,0.5,1,2] [--forecast routine]

Every weight meets the same shifts (paired); prints per weight the mean time to finish, the
person's waiting share and the throughput (inspections per minute), and the paired difference
against weight 0 (the robot's own time, the planner before the cell's objective).
"""

from __future__ import annotations

import argparse
import statistics
import time

from forehand.hrc.bench.shift_metrics import shift_metrics
from forehand.hrc.cell.layouts import make_layout
from forehand.hrc.planning.oracle import OraclePlanner
from forehand.hrc.scenario.shift import ShiftConfig, run_shift
from forehand.hrc.scenario.shift_forecasts import make_forecast
from forehand.hrc.scenario.splits import check_purpose, split_seeds


def factory(weight: float, forecast: str, warmup: float):
    def build(wc, worker, board, hands):
        truth = make_forecast(forecast, wc, worker, board, hands, warmup)
        return OraclePlanner(wc, truth=truth, person_weight=weight)

    return build


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--seeds", type=int, default=6)
    parser.add_argument("--first", type=int, default=0)
    parser.add_argument("--weights", default="0,0.5,1,2")
    parser.add_argument("--forecast", default="routine")
    parser.add_argument("--units", type=int, default=8)
    args = parser.parse_args()
    seeds = split_seeds("dev", args.seeds, args.first)
    check_purpose(seeds, "tune")
    weights = [float(w) for w in args.weights.split(",")]
    config = ShiftConfig(units=args.units)
    rows = {w: [] for w in weights}
    for seed in seeds:
        cell = make_layout(seed)
        for w in weights:
            tic = time.perf_counter()
            run = run_shift(cell, seed, f"w{w:g}", config,
                            planner_factory=factory(w, args.forecast, config.warmup_seconds))  # fmt: skip
            m = shift_metrics(run)
            rows[w].append(m)
            print(f"seed {seed} w {w:g}: finished {m.finished} time {m.time_to_finish:.1f} s "
                  f"waiting {m.person_waiting:.3f} throughput {m.throughput:.3f} "
                  f"({time.perf_counter() - tic:.0f} s wall)", flush=True)  # fmt: skip
    base = rows[weights[0]]
    print(f"\n{len(seeds)} dev seeds {seeds[0]}..{seeds[-1]}, forecast {args.forecast}, "
          f"{args.units} units")
    print("weight  finish_s  waiting  throughput  d_finish_vs_first")
    for w in weights:
        ms = rows[w]
        fin = [m.time_to_finish for m in ms]
        diffs = [a.time_to_finish - b.time_to_finish for a, b in zip(ms, base)]
        print(f"{w:6g}  {statistics.mean(fin):8.2f}  {statistics.mean(m.person_waiting for m in ms):7.3f}"
              f"  {statistics.mean(m.throughput for m in ms):10.3f}  {statistics.mean(diffs):+.2f}")


if __name__ == "__main__":
    main()
