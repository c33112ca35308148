"""Real cells: planners per safety mode on held-out shifts of the redrawn cell family.

    python benchmarks/real_cells.py                              # pfl, ssm, strict; 100 shifts each
    python benchmarks/real_cells.py --modes pfl --episodes 100   # one mode
    python benchmarks/real_cells.py --resume                     # continue an interrupted run
    python benchmarks/real_cells.py --quick                      # 2 dev shifts, nothing written

Every planner meets the same held-out shifts (``forehand.hrc.bench.collab``: a workcell of the
family, within the person's reach, a person with a routine and an order through the
workpieces, 8 units of work, the simulated tracker) once per safety mode (the cell's
``[safety] mode``: pfl, ssm, strict). Per mode: the collaboration benchmark's table
(throughput, time to finish, stops per minute, the person's waiting) with paired bootstrap 95 %
intervals against reactive, contacts per hour (pfl's number to drive down) with intervals, the
separation violations against the mode's own assumed hand speed and those of hands faster than
that (ssm's target: none within the assumed speed), and the paused and slowed time split by
cause and by phase. Writes ``benchmarks/results/real_cells.md`` and ``real_cells.json`` (one row
per shift, planner and mode; ``--resume`` continues it), ``real_cells_modes.png`` and the
demo's copy of the gains per mode (``src/forehand/data/real_cells_summary.json``).
"""

from __future__ import annotations

import argparse
import json
import math
import time
from pathlib import Path

import numpy as np
from _results import RESULTS, parse_args, provenance, write_report

from forehand.hrc.bench.collab import (
    BASELINE,
    BenchSettings,
    format_summary,
    run_to_file,
    section_results,
    values,
)
from forehand.hrc.runtime.metrics import paired_difference
from forehand.hrc.scenario.shift import ShiftConfig
from forehand.hrc.scenario.splits import split_seeds

SHIPPED = Path(__file__).resolve().parents[1] / "src" / "forehand" / "data" / "real_cells_summary.json"
PLANNERS = (
    "reactive",
    "gate-first",
    "proactive:constant-velocity",
    "proactive:track",
    "proactive:perfect",
)
MODES = ("pfl", "ssm", "strict")
CAUSES = (
    ("paused_functional_s", "paused: functional rule"),
    ("paused_distance_s", "paused: distance"),
    ("paused_lost_hand_s", "paused: lost hand"),
    ("paused_contact_reset_s", "paused: contact reset"),
    ("slowed_distance_s", "slowed: distance"),
    ("slowed_reduced_speed_s", "slowed: reduced zone"),
    ("paused_moving_s", "paused while moving"),
    ("paused_dwelling_s", "paused while dwelling"),
)


def mean_interval(v: np.ndarray, resamples: int = 10_000, seed: int = 0) -> tuple[float, ...]:
    """The mean of ``v`` over shifts and its bootstrap 95 % interval."""
    v = v[np.isfinite(v)]
    if not len(v):
        return math.nan, math.nan, math.nan
    rng = np.random.default_rng(seed)
    means = v[rng.integers(0, len(v), size=(resamples, len(v)))].mean(axis=1)
    low, high = np.percentile(means, [2.5, 97.5])
    return float(v.mean()), float(low), float(high)


def _fmt(triple, digits: int = 1, sign: bool = False) -> str:
    mean, low, high = triple
    if not math.isfinite(mean):
        return "n/a"
    f = f"{{:{'+' if sign else ''}.{digits}f}}"
    return f"{f.format(mean)} [{f.format(low)}, {f.format(high)}]"


