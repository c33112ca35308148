"""What the cell's objective costs a replan: the proactive planner with it off and on.

    python benchmarks/objective_speed.py [--seeds 3] [--units 8] [--forecast routine]

The same dev shifts run with the planner as before the cell's objective (``person_weight = 0``,
no tail cost) and with the defaults (weighted gate and pending inspections in the sequencer,
the earliest-finish re-pick and the rollouts; the tail's expected waits), alternated shift by
shift in one process; prints the median replan (``EpisodeLog.solve_seconds``), the median
shift wall time per simulated second and their ratios (on / off).
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np

from forehand.hrc.cell.layouts import make_layout
from forehand.hrc.planning.oracle import OraclePlanner
from forehand.hrc.scenario.shift import ShiftConfig, run_shift
from forehand.hrc.scenario.shift_forecasts import make_forecast
from forehand.hrc.scenario.splits import split_seeds

SETTINGS = {"off": dict(person_weight=0.0, tail_cost=False), "on": {}}


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--seeds", type=int, default=3)
    parser.add_argument("--units", type=int, default=8)
    parser.add_argument("--forecast", default="routine")
    args = parser.parse_args()
    config = ShiftConfig(units=args.units)
    replans = {k: [] for k in SETTINGS}
    per_second = {k: [] for k in SETTINGS}
    for seed in (split_seeds("dev", 1, 500)[0], *split_seeds("dev", args.seeds)):
        warm = seed >= 500  # the first shift loads the kernels: not timed
        cell = make_layout(seed)
        for name, overrides in SETTINGS.items():

            def build(wc, worker, board, hands, overrides=overrides):
                truth = make_forecast(args.forecast, wc, worker, board, hands,
                                      config.warmup_seconds)  # fmt: skip
                return OraclePlanner(wc, truth=truth, **overrides)

            tic = time.perf_counter()
            run = run_shift(cell, seed, name, config, planner_factory=build)
            wall = time.perf_counter() - tic
            if warm:
                continue
            replans[name] += run.log.solve_seconds
            per_second[name].append(wall / float(run.log.times[-1]))
    print(f"{args.seeds} dev shifts, {args.units} units, forecast {args.forecast}")
    print("setting  replan_median_ms  replan_p90_ms  shift_wall_per_sim_s")
    for name in SETTINGS:
        r = np.array(replans[name]) * 1e3
        print(f"{name:7s}  {np.median(r):16.2f}  {np.percentile(r, 90):13.2f}  "
              f"{statistics.median(per_second[name]):.4f}")
    on, off = np.median(replans["on"]), np.median(replans["off"])
    print(f"ratio on/off: replan {on / off:.2f}, shift "
          f"{statistics.median(per_second['on']) / statistics.median(per_second['off']):.2f}")


if __name__ == "__main__":
    main()
