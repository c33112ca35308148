"""The result tables of the README and the docs, generated from ``benchmarks/results/``.

A page holds a table between two markers::

    <!-- results:NAME -->
    ...generated, never edited by hand...
    <!-- /results:NAME -->

``python scripts/results_tables.py`` rewrites every such block from the results files;
``--check`` rewrites nothing and exits 1 naming each page and table that differs from its
file (tests/test_docs.py runs it), so a number on a page cannot drift from the measurement.
Numbers are read from the files the benchmark scripts write (JSON, CSV, their Markdown
tables), never typed here. Standard library only: it runs before anything is installed.
"""

from __future__ import annotations

import argparse
import csv
import json
import re
import statistics
import sys
from collections.abc import Callable
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
RESULTS = ROOT / "benchmarks" / "results"
PAGES = ("README.md", "docs")  # every Markdown file under docs/ too

MARKER = re.compile(
    r"<!-- results:(?P<name>[a-z0-9_]+) -->\n(?P<body>.*?)<!-- /results:(?P=name) -->",
    re.DOTALL,
)
OPENING = re.compile(r"<!-- results:([a-z0-9_]+) -->")

MODES = ("pfl", "ssm", "strict")
MODE_LABELS = {"pfl": "**pfl** (default)", "ssm": "ssm", "strict": "strict (old rules)"}
PROACTIVE = ("gate-first", "proactive:constant-velocity", "proactive:track", "proactive:perfect")
PLANNER_LABELS = {
    "gate-first": "gate-first",
    "proactive:constant-velocity": "proactive, constant velocity",
    "proactive:track": "**proactive, track forecaster**",
    "proactive:perfect": "proactive, perfect",
}
SET_NAMES = {
    "AFG": "AFG",
    "DaSilvaUrrutia": "da Silva-Urrutia",
    "Dumas": "Dumas",
    "GendreauDumasExtended": "Gendreau",
    "Langevin": "Langevin",
    "OhlmannThomas": "Ohlmann-Thomas",
    "SolomonPesant": "Solomon-Pesant",
    "SolomonPotvinBengio": "Solomon-Potvin-Bengio",
}
HEADLINE_LABELS = {
    "gate-first": "gate-first",
    "proactive:constant-velocity": "constant velocity",
    "proactive:track": "**track forecaster**",
    "proactive:perfect": "perfect forecast",
}
DEMO_TIME = "demo_time.json"


class ResultsError(ValueError):
    """A results file is missing or lacks what a table needs (the message names it)."""


# --- reading the results files -------------------------------------------------------------


def _load_json(name: str) -> dict:
    path = RESULTS / name
    try:
        return json.loads(path.read_text())
    except FileNotFoundError:
        raise ResultsError(f"benchmarks/results/{name}: missing") from None
    except json.JSONDecodeError as error:
        raise ResultsError(f"benchmarks/results/{name}: not JSON ({error})") from None


def _real_cells() -> dict[str, dict]:
    """``safety=MODE`` sections of real_cells.json by mode, each checked for every planner."""
    document = _load_json("real_cells.json")
    sections = {}
    for mode in MODES:
        key = f"safety={mode}"
        section = document.get("sections", {}).get(key)
        if section is None:
            raise ResultsError(f"benchmarks/results/real_cells.json: no section {key!r}")
        planners = section["summary"]["planners"]
        for planner in ("reactive", *PROACTIVE):
            if planner not in planners:
                raise ResultsError(
                    f"benchmarks/results/real_cells.json: {key} has no planner {planner!r}"
                )
        sections[mode] = section
    sections["provenance"] = document.get("provenance", {})
    return sections


def _episodes(section: dict, planner: str | None = None) -> list[dict]:
    return [e for e in section["episodes"] if planner is None or e["planner"] == planner]


def _pyvrp_rows(seconds: int) -> list[dict]:
    rows = []
    for name in (f"tsptw_vs_pyvrp_{seconds}s.csv", f"tsptw_vs_pyvrp_{seconds}s_rest.csv"):
        path = RESULTS / name
        if not path.exists():
            raise ResultsError(f"benchmarks/results/{name}: missing")
        with path.open(newline="") as handle:
            rows.extend(csv.DictReader(handle))
    return rows


