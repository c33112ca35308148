"""Where anticipation pays, per safety mode, on held-out shifts: the four numbers and the targets.

    python benchmarks/room_modes.py                         # 3 modes x 8 held-out shifts
    python benchmarks/room_modes.py --first 8 --episodes 8  # 8 more shifts (seeds 8..15 of
                                                            # the split), a file of their own
    python benchmarks/room_modes.py --report-only           # the report from the files there
    python benchmarks/room_modes.py --quick                 # 1 short dev shift, nothing kept

Per safety mode (pfl, ssm, strict) the same held-out shifts of the cell family (8 units, the
person's order drawn per person), paired across reactive, proactive on constant velocity, on
the shipped track forecaster and on the person's intended future (perfect), the clairvoyant
reference (the room) and the ghost (no safety). What ``forehand bench collab --sweep
safety=pfl,ssm,strict --split heldout --planners ... --references clairvoyant,ghost`` runs;
each block of seeds is its own results file ``room_modes[_FIRST].json`` (``--resume``
continues one), the report ``room_modes.md`` pools every file there.

Reported per mode, with paired bootstrap 95 % intervals over the shifts:

- the four numbers (:mod:`forehand.hrc.bench.room`) and the issue's targets: shipped share
  >= 0.7; where the forecast value is above zero, the shipped forecaster's *capture* of it,
  (track - constant velocity) / (perfect - constant velocity), >= 0.7;
- where the room comes from: the better of the clairvoyant's two base policies (reactive and
  proactive:perfect) chosen per shift after the fact, and the search beyond it (the
  clairvoyant's switches at its choices), so that a room made of "the best of two runs" shows
  as such;
- clairvoyant >= its base policies on every shift (by construction), >= each planner.
"""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path

import numpy as np
from _results import RESULTS, parse_args, provenance, write_report
from _sweeps import run_recorded

from forehand.atomic import write_atomic
from forehand.hrc.bench.collab import (
    BenchSettings,
    load_document,
    section_results,
    values,
)
from forehand.hrc.bench.executors import make_executor
from forehand.hrc.bench.room import (
    CLAIRVOYANT,
    CV,
    PERFECT,
    REACTIVE,
    SHIPPED,
    format_room,
    paired_bootstrap,
    room_numbers,
)
from forehand.hrc.bench.sweep import check_cells, parse_axis, sweep_sections
from forehand.hrc.scenario.shift import ShiftConfig
from forehand.hrc.scenario.splits import split_seeds

MODES = ("pfl", "ssm", "strict")
PLANNERS = (REACTIVE, CV, SHIPPED, PERFECT)
REFERENCES = ("clairvoyant", "ghost")
GHOST = "ghost"
SUMMARY = RESULTS / "room_per_mode.json"  # the report's numbers, for scripts/results_tables.py
TARGET_SHARE = 0.7
TARGET_CAPTURE = 0.7


def _file(first: int) -> Path:
    return RESULTS / ("room_modes.json" if first == 0 else f"room_modes_{first}.json")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--episodes", type=int, default=8, help="held-out shifts a mode")
    parser.add_argument("--first", type=int, default=0, help="the split's first seed index")
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--resume", action="store_true")
    parser.add_argument("--report-only", action="store_true",
                        help="no run: the report from the results files there")
    parser.add_argument("--quick", action="store_true", help="1 short dev shift, nothing kept")
    args = parse_args(parser)
    meta = None if args.quick else provenance()

    if not args.report_only:
        axes = [parse_axis("safety=" + ",".join(MODES))]
        seeds = (split_seeds("dev", 1) if args.quick
                 else split_seeds("heldout", args.episodes, first=args.first))  # fmt: skip
        shift = ShiftConfig(units=1, max_seconds=60.0) if args.quick else ShiftConfig(units=8)
        base = BenchSettings(seeds=seeds, planners=PLANNERS, shift=shift,
                             references=REFERENCES)  # fmt: skip
        sections = sweep_sections(base, axes)
        check_cells(sections)
        path = RESULTS.parent / ".room_modes_quick.json" if args.quick else _file(args.first)
        executor = make_executor("local", workers=args.workers)
        document = run_recorded(sections, path, axes, executor=executor, resume=args.resume,
                                meta=meta, width=14)  # fmt: skip
        if args.quick:
            path.unlink()
            for name, section in document["sections"].items():
                print(_mode_body(name, mode_numbers(section_results(section))))
            return
    write_report("room_modes", "Where anticipation pays, per safety mode (held-out shifts)",
                 _body(meta), meta=meta)  # fmt: skip


