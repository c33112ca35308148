"""Pictures of the collaboration benchmark: the gain over reactive against the deviation rate
and per safety mode, and a shift's Gantt chart (the person's steps, the robot's visits and pauses)."""

from __future__ import annotations

import math
import re
from pathlib import Path

import numpy as np

from forehand.hrc.bench.collab import BASELINE, section_results, summary
from forehand.hrc.bench.sweep import cell_numbers, map_numbers, map_planner
from forehand.hrc.scenario.splits import split_of


def sweep_points(document: dict) -> dict[str, list[tuple[float, float, float, float]]]:
    """Per planner: (deviation, mean, low, high) of its throughput gain over reactive (%); a
    document holding ``points`` (the summary the package ships) gives them as they are."""
    if "points" in document:
        return {k: sorted(tuple(v) for v in rows) for k, rows in document["points"].items()}
    points: dict[str, list] = {}
    for name, section in document["sections"].items():
        match = re.fullmatch(r"deviation=([0-9.eE+-]+)", name)
        if match is None:
            continue
        rate = float(match.group(1))
        rows = summary(section_results(section))["planners"]
        for planner, row in rows.items():
            if planner == BASELINE:
                continue
            points.setdefault(planner, []).append((rate, *row["throughput_vs_reactive_pct"]))
    return {k: sorted(v) for k, v in points.items()}


def sweep_summary(document: dict, source: str) -> dict:
    """The small file the package ships for the demo's picture: ``source`` and the points."""
    return {"source": source, "points": sweep_points(document)}


def plot_deviation_sweep(document: dict, path: str | Path) -> Path:
    """Throughput gain over reactive (%, bootstrap 95 % intervals) against the person's
    deviation rate, one line per planner; a dashed line at zero."""
    plt = _pyplot()
    points = sweep_points(document)
    fig, ax = plt.subplots(figsize=(6.4, 4.0), dpi=120)
    for k, (planner, rows) in enumerate(sorted(points.items())):
        rows = [r for r in rows if math.isfinite(r[1])]
        if not rows:
            continue
        x = np.array([r[0] for r in rows]) + 0.004 * (k - len(points) / 2)  # side by side
        mean = np.array([r[1] for r in rows])
        err = np.array([[r[1] - r[2] for r in rows], [r[3] - r[1] for r in rows]])
        ax.errorbar(x, mean, yerr=err, marker="o", capsize=3, label=planner)
    ax.axhline(0.0, color="k", linestyle="--", linewidth=0.8)
    ax.set_xlabel("person's deviation rate")
    ax.set_ylabel("throughput vs reactive (%)")
    ax.set_title("Gain over reactive, held-out shifts (95 % intervals)")
    ax.legend(fontsize=7)
    return _save(fig, path)


def mode_points(document: dict) -> dict[str, dict[str, tuple[float, float, float]]]:
    """Per safety mode (sections named ``safety=MODE``, ``benchmarks/real_cells.py``), per
    planner: (mean, low, high) of its throughput gain over reactive (%); a document holding
    ``modes`` (the summary the package ships) gives them as they are."""
    if "modes" in document:
        return {m: {p: tuple(v) for p, v in rows.items()} for m, rows in document["modes"].items()}
    out: dict[str, dict] = {}
    for name, section in document["sections"].items():
        match = re.fullmatch(r"safety=(\w+)", name)
        if match is None:
            continue
        rows = summary(section_results(section))["planners"]
        out[match.group(1)] = {planner: tuple(row["throughput_vs_reactive_pct"])
                               for planner, row in rows.items() if planner != BASELINE}  # fmt: skip
    return out


def modes_summary(document: dict, source: str) -> dict:
    """The small file the package ships for the demo's picture: ``source`` and the gains."""
    return {"source": source, "modes": mode_points(document)}


def plot_mode_gains(document: dict, path: str | Path) -> Path:
    """Throughput gain over reactive (%, bootstrap 95 % intervals) per safety mode, one bar per
    planner; a line at zero: where a bar's interval crosses it, the planner does not pay."""
    plt = _pyplot()
    modes = mode_points(document)
    planners = list(dict.fromkeys(p for rows in modes.values() for p in rows))
    fig, ax = plt.subplots(figsize=(7.2, 4.0), dpi=120)
    width = 0.8 / max(1, len(planners))
    for k, planner in enumerate(planners):
        x, mean, err = [], [], [[], []]
        for i, rows in enumerate(modes.values()):
            if planner not in rows or not math.isfinite(rows[planner][0]):
                continue
            m, low, high = rows[planner]
            x.append(i + (k - (len(planners) - 1) / 2) * width)
            mean.append(m)
            err[0].append(m - low)
            err[1].append(high - m)
        ax.bar(x, mean, width=width * 0.95, yerr=err, capsize=3, label=planner)
    ax.axhline(0.0, color="k", linewidth=0.8)
    ax.set_xticks(range(len(modes)), list(modes))
    ax.set_xlabel("the cell's safety mode")
    ax.set_ylabel("throughput vs reactive (%)")
    ax.set_title("Gain over reactive, held-out shifts (95 % intervals)")
    ax.legend(fontsize=7)
    return _save(fig, path)