def _markdown_table(name: str, first_header: str) -> list[dict[str, str]]:
    """Rows of the Markdown table in ``benchmarks/results/NAME`` whose first column is
    ``first_header``, as dicts keyed by the header."""
    path = RESULTS / name
    if not path.exists():
        raise ResultsError(f"benchmarks/results/{name}: missing")
    lines = path.read_text().splitlines()
    for i, line in enumerate(lines):
        cells = _cells(line)
        if cells and cells[0] == first_header:
            header, rows = cells, []
            for row in lines[i + 2 :]:
                if not row.startswith("|"):
                    break
                rows.append(dict(zip(header, _cells(row), strict=False)))
            return rows
    raise ResultsError(f"benchmarks/results/{name}: no table with a {first_header!r} column")


def _cells(line: str) -> list[str]:
    if not line.startswith("|"):
        return []
    return [cell.strip() for cell in line.strip().strip("|").split("|")]


# --- formatting ----------------------------------------------------------------------------


def _signed(value: float, digits: int = 1) -> str:
    text = f"{value:+.{digits}f}"
    return "-" + text[1:] if text.startswith("-") else text


def _interval(triple, digits: int = 1, unit: str = " %") -> str:
    mean, low, high = triple
    return f"{_signed(mean, digits)}{unit} [{_signed(low, digits)}, {_signed(high, digits)}]"


def _commit(provenance: dict) -> str:
    return str(provenance.get("commit", "?"))[:7]


def _table(header: list[str], align: list[str], rows: list[list[str]]) -> str:
    lines = ["| " + " | ".join(header) + " |", "| " + " | ".join(align) + " |"]
    lines += ["| " + " | ".join(row) + " |" for row in rows]
    return "\n".join(lines) + "\n"


# --- the tables ----------------------------------------------------------------------------


def collab_real_cells() -> str:
    """Throughput against reactive per safety mode and planner (real_cells.json)."""
    cells = _real_cells()
    rows = []
    for mode in MODES:
        planners = cells[mode]["summary"]["planners"]
        reactive = planners["reactive"]
        row = [
            MODE_LABELS[mode],
            f"{reactive['throughput']:.2f}, {reactive['time_to_finish']:.0f} s",
        ]
        row += [_interval(planners[p]["throughput_vs_reactive_pct"]) for p in PROACTIVE]
        rows.append(row)
    header = [
        "mode",
        "reactive: inspections / min, time to finish",
        *(PLANNER_LABELS[p] for p in PROACTIVE),
    ]
    provenance = cells["provenance"]
    shifts = cells["pfl"]["summary"]["episodes"]
    note = (
        f"\n*{shifts} held-out shifts per mode, throughput against reactive with paired bootstrap"
        f" 95 % intervals; `benchmarks/results/real_cells.json`, commit `{_commit(provenance)}`,"
        f" {provenance.get('machine', '?')}.*\n"
    )
    return _table(header, ["---", "---", "---:", "---:", "---:", "---:"], rows) + note


def real_cells_person() -> str:
    """The person's wait, the reactive robot's paused time by cause, violations, contacts."""
    cells = _real_cells()
    causes = [
        ("paused_functional_s", "functional rule"),
        ("paused_distance_s", "distance"),
        ("paused_lost_hand_s", "lost hands"),
        ("paused_contact_reset_s", "contact reset"),
        ("slowed_distance_s", "slowed for distance"),
        ("slowed_reduced_speed_s", "slowed in the Reduced zone"),
    ]
    rows = []
    for mode in MODES:
        section = cells[mode]
        planners = section["summary"]["planners"]
        waits = ", ".join(
            _signed(100 * planners[p]["person_waiting_vs_reactive"][0])
            for p in ("gate-first", "proactive:track", "proactive:perfect")
        )
        reactive = _episodes(section, "reactive")
        paused = []
        for key, label in causes:
            seconds = statistics.fmean(e[key] for e in reactive)
            if seconds >= 0.05:
                paused.append(f"{label} {seconds:.1f} s")
        every = _episodes(section)
        runs = len(every)
        if mode == "pfl":
            violations = "(keeps no separation)"
        else:
            within = sum(int(e["violations"]) for e in every)
            faster = sum(int(e["fast_hand_violations"]) for e in every)
            violations = f"{within} ({faster} more with a faster hand)"
        contacts = sum(int(e["contacts"]) for e in every)
        rows.append([
            mode,
            f"{100 * planners['reactive']['person_waiting']:.0f} %; {waits} pp",
            "; ".join(paused),
            violations,
            str(contacts),
        ])
    header = [
        "mode",
        "person waits for the robot: reactive; gate-first, track, perfect against it",
        "reactive's paused / slowed time per shift",
        f"separation violations within the assumed speed ({runs} runs)",
        "contacts",
    ]
    return _table(header, ["---", "---", "---", "---:", "---:"], rows)


