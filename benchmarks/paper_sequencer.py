"""The paper's own sequencing experiments, re-run with forehand.

    python benchmarks/paper_sequencer.py

1. Dumas n20w20 (the instance class of the paper's Table 2), each init strategy, 10 seeds,
   the paper's defaults (30 starts, 8 levels): time, cost against the exact DP optimum, and
   time to reach the optimum.
2. The paper's 5-cycle, 4-region hand sequences, built with its mapping (320 px frame, four
   80 px regions at y 100..200, depot (160, 80) window [0, 20000], free regions [0, 5000],
   occupied [5000, 20000], pixel distances): random occupancy per key frame, 200 sequences,
   one DynamicVNS call per sequence.
"""

from __future__ import annotations

import statistics
import time

import numpy as np
from _results import SHARED_TSPTW, write_report

from forehand.sequencing import Cycle, DynamicInstance, read, solve
from forehand.sequencing.dynamic_vns import DynamicVNSParams, solve_dynamic
from forehand.sequencing.exact import solve_exact


def hand_sequence(rng: np.random.Generator) -> DynamicInstance:
    points = np.array([(160.0, 80.0)] + [(40.0 + 80.0 * k, 150.0) for k in range(4)])
    d = np.linalg.norm(points[:, None] - points[None], axis=-1)
    cycles = []
    for _ in range(5):
        busy = rng.random(4) < 0.4
        windows = [((0.0, 20000.0),)] + [
            ((5000.0, 20000.0),) if b else ((0.0, 5000.0),) for b in busy
        ]
        cycles.append(Cycle((0, 1, 2, 3, 4), tuple(windows)))
    return DynamicInstance(d, tuple(cycles), "paper-hands")


def main() -> None:
    lines = [
        "| instance | init | runs optimal | median time (s) | max time (s) | median time to optimum (s) |",
        "| --- | --- | --- | --- | --- | --- |",
    ]
    solve(read(SHARED_TSPTW / "Dumas" / "n20w20.001.txt"))  # warm the kernels
    for path in sorted((SHARED_TSPTW / "Dumas").glob("n20w20.*")):
        data = read(path)
        optimum = solve_exact(data).cost
        for init in ("random", "due", "ready"):
            results = [solve(data, seed=s, init=init) for s in range(10)]
            optimal = sum(r.cost == optimum and r.is_feasible() for r in results)
            times = [r.runtime for r in results]
            ttb = [r.time_to_cost(optimum) for r in results]
            ttb_ok = [t for t in ttb if t is not None]
            lines.append(
                f"| {path.name} | {init} | {optimal}/10 | {statistics.median(times):.4f} | "
                f"{max(times):.4f} | {statistics.median(ttb_ok) if ttb_ok else float('nan'):.5f} |"
            )
            print(lines[-1])
    lines += [
        "",
        "| paper hand sequences (5 cycles x 4 regions) | sequences | all 5 cycles optimal "
        "| median ms per sequence | max ms |",
        "| --- | --- | --- | --- | --- |",
    ]
    variants = {
        "DynamicVNS defaults (cycles <= 6 customers by exact DP)": DynamicVNSParams(),
        "DynamicVNS, GVNS only (exact_up_to=0)": DynamicVNSParams(exact_up_to=0),
    }
    for label, params in variants.items():
        rng = np.random.default_rng(0)
        seq_times, optimal = [], 0
        for _ in range(200):
            inst = hand_sequence(rng)
            t = time.perf_counter()
            result = solve_dynamic(inst, params=params)
            seq_times.append(time.perf_counter() - t)
            exact = [solve_exact(inst.cycle_problem(k)).cost for k in range(5)]
            optimal += all(abs(c - e) < 1e-9 for c, e in zip(result.costs, exact, strict=True))
        lines.append(
            f"| {label} | {len(seq_times)} | {optimal}/{len(seq_times)} | "
            f"{statistics.median(seq_times) * 1e3:.3f} | {max(seq_times) * 1e3:.3f} |"
        )
        print(lines[-1])
    write_report(
        "paper_sequencer", "The paper's sequencing experiments with forehand", "\n".join(lines)
    )


if __name__ == "__main__":
    main()
