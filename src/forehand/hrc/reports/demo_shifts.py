"""The demo's shifts: one short held-out shift of a person with a routine, per planner.

Every planner works the same held-out shift (the same workcell of the layout family, person,
routine and units; :mod:`forehand.hrc.bench.collab`), in the cell's safety mode (pfl unless
told otherwise), and the demo writes what a reader looks at first: ``shift_gantt.png`` (the
person's steps, the robot's inspections and pauses, one band per planner),
``shift_comparison.md`` (the shift's metrics per planner) and ``safety_mode_gain.png``, the
throughput gain over reactive per safety mode with 95 % intervals, drawn from the benchmark's
results that ship with the package (``forehand/data/real_cells_summary.json``, written by
``benchmarks/real_cells.py``): one shift shows what happens, only the benchmark's hundreds of
paired shifts say what it is worth.
"""

from __future__ import annotations

import json
import math
import time
from concurrent.futures import Executor
from importlib import resources
from pathlib import Path

from forehand.hrc.bench.shift_metrics import ShiftMetrics, shift_metrics
from forehand.hrc.bench.suite import spawn_pool
from forehand.hrc.cell.layouts import describe_layout, make_layout
from forehand.hrc.reports.collab_plots import plot_gantt, plot_mode_gains
from forehand.hrc.scenario.shift import ShiftConfig, ShiftRun, run_shift
from forehand.hrc.scenario.splits import split_seeds

DEMO_PLANNERS = ("static", "reactive", "gate-first", "proactive:track", "proactive:knowable")
MODES_FILE = "real_cells_summary.json"


def shipped_modes() -> dict | None:
    """The real-cells benchmark's gains per safety mode that ship with the package (None when
    absent)."""
    path = Path(str(resources.files("forehand") / "data" / MODES_FILE))
    if not path.is_file():
        return None
    return json.loads(path.read_text())


def _one(job: tuple[int, str, ShiftConfig, str | None]) -> tuple[str, ShiftRun, float]:
    seed, planner, config, mode = job
    started = time.perf_counter()
    run = run_shift(make_layout(seed), seed, planner, config, safety_mode=mode)
    return planner, run, time.perf_counter() - started


class SubmittedShifts:
    """The demo's shifts, running on a process pool beside the demo's other jobs;
    :meth:`result` waits for them: (seed, runs per planner, seconds the workers spent)."""

    def __init__(self, executor: Executor, seed: int | None = None,
                 planners: tuple[str, ...] = DEMO_PLANNERS, units: int = 4,
                 safety_mode: str | None = None) -> None:  # fmt: skip
        self.seed = split_seeds("heldout", 1)[0] if seed is None else int(seed)
        self.planners = tuple(planners)
        config = ShiftConfig(units=units)
        self._futures = [executor.submit(_one, (self.seed, p, config, safety_mode))
                         for p in self.planners]  # fmt: skip

    def result(self) -> tuple[int, dict[str, ShiftRun], float]:
        done = [future.result() for future in self._futures]
        runs = {planner: run for planner, run, _ in done}
        return self.seed, {p: runs[p] for p in self.planners}, sum(s for *_, s in done)


def run_shifts(
    seed: int | None = None,
    planners: tuple[str, ...] = DEMO_PLANNERS,
    units: int = 4,
    workers: int = 1,
    safety_mode: str | None = None,
) -> tuple[int, dict[str, ShiftRun]]:
    """Every planner on held-out shift ``seed`` (default: the held-out split's first), in
    ``safety_mode`` (None: the drawn workcell's own, pfl)."""
    if workers > 1:
        with spawn_pool(min(workers, len(planners))) as pool:
            seed, runs, _ = SubmittedShifts(pool, seed, planners, units, safety_mode).result()
        return seed, runs
    seed = split_seeds("heldout", 1)[0] if seed is None else int(seed)
    config = ShiftConfig(units=units)
    runs = {planner: run for planner, run, _ in map(_one, [(seed, p, config, safety_mode)
                                                          for p in planners])}  # fmt: skip
    return seed, runs


def comparison(seed: int, metrics: dict[str, ShiftMetrics], mode: str = "pfl") -> str:
    lines = [
        f"Held-out shift {seed} ({describe_layout(seed)}, safety mode {mode}), "
        f"{next(iter(metrics.values())).inspections} inspections each",
        "",
        "| planner | time to finish (s) | inspections / min | robot paused | person waits "
        "for robot | stops / min | min separation (m) |",
        "| --- | ---: | ---: | ---: | ---: | ---: | ---: |",
    ]
    for name, m in metrics.items():
        finish = f"{m.time_to_finish:.1f}" if math.isfinite(m.time_to_finish) else "unfinished"
        lines.append(
            f"| {name} | {finish} | {m.throughput:.2f} | {m.robot_paused:.0%} | "
            f"{m.person_waiting:.0%} | {m.stops_per_minute:.1f} | {m.min_separation:.3f} |"
        )
    return "\n".join(lines)


def write_shift_report(out: Path, seed: int, runs: dict[str, ShiftRun]) -> dict:
    """``shift_gantt.png``, ``shift_comparison.md``, ``safety_mode_gain.png``; the metrics."""
    metrics = {name: shift_metrics(run) for name, run in runs.items()}
    longest = max(run.log.times[-1] for run in runs.values())
    plot_gantt(runs, out / "shift_gantt.png", seconds=longest)
    mode = str(getattr(next(iter(runs.values())).log, "safety_mode", "pfl"))
    text = comparison(seed, metrics, mode)
    modes = shipped_modes()
    if modes is not None:
        plot_mode_gains(modes, out / "safety_mode_gain.png")
        text += (
            f"\n\nThroughput gain over reactive per safety mode "
            f"(safety_mode_gain.png): {modes.get('source', 'the benchmark')}."
        )
    (out / "shift_comparison.md").write_text(f"# forehand demo: a shift\n\n{text}\n")
    return {"seed": seed, "metrics": {k: m.as_dict() for k, m in metrics.items()}, "text": text}