OLD_CELL_LABELS = {
    "static": "static",
    "proactive:track": "**proactive, track forecaster** (the default then)",
    "proactive:constant-velocity": "proactive, constant velocity",
    "proactive:routine": "proactive, routine model",
    "proactive:knowable": "proactive, knowable",
    "proactive:perfect": "proactive, perfect",
    "hindsight": "hindsight (reference)",
}


def collab_old_cell() -> str:
    """The old cell's held-out benchmark (collab.json, before the real-cell redraw)."""
    document = _load_json("collab.json")
    section = document.get("sections", {}).get("deviation=0.1")
    if section is None:
        raise ResultsError("benchmarks/results/collab.json: no section 'deviation=0.1'")
    planners = section["summary"]["planners"]
    rows = []
    for planner, label in OLD_CELL_LABELS.items():
        if planner not in planners:
            raise ResultsError(f"benchmarks/results/collab.json: no planner {planner!r}")
        p = planners[planner]
        rows.append([
            label,
            _interval(p["throughput_vs_reactive_pct"]),
            _interval(p["stops_vs_reactive_pct"]),
            _interval(p["time_to_finish_vs_reactive"], unit=" s"),
            f"{_signed(100 * p['person_waiting_vs_reactive'][0])} pp",
        ])
    reactive = planners["reactive"]
    header = ["planner", "throughput vs reactive", "stops / min vs reactive",
              "time to finish vs reactive", "person waits for the robot"]  # fmt: skip
    provenance = document.get("provenance", {})
    note = (
        f"\n*Reactive: {reactive['throughput']:.2f} inspections per minute,"
        f" {reactive['time_to_finish']:.1f} s to finish, the robot paused"
        f" {100 * reactive['robot_paused']:.0f} % of the shift, the person waiting for the robot"
        f" {100 * reactive['person_waiting']:.0f} % of it, concurrent activity"
        f" {100 * reactive['concurrent']:.0f} %. {section['summary']['episodes']} held-out shifts;"
        f" `benchmarks/results/collab.json`, commit `{_commit(provenance)}`.*\n"
    )
    return _table(header, ["---", "---:", "---:", "---:", "---:"], rows) + note


def _pyvrp_sets(seconds: int) -> dict[str, dict]:
    """Per set: instances, hits and mean gap per solver, median time to the best-known cost,
    paired wins / ties / losses on the cost at the limit."""
    rows = _pyvrp_rows(seconds)
    runs: dict[tuple[str, str, str], dict] = {}
    for row in rows:
        runs[(row["set"], row["instance"] + "#" + row["seed"], row["solver"])] = row
    sets: dict[str, dict] = {}
    for (name, run, solver), row in sorted(runs.items()):
        entry = sets.setdefault(name, {"runs": set(), "solvers": {}})
        entry["runs"].add(run)
        stats = entry["solvers"].setdefault(solver, {"hits": 0, "gaps": [], "times": []})
        feasible = row["feasible"] == "1"
        stats["gaps"].append(float(row["gap_pct"]) if feasible else float("nan"))
        if row["time_to_best_known"] not in ("", "nan"):
            stats["hits"] += 1
            stats["times"].append(float(row["time_to_best_known"]))
    for name, entry in sets.items():
        wins = ties = losses = 0
        for run in entry["runs"]:
            ours, theirs = runs[(name, run, "forehand")], runs[(name, run, "pyvrp")]
            a, b = _limit_cost(ours), _limit_cost(theirs)
            if abs(a - b) <= 1e-6 * max(1.0, abs(b)):
                ties += 1
            elif a < b:
                wins += 1
            else:
                losses += 1
        entry["paired"] = (wins, ties, losses)
    return sets


