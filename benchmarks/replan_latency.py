"""Workcell-sized replans: one full DynamicVNS replan (5 cycles) for 5-30 workpieces.

    python benchmarks/replan_latency.py [--instances 40]

Workcells are made reproducibly: workpieces uniform on a 1.2 m x 0.8 m table, robot travel
time = distance / 0.5 m/s + 2 s inspection; in each of the 5 cycles every workpiece is, with
probability 0.3, occupied by a forecast hand for an interval, so its windows are "before the
hand comes, or after it leaves"; one more workpiece is done (leaves) each cycle. A replan
warm-starts from the previous replan's first-cycle plan, as the collaboration loop does. The
first replan of each workcell compiles nothing (kernels are warmed up beforehand) and is not
timed.
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np
from _results import parse_args, write_report

from forehand.sequencing import Cycle, DynamicInstance
from forehand.sequencing.dynamic_vns import DynamicVNSParams, solve_dynamic

HORIZON = 600.0
REFERENCE = DynamicVNSParams(warm_start=False)


def workcell(n: int, rng: np.random.Generator, shift: float = 0.0) -> DynamicInstance:
    xy = rng.uniform([0, 0], [1.2, 0.8], size=(n + 1, 2))
    xy[0] = (0.6, -0.2)  # the robot's home pose in front of the table
    d = np.linalg.norm(xy[:, None] - xy[None], axis=-1) / 0.5 + 2.0
    d[0] -= 2.0  # no inspection at home
    np.fill_diagonal(d, 0.0)
    visited: list[int] = []
    cycles = []
    order = rng.permutation(np.arange(1, n + 1))
    for k in range(5):
        nodes = [0] + [v for v in range(1, n + 1) if v not in visited]
        windows = [((0.0, HORIZON),)]
        for _ in nodes[1:]:
            if rng.random() < 0.3:
                start = rng.uniform(0, 8) + shift
                windows.append(((0.0, start), (start + rng.uniform(2, 6), HORIZON)))
            else:
                windows.append(((0.0, HORIZON),))
        cycles.append(Cycle(tuple(nodes), tuple(windows)))
        if k < len(order) - 1:  # keep at least one workpiece
            visited.append(int(order[k]))
    return DynamicInstance(d, tuple(cycles), f"workcell-n{n}")


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--instances", type=int, default=40, help="workcells per size")
    args = parse_args(parser)
    params = DynamicVNSParams()  # real-time warm settings: 1 start, short shaking
    rng = np.random.default_rng(0)
    solve_dynamic(workcell(10, rng), params=params)  # compile / load the kernels
    rows = []
    for n in (5, 10, 15, 20, 25, 30):
        warm_times, cold_times, matched, cycles = [], [], 0, 0
        for i in range(args.instances):
            rng = np.random.default_rng(1000 * n + i)
            first = solve_dynamic(workcell(n, rng), params=params, seed=i)
            again = workcell(n, np.random.default_rng(1000 * n + i), shift=0.5)  # next replan
            t = time.perf_counter()
            replan = solve_dynamic(again, params=params, seed=i, initial_tour=first.tours[0])
            warm_times.append(time.perf_counter() - t)
            reference = solve_dynamic(again, params=REFERENCE, seed=i)
            matched += sum(
                c <= ref + 1e-9 for c, ref in zip(replan.costs, reference.costs, strict=True)
            )
            cycles += again.num_cycles
            t = time.perf_counter()
            solve_dynamic(again, params=params, seed=i)
            cold_times.append(time.perf_counter() - t)
        rows.append(
            (
                n,
                statistics.median(warm_times),
                max(warm_times),
                statistics.median(cold_times),
                100 * matched / cycles,
            )
        )
        print(
            f"n={n:2d}  warm replan median {rows[-1][1] * 1e3:7.2f} ms  "
            f"max {rows[-1][2] * 1e3:7.2f} ms  cold first cycle {rows[-1][3] * 1e3:7.2f} ms  "
            f"cycles at reference cost {rows[-1][4]:5.1f} %"
        )
    table = [
        "| workpieces | replan median (ms) | replan max (ms) | cold-start replan median (ms) "
        "| cycles at reference cost (%) |",
        "| --- | --- | --- | --- | --- |",
    ]
    table += [
        f"| {n} | {m * 1e3:.2f} | {x * 1e3:.2f} | {c * 1e3:.2f} | {q:.1f} |"
        for n, m, x, c, q in rows
    ]
    all_median = statistics.median(r[1] for r in rows)
    body = "\n".join(table) + (
        f"\n\nOne replan = all 5 cycles, warm-started (the collaboration loop's case); "
        f"median over sizes of the per-size medians: {all_median * 1e3:.2f} ms. "
        f"Cold start = the first cycle solved from scratch with 30 starts. Reference cost = "
        f"GVNS from scratch with 30 starts in every cycle."
    )
    write_report("replan_latency", "Workcell replan latency (DynamicVNS, 5 cycles)", body)


if __name__ == "__main__":
    main()