def mode_tables(results, mode: str) -> str:
    """Contacts, violations and where the time went, per planner of one mode's shifts."""
    planners = list(results[0].metrics)
    lines = [
        "| planner | contacts / h | violations (within assumed speed) | shifts with one | "
        "faster-hand violations | median wall per shift (s) |",
        "| --- | ---: | ---: | ---: | ---: | ---: |",
    ]
    for planner in planners:
        contacts = mean_interval(values(results, planner, "contacts_per_hour"))
        violations = values(results, planner, "violations")
        fast = values(results, planner, "fast_hand_violations")
        lines.append(
            f"| {planner} | {_fmt(contacts)} | {np.nansum(violations):.0f} | "
            f"{int(np.sum(violations > 0))} | {np.nansum(fast):.0f} | "
            f"{np.nanmedian(values(results, planner, 'wall_seconds')):.1f} |"
        )
    lines += [
        "",
        "Paused and slowed time per shift (s), by cause and by phase; against reactive the "
        "paired difference with its 95 % interval:",
        "",
        "| planner | " + " | ".join(label for _, label in CAUSES) + " |",
        "| --- |" + " ---: |" * len(CAUSES),
    ]
    for planner in planners:
        cells = []
        for key, _ in CAUSES:
            v = values(results, planner, key)
            cell = f"{np.nanmean(v):.1f}"
            if planner != BASELINE:
                d = paired_difference(v, values(results, BASELINE, key))
                cell += f" ({d.mean:+.1f} [{d.low:+.1f}, {d.high:+.1f}])"
            cells.append(cell)
        lines.append(f"| {planner} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--episodes", type=int, default=100, help="held-out shifts per mode")
    parser.add_argument("--modes", default=",".join(MODES))
    parser.add_argument("--planners", default=",".join(PLANNERS))
    parser.add_argument("--units", type=int, default=8)
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--resume", action="store_true")
    parser.add_argument("--quick", action="store_true", help="2 dev shifts, no file written")
    args = parse_args(parser)
    modes = [m for m in args.modes.split(",") if m]
    planners = tuple(p for p in args.planners.split(",") if p)
    shift = ShiftConfig(units=args.units)
    split, episodes = ("dev", 2) if args.quick else ("heldout", args.episodes)
    sections = {
        f"safety={mode}": BenchSettings(seeds=split_seeds(split, episodes), planners=planners,
                                        shift=shift, references=(), safety_mode=mode)
        for mode in modes
    }  # fmt: skip
    if args.quick:
        import tempfile

        path = Path(tempfile.mkdtemp(prefix="forehand-real-cells-")) / "real_cells.json"
    else:
        path = RESULTS / "real_cells.json"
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
        f"{shift.max_seconds:.0f} s; the redrawn family (tables 1.2-2.0 m, 4-6 workpieces "
        "within the person's reach, 0.5-1.1 m from the robot's base; adjacent, spread and "
        "assigned orders); the simulated tracker (50 ms latency, 1 cm noise, dropouts, "
        f"occlusion by the arm); wall {wall / 60:.1f} min on {args.workers} processes (a resumed "
        "run counts only its own part).",
        "",
        "Throughput is inspections per minute; stops per minute and throughput are relative "
        "differences of the means (%), time to finish in seconds, person waiting in percentage "
        "points of the shift; every interval is a paired bootstrap 95 % interval over shifts. "
        "Violations: the true separation below the protective distance of the mode's own "
        "assumptions while the arm moves (safety.audit); pfl keeps no separation (contact is "
        "allowed within its force limits): its number is contacts per hour.",
    ]
    for name, section in document["sections"].items():
        results = section_results(section)
        parts += ["", f"## {name} ({len(results)} shifts)", "", format_summary(results), "",
                  mode_tables(results, name)]  # fmt: skip
    if not args.quick:
        from forehand.hrc.reports.collab_plots import modes_summary, plot_mode_gains

        path.write_text(json.dumps(document, indent=1, allow_nan=True))
        plot_mode_gains(document, RESULTS / "real_cells_modes.png")
        episodes = {name: len(s["seeds"]) for name, s in document["sections"].items()}
        source = (f"benchmarks/results/real_cells.md, commit {meta.get('commit', '?')}, "
                  f"held-out shifts per mode: {episodes}")  # fmt: skip
        SHIPPED.write_text(json.dumps(modes_summary(document, source), indent=1))
        write_report("real_cells", "Real cells: planners per safety mode", "\n".join(parts),
                     meta=meta)
    else:
        print("\n".join(parts))


if __name__ == "__main__":
    main()