def _limit_cost(row: dict) -> float:
    return float(row["cost"]) if row["feasible"] == "1" else float("inf")


def _pct(part: int, whole: int) -> str:
    return f"{100 * part / whole:.1f} %"


def _tsptw_vs_pyvrp(seconds: int) -> str:
    sets = _pyvrp_sets(seconds)
    rows = []
    totals = {"forehand": 0, "pyvrp": 0, "runs": 0, "paired": [0, 0, 0]}
    for name in sorted(sets):
        entry = sets[name]
        n = len(entry["runs"])
        ours, theirs = entry["solvers"]["forehand"], entry["solvers"]["pyvrp"]
        totals["runs"] += n
        totals["forehand"] += ours["hits"]
        totals["pyvrp"] += theirs["hits"]
        totals["paired"] = [t + p for t, p in zip(totals["paired"], entry["paired"], strict=True)]
        rows.append([
            SET_NAMES.get(name, name),
            str(n),
            f"{_pct(ours['hits'], n)} / {_pct(theirs['hits'], n)}",
            f"{statistics.fmean(ours['gaps']):.4f} / {statistics.fmean(theirs['gaps']):.4f}",
            f"{_median(ours['times'])} / {_median(theirs['times'])}",
            "{} / {} / {}".format(*entry["paired"]),
        ])
    rows.append([
        "**all**",
        str(totals["runs"]),
        f"{_pct(totals['forehand'], totals['runs'])} / {_pct(totals['pyvrp'], totals['runs'])}",
        "",
        "",
        "{} / {} / {}".format(*totals["paired"]),
    ])
    header = [
        "set",
        "instances",
        "best-known hits: forehand / PyVRP",
        "mean gap % (f / P)",
        "median s to the best-known (f / P)",
        "cost at the limit: wins / ties / losses",
    ]
    note = (
        f"\n*{seconds} s per solver and instance, seed 0, PyVRP 0.14; forehand stops at the"
        f" best-known cost, PyVRP runs its whole limit; `benchmarks/results/tsptw_vs_pyvrp_"
        f"{seconds}s.csv` and `_rest.csv`.*\n"
    )
    return _table(header, ["---", "---:", "---:", "---:", "---:", "---:"], rows) + note


def _median(values: list[float]) -> str:
    return f"{statistics.median(values):.3f}" if values else "-"


def tsptw_vs_pyvrp_10s() -> str:
    """forehand against PyVRP 0.14 per benchmark set, 10 s a run."""
    return _tsptw_vs_pyvrp(10)


def tsptw_vs_pyvrp_5s() -> str:
    """forehand against PyVRP 0.14 per benchmark set, 5 s a run."""
    return _tsptw_vs_pyvrp(5)


def track_forecaster() -> str:
    """The shipped track forecaster on held-out shifts (track_forecaster.md's tables)."""
    displacement = _markdown_table("track_forecaster.md", "forecast")
    occupancy = {row["occupancy"]: row for row in _markdown_table("track_forecaster.md", "occupancy")}
    rows = []
    for row in displacement:
        name = row["forecast"]
        occ = occupancy.get(name, {})
        rows.append([
            name,
            row["M.Disp (px)"],
            row["p2"],
            row["p"],
            row["c"],
            occ.get("Brier", ""),
            occ.get("busy-bin IoU", ""),
        ])
    if "base rate" in occupancy:
        rows.append(["base rate", "", "", "", "", occupancy["base rate"]["Brier"], ""])
    header = ["forecast", "M.Disp (px)", "p2", "p", "c (contact)", "occupancy Brier",
              "busy-bin IoU"]  # fmt: skip
    samples = _held_out_line("track_forecaster.md")
    note = f"\n*Held-out shifts of the real-cell family ({samples}); `benchmarks/results/track_forecaster.md`.*\n"
    return _table(header, ["---"] + ["---:"] * 6, rows) + note