def plot_gantt(runs: dict, path: str | Path, seconds: float | None = None) -> Path:
    """One band per planner: the person's steps (at a workpiece, at a bin), the robot's moves,
    inspections and pauses over the shift (``runs``: planner -> ShiftRun)."""
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(9.0, 0.9 + 0.75 * len(runs)), dpi=110)
    ticks, labels = [], []
    for row, (name, run) in enumerate(runs.items()):
        y = 2 * row
        fps, warm = run.worker.fps, run.warmup
        for step in run.worker.steps:
            start, end = step.start / fps - warm, step.end / fps - warm
            if end < 0:
                continue
            color = "tab:orange" if step.workpiece >= 0 else "navajowhite"
            ax.broken_barh([(start, end - start)], (y + 1.0, 0.8), color=color, linewidth=0)
        log = run.log
        for visit in log.visits:
            ax.broken_barh([(visit.service_start, visit.end - visit.service_start)], (y + 0.1, 0.8),
                           color="tab:blue", linewidth=0)  # fmt: skip
        paused = log.paused.astype(int)
        edges = np.flatnonzero(np.diff(np.concatenate([[0], paused, [0]])))
        for a, b in zip(edges[::2], edges[1::2]):
            ax.broken_barh([(log.times[a], (b - a) * log.dt)], (y + 0.1, 0.8), color="tab:red",
                           linewidth=0)  # fmt: skip
        ticks += [y + 0.5, y + 1.4]
        labels += [f"{name}: robot", "person"]
    ax.set_yticks(ticks, labels, fontsize=7)
    ax.set_xlabel("s since the robot started")
    if seconds:
        ax.set_xlim(0, seconds)
    from matplotlib.patches import Patch

    ax.legend(handles=[Patch(color="tab:orange", label="step at a workpiece"),
                       Patch(color="navajowhite", label="step at a bin"),
                       Patch(color="tab:blue", label="inspection"),
                       Patch(color="tab:red", label="paused (supervisor)")],
              fontsize=7, loc="upper right", ncol=4)  # fmt: skip
    return _save(fig, path)


def _pyplot():
    """matplotlib's pyplot on the file-only Agg backend (no display on a headless machine)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _save(fig, path: str | Path) -> Path:
    """Lay out, write and close ``fig``."""
    import matplotlib.pyplot as plt

    fig.tight_layout()
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path)
    plt.close(fig)
    return path


def plot_sweep_map(document: dict, path: str | Path) -> Path:
    """A heat map per number of the sweep's map (:func:`forehand.hrc.bench.sweep.map_numbers`:
    room and shipped share where the references computed them, else the shipped planner's
    throughput gain over reactive): rows the first axis's values, columns the combinations of
    the others; each cell's mean and 95 % interval written in it."""
    plt = _pyplot()
    sweep = document["sweep"]
    axes = list(sweep["axes"])
    first, rest = axes[0], axes[1:]
    row_values = sweep["axes"][first]
    columns: list[tuple] = []
    for name in document["sections"]:
        key = tuple(sweep["cells"][name][a] for a in rest)
        if key not in columns:
            columns.append(key)
    planner = map_planner(document)
    shown = map_numbers(document) or (("gain_pct", "throughput gain (%)"),)
    fig, panels = plt.subplots(1, len(shown), squeeze=False, dpi=120,
                               figsize=(1.6 + 1.5 * len(columns) * len(shown),
                                        1.4 + 0.8 * len(row_values)))  # fmt: skip
    for (key, title), ax in zip(shown, panels[0]):
        grid = np.full((len(row_values), len(columns)), np.nan)
        text = {}
        for name, section in document["sections"].items():
            values = sweep["cells"][name]
            i = row_values.index(values[first])
            j = columns.index(tuple(values[a] for a in rest))
            triple = cell_numbers(section, planner).get(key, (math.nan,) * 3)
            grid[i, j] = triple[0]
            if math.isfinite(triple[0]):
                digits = 2 if key == "shipped_share" else 1  # a share of 1, a gain in %
                text[i, j] = (f"{triple[0]:+.{digits}f}\n[{triple[1]:+.{digits}f}, "
                              f"{triple[2]:+.{digits}f}]")  # fmt: skip
        finite = grid[np.isfinite(grid)]
        if key == "shipped_share":
            image = ax.imshow(grid, cmap="viridis", vmin=0.0, vmax=1.0, aspect="auto")
        else:  # a gain: red below zero, blue above, white where nothing changes
            bound = max(float(np.abs(finite).max()) if finite.size else 1.0, 0.1)
            image = ax.imshow(grid, cmap="RdBu", vmin=-bound, vmax=bound, aspect="auto")
        for (i, j), label in text.items():
            red, green, blue, _ = image.cmap(image.norm(grid[i, j]))
            dark = 0.299 * red + 0.587 * green + 0.114 * blue < 0.5  # white on dark squares
            ax.text(j, i, label, ha="center", va="center", fontsize=7,
                    color="white" if dark else "black")  # fmt: skip
        ax.set_yticks(range(len(row_values)), [f"{first}={v}" for v in row_values])
        ax.set_xticks(range(len(columns)),
                      ["\n".join(f"{a}={v}" for a, v in zip(rest, c)) or "all" for c in columns],
                      fontsize=7)  # fmt: skip
        ax.set_title(title, fontsize=9)
        fig.colorbar(image, ax=ax, shrink=0.8)
    seeds = [s for section in document["sections"].values() for s in section["seeds"]]
    episodes = max(len(s["seeds"]) for s in document["sections"].values())
    split = {"heldout": "held-out ", "dev": "dev "}.get(split_of(seeds[0]) or "", "")
    fig.suptitle(f"The map: {episodes} {split}shifts a cell, paired (95 % intervals)",
                 fontsize=9)  # fmt: skip
    return _save(fig, path)