def pooled_results() -> tuple[dict[str, list], list[dict], list[str]]:
    """Every results file's shifts per mode (a seed once), the files' runs, the files."""
    files = sorted(RESULTS.glob("room_modes*.json"))  # room_modes.json, room_modes_8.json ...
    per_mode: dict[str, dict[int, object]] = {m: {} for m in MODES}
    runs, names = [], []
    for path in files:
        document = load_document(path)
        names.append(path.name)
        runs += document.get("runs", [])
        cells = document.get("sweep", {}).get("cells", {})
        for name, section in document["sections"].items():
            mode = cells.get(name, {}).get("safety", name.partition("=")[2])
            for result in section_results(section):
                per_mode.setdefault(mode, {})[result.seed] = result
    pooled = {m: [r[s] for s in sorted(r)] for m, r in per_mode.items() if r}
    return pooled, runs, names


def throughput(results: list) -> dict[str, np.ndarray]:
    runs = list(results[0].metrics)
    return {p: values(results, p, "throughput") for p in runs}


def _capture(means: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    value = means[PERFECT] - means[CV]
    with np.errstate(divide="ignore", invalid="ignore"):
        return {"capture": np.where(value > 0, (means[SHIPPED] - means[CV]) / value, np.nan)}


def _decomposition(means: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    scale = 100.0 / means[REACTIVE]
    return {"better_base": (means["best_base"] - means[REACTIVE]) * scale,
            "search": (means[CLAIRVOYANT] - means["best_base"]) * scale,
            "ghost": (means[GHOST] - means[REACTIVE]) * scale}  # fmt: skip


def _verdict(triple, target: float) -> str:
    """met: the whole interval at or above the target; missed: the whole interval below it;
    else the shifts do not tell."""
    value, low, high = triple
    if not math.isfinite(value):
        return "not measurable (no room)"
    if low >= target:
        return "met"
    if high < target:
        return "missed"
    return f"undecided (the interval spans {target:g})"


def _fmt(triple, share: bool = False) -> str:
    value, low, high = triple
    if not math.isfinite(value):
        return "n/a"
    if share:
        return f"{value:.2f} [{low:.2f}, {high:.2f}]" if math.isfinite(low) else f"{value:.2f}"
    return f"{value:+.1f} [{low:+.1f}, {high:+.1f}]"


def mode_numbers(results: list) -> dict:
    """One mode's numbers (JSON-able): mean throughput per run, the four numbers, the capture,
    where the room comes from, how often the clairvoyant is at least each run, its seconds."""
    t = throughput(results)
    numbers = room_numbers(t)
    capture = paired_bootstrap({k: t[k] for k in (SHIPPED, CV, PERFECT)}, _capture)["capture"]
    best_base = np.maximum(t[REACTIVE], t[PERFECT])
    parts = paired_bootstrap({REACTIVE: t[REACTIVE], "best_base": best_base,
                              CLAIRVOYANT: t[CLAIRVOYANT], GHOST: t[GHOST]}, _decomposition)
    seconds = [r.metrics[CLAIRVOYANT].wall_seconds for r in results]
    return {
        "shifts": len(results),
        "throughput": {run: float(np.nanmean(v)) for run, v in t.items()},
        **{k: numbers[k] for k in ("room", "planning_value", "forecast_value", "shipped_share")},
        "small_room": numbers["small_room"],
        "capture": capture,
        **parts,
        "clairvoyant_at_least": {run: float(np.mean(t[CLAIRVOYANT] >= v)) for run, v in t.items()
                                 if run not in (CLAIRVOYANT, GHOST)},
        "clairvoyant_seconds": [float(np.nanmean(seconds)), float(np.nanmax(seconds))],
    }


def _mode_body(mode: str, m: dict) -> str:
    t = m["throughput"]
    lines = [f"## safety={mode} ({m['shifts']} held-out shifts)", ""]
    lines.append("| run | inspections / min | vs reactive (%) |")
    lines.append("| --- | ---: | ---: |")
    for run in (*PLANNERS, CLAIRVOYANT, GHOST):
        if run in t:
            lines.append(f"| {run} | {t[run]:.2f} | {100 * (t[run] / t[REACTIVE] - 1):+.1f} |")
    lines += ["", format_room(m), ""]
    lines.append("| where the room comes from (% of reactive) | value | 95 % interval |")
    lines.append("| --- | ---: | --- |")
    for key, title in (("better_base", "the better base policy per shift, chosen after the "
                        "fact: max(reactive, proactive:perfect) - reactive"),
                       ("search", "the search beyond it: clairvoyant - that maximum"),
                       ("ghost", "for scale, no safety at all: ghost - reactive")):  # fmt: skip
        v, lo, hi = m[key]
        lines.append(f"| {title} | {v:+.1f} | [{lo:+.1f}, {hi:+.1f}] |")
    at_least = m["clairvoyant_at_least"]
    lines += ["", f"Clairvoyant >= its base policies (reactive, proactive:perfect) on "
              f"{100 * min(at_least[REACTIVE], at_least[PERFECT]):.0f} % of shifts (by "
              "construction: 100 %); >= "
              + ", ".join(f"{p} {100 * v:.0f} %" for p, v in at_least.items())
              + " of shifts (target >= 95 %)."]  # fmt: skip
    verdicts = []
    share, forecast, capture = m["shipped_share"], m["forecast_value"], m["capture"]
    verdicts.append(f"shipped share {_fmt(share, True)}: target >= {TARGET_SHARE} "
                    f"**{_verdict(share, TARGET_SHARE)}**")  # fmt: skip
    if forecast[1] > 0:  # above zero: its whole interval
        verdicts.append(
            f"forecast value {_fmt(forecast)} % is above zero; the shipped forecaster captures "
            f"{_fmt(capture, True)} of it ((track - constant velocity) / (perfect - constant "
            f"velocity)): target >= {TARGET_CAPTURE} **{_verdict(capture, TARGET_CAPTURE)}**")
    else:
        verdicts.append(f"forecast value {_fmt(forecast)} %: not above zero (its interval "
                        "reaches zero or below), so the capture target does not apply and a "
                        "better forecast is worth nothing measurable to this planner here")
    if m["small_room"]:
        verdicts.append("the room is small: little for any planner to gain")
    lines += ["", "Targets: " + "; ".join(verdicts) + "."]
    mean, most = m["clairvoyant_seconds"]
    lines.append(f"\nClairvoyant seconds per shift (one process): mean {mean:.0f}, max {most:.0f}.")
    return "\n".join(lines)


def _body(meta: dict | None) -> str:
    pooled, runs, names = pooled_results()
    if not pooled:
        raise SystemExit(f"no results: run the script first ({RESULTS}/room_modes*.json)")
    where = "; ".join(f"{r['shifts']} shifts in {r['wall_s'] / 60:.1f} min (started "
                      f"{r['started']}, commit {r['commit']})" for r in runs)  # fmt: skip
    head = (f"Files: {', '.join(names)}. Held-out shifts of the cell family (8 units, ends "
            "unfinished after 300 s, the person's order drawn per person), the same shifts in "
            "every mode and, within a mode, for every planner and reference (paired). Runs: "
            f"{where or 'n/a'}; 2 processes on 2 cores shared with other work (times are upper "
            "bounds). Room = clairvoyant - reactive; planning value = proactive:perfect - "
            "reactive; forecast value = proactive:perfect - proactive:constant-velocity; "
            "shipped share = (proactive:track - reactive) / room; paired bootstrap 95 % "
            "intervals over shifts.")
    numbers = {m: mode_numbers(pooled[m]) for m in MODES if m in pooled}
    summary = {"provenance": meta or {}, "files": names, "runs": runs, "modes": numbers}
    write_atomic(SUMMARY, json.dumps(summary, indent=1, allow_nan=True))
    return head + "\n\n" + "\n\n".join(_mode_body(m, n) for m, n in numbers.items())


if __name__ == "__main__":
    main()