def _held_out_line(name: str) -> str:
    text = (RESULTS / name).read_text()
    match = re.search(r"^(\d+) shifts, (\d+) samples$", text, re.MULTILINE)
    if match is None:
        raise ResultsError(f"benchmarks/results/{name}: no 'N shifts, M samples' line")
    return f"{match.group(1)} shifts, {match.group(2)} samples"


def _demo_time() -> dict | None:
    if not (RESULTS / DEMO_TIME).exists():
        return None
    document = _load_json(DEMO_TIME)
    for key in ("date", "commit", "machine", "median_first_s", "median_warm_s", "first_s", "warm_s"):
        if key not in document:
            raise ResultsError(f"benchmarks/results/{DEMO_TIME}: no {key!r}")
    return document


def _runs(values) -> str:
    return ", ".join(f"{float(v):.1f}" for v in values)


def _verdict(median: float, target) -> str:
    return "met" if median <= float(target) else "**missed**"


def _against(median: float, target) -> str:
    return "" if target is None else f"<= {float(target):g} s ({_verdict(median, target)})"


# (what, the runs' key, the median's key, the target's key in "targets")
DEMO_ROWS = (
    ("`forehand demo`, the first run after `./install.sh`", "first_s", "median_first_s", "first_s"),
    ("`forehand demo`, warm", "warm_s", "median_warm_s", "warm_s"),
    ("`forehand solve --time-limit 2`, the first after `./install.sh`", "first_solve_s",
     "median_first_solve_s", "first_solve_s"),
    ("`forehand warmup` on an empty cache", "warmup_s", "median_warmup_s", None),
)


def _clones(count: int) -> str:
    return "one fresh clone" if count == 1 else f"medians of {count} fresh clones"


def demo_time() -> str:
    """How long a newcomer waits: the demo first and warm, the first solve (demo_time.json)."""
    document = _demo_time()
    header = ["wall time", "median", "runs (s)", "target"]
    if document is None:
        rows = [["`forehand demo`", "*not measured yet*", "", ""]]
        note = f"\n*No `benchmarks/results/{DEMO_TIME}` yet: `python benchmarks/demo_time.py` writes it.*\n"
        return _table(header, ["---", "---:", "---", "---"], rows) + note
    targets = document.get("targets", {})
    rows = []
    for what, runs, median, target in DEMO_ROWS:
        if document.get(median) is None or not document.get(runs):
            continue
        value = float(document[median])
        rows.append([what, f"{value:.1f} s", _runs(document[runs]),
                     _against(value, targets.get(target) if target else None)])  # fmt: skip
    note = (
        f"\n*Fresh clones, each command its own process; `benchmarks/results/{DEMO_TIME}`,"
        f" commit `{str(document['commit'])[:7]}`, {document['machine']}, {document['date']}.*\n"
    )
    return _table(header, ["---", "---:", "---", "---"], rows) + note


ROOM_RUNS = (
    ("room", "room: clairvoyant - reactive", False),
    ("planning_value", "planning value: perfect - reactive", False),
    ("forecast_value", "forecast value: perfect - constant velocity", False),
    ("shipped_share", "**shipped share**: (track - reactive) / room", True),
    ("capture", "track's capture of the forecast value", True),
)


def _share(triple) -> str:
    mean, low, high = (float(v) for v in triple)
    if mean != mean:  # NaN: nothing to share (no room, or no forecast value)
        return "n/a"
    return f"{mean:.2f} [{low:.2f}, {high:.2f}]"


def room_per_mode() -> str:
    """Where anticipation pays per safety mode, held-out (room_per_mode.json, room_modes.py)."""
    document = _load_json("room_per_mode.json")
    modes = document.get("modes", {})
    missing = [m for m in MODES if m not in modes]
    if missing:
        raise ResultsError(f"benchmarks/results/room_per_mode.json: no mode {missing[0]!r}")
    rows = []
    for key, title, share in ROOM_RUNS:
        row = [title]
        for mode in MODES:
            triple = modes[mode].get(key)
            if triple is None:
                raise ResultsError(f"benchmarks/results/room_per_mode.json: modes.{mode}.{key}: "
                                   "missing")  # fmt: skip
            if key == "capture" and not float(modes[mode]["forecast_value"][1]) > 0:
                row.append("n/a (no forecast value)")
            else:
                row.append(_share(triple) if share else _interval(triple))
        rows.append(row)
    rows.append(["of the room, the better of reactive and perfect chosen afterwards"]
                + [_interval(modes[m]["better_base"]) for m in MODES])  # fmt: skip
    header = ["per mode (held-out)", *(MODE_LABELS[m] for m in MODES)]
    provenance = document.get("provenance", {})
    shifts = ", ".join(f"{modes[m]['shifts']}" for m in MODES)
    note = (
        f"\n*{shifts} held-out shifts (pfl, ssm, strict); throughput, % of reactive's, paired "
        "bootstrap 95 % intervals; targets: shipped share >= 0.7, capture >= 0.7 where the "
        "forecast value is above zero (its whole interval; else n/a); "
        f"`benchmarks/results/room_modes.md`, commit "
        f"`{_commit(provenance)}`, {provenance.get('machine', '?')}.*\n"
    )
    return _table(header, ["---", "---:", "---:", "---:"], rows) + note


def headline() -> str:
    """The README's one table: the results that say where forehand stands, losses included."""
    cells = _real_cells()
    rows = []
    for mode in MODES:
        planners = cells[mode]["summary"]["planners"]
        parts = [
            f"{HEADLINE_LABELS[p]} {_interval(planners[p]['throughput_vs_reactive_pct'])}"
            for p in ("proactive:track", "proactive:constant-velocity", "gate-first",
                      "proactive:perfect")  # fmt: skip
        ]
        label = {"pfl": "PFL (the default)", "ssm": "SSM at 2.0 m/s", "strict": "strict (old rules)"}
        shifts = cells[mode]["summary"]["episodes"]
        what = (
            f"Real cell, {label[mode]}, {shifts} held-out shifts: throughput vs reactive"
            f" ({planners['reactive']['throughput']:.2f} inspections/min)"
        )
        rows.append([what, "; ".join(parts), "`real_cells.json`"])
    ssm_runs = _episodes(cells["ssm"])
    violations = sum(int(e["violations"]) for e in ssm_runs)
    rows.append([
        "SSM: separation violations within 2.0 m/s (target: none)",
        f"{violations} in {len(ssm_runs)} runs", "`real_cells.json`",
    ])  # fmt: skip
    room = _load_json("room_per_mode.json")["modes"]
    rows.append([
        "Where anticipation pays, held-out (" + ", ".join(
            f"{room[m]['shifts']}" for m in MODES) + " shifts in pfl, ssm, strict): the room "
        "(clairvoyant - reactive) and the **shipped share** of it (target >= 0.7)",
        "; ".join(f"{m} room {_interval(room[m]['room'])}, share {_share(room[m]['shipped_share'])}"
                  for m in MODES),
        "`room_per_mode.json`",
    ])  # fmt: skip
    sets = _pyvrp_sets(10)
    runs = sum(len(e["runs"]) for e in sets.values())
    ours = sum(e["solvers"]["forehand"]["hits"] for e in sets.values())
    theirs = sum(e["solvers"]["pyvrp"]["hits"] for e in sets.values())
    paired = [sum(e["paired"][i] for e in sets.values()) for i in range(3)]
    weakest = min(sets, key=lambda s: sets[s]["solvers"]["forehand"]["hits"] / len(sets[s]["runs"]))
    weak = sets[weakest]
    rows.append([
        f"TSPTW vs PyVRP 0.14, {runs} benchmark instances, 10 s",
        f"best-known hits {_pct(ours, runs)} (PyVRP {_pct(theirs, runs)}); cost at the limit"
        f" {paired[0]} wins, {paired[1]} ties, {paired[2]} losses; weakest set"
        f" {SET_NAMES.get(weakest, weakest)}"
        f" {_pct(weak['solvers']['forehand']['hits'], len(weak['runs']))}",
        "`tsptw_vs_pyvrp_10s.csv`",
    ])
    forecasts = {row["forecast"]: row["M.Disp (px)"] for row in
                 _markdown_table("track_forecaster.md", "forecast")}  # fmt: skip
    rows.append([
        f"Track forecaster, M.Disp on held-out shifts ({_held_out_line('track_forecaster.md')})",
        f"{forecasts['track']} px; hand-written routine model {forecasts['routine']},"
        f" no motion {forecasts['no-motion']}, constant velocity {forecasts['constant-velocity']}",
        "`track_forecaster.md`",
    ])
    document = _demo_time()
    if document is None:
        demo = "*not measured yet* (no `demo_time.json`)"
    else:
        targets = document.get("targets", {})
        parts = []
        for label, median, target in (("first run", "median_first_s", "first_s"),
                                      ("warm", "median_warm_s", "warm_s"),
                                      ("first `forehand solve --time-limit 2`",
                                       "median_first_solve_s", "first_solve_s")):  # fmt: skip
            if document.get(median) is None:
                continue
            value = float(document[median])
            goal = targets.get(target)
            verdict = "" if goal is None else f" (target <= {float(goal):g} s: {_verdict(value, goal)})"
            parts.append(f"{label} {value:.1f} s{verdict}")
        demo = (
            "; ".join(parts)
            + f" ({_clones(len(document['first_s']))}; {document['machine']})"
        )
    rows.append(["`forehand demo`, wall time", demo, f"`{DEMO_TIME}`"])
    return _table(["what", "result", "file in `benchmarks/results/`"], ["---", "---", "---"], rows)


TABLES: dict[str, Callable[[], str]] = {
    "headline": headline,
    "collab_real_cells": collab_real_cells,
    "real_cells_person": real_cells_person,
    "collab_old_cell": collab_old_cell,
    "tsptw_vs_pyvrp_10s": tsptw_vs_pyvrp_10s,
    "tsptw_vs_pyvrp_5s": tsptw_vs_pyvrp_5s,
    "track_forecaster": track_forecaster,
    "demo_time": demo_time,
    "room_per_mode": room_per_mode,
}


# --- the pages -----------------------------------------------------------------------------


def pages(root: Path = ROOT) -> list[Path]:
    found = []
    for entry in PAGES:
        path = root / entry
        found += sorted(path.rglob("*.md")) if path.is_dir() else [path]
    return [p for p in found if p.exists()]


def render(text: str, where: str, cache: dict[str, str]) -> str:
    """The page with every marked table regenerated; unknown or unclosed markers are errors."""
    closed = {m.group("name") for m in MARKER.finditer(text)}
    for name in OPENING.findall(text):
        if name not in TABLES:
            raise ResultsError(f"{where}: unknown results table {name!r} (known: {', '.join(TABLES)})")
        if name not in closed:
            raise ResultsError(f"{where}: <!-- results:{name} --> has no <!-- /results:{name} -->")

    def generated(match: re.Match) -> str:
        name = match.group("name")
        if name not in cache:
            cache[name] = TABLES[name]()
        return f"<!-- results:{name} -->\n{cache[name]}<!-- /results:{name} -->"

    return MARKER.sub(generated, text)


def differences(root: Path = ROOT) -> list[str]:
    """'page: table NAME differs' for every marked table that is not what the files give."""
    cache: dict[str, str] = {}
    found = []
    for page in pages(root):
        text = page.read_text()
        where = str(page.relative_to(root))
        new = render(text, where, cache)
        if new != text:
            old_blocks = {m.group("name"): m.group("body") for m in MARKER.finditer(text)}
            for name, body in old_blocks.items():
                if body != cache[name]:
                    found.append(f"{where}: table {name!r} differs from benchmarks/results/")
    return found


def write(root: Path = ROOT) -> list[str]:
    cache: dict[str, str] = {}
    written = []
    for page in pages(root):
        text = page.read_text()
        new = render(text, str(page.relative_to(root)), cache)
        if new != text:
            page.write_text(new)
            written.append(str(page.relative_to(root)))
    return written


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--check", action="store_true",
                        help="change nothing; exit 1 naming each table that differs")  # fmt: skip
    args = parser.parse_args(argv)
    try:
        if args.check:
            found = differences()
            for line in found:
                print(line, file=sys.stderr)
            if found:
                print("run: python scripts/results_tables.py", file=sys.stderr)
            return 1 if found else 0
        for name in write():
            print(f"updated {name}")
        return 0
    except ResultsError as error:
        print(f"results_tables: {error}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
