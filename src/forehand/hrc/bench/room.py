"""Per cell, the four numbers of where anticipation pays, each with a paired 95 % interval.

On the same shifts (paired by seed), in mean throughput (inspections per minute):

- **room** = clairvoyant - reactive: what any planner could gain with this robot and these
  safety rules;
- **planning value** = proactive:perfect - reactive: what planning ahead gains when the
  forecast is right;
- **forecast value** = proactive:perfect - proactive:constant-velocity: what a forecast better
  than extrapolating the hands is worth to the planner;
- **shipped share** = (proactive:track - reactive) / room: the part of the room the shipped
  planner and forecaster take.

The first three are differences of the means in percent of reactive's mean throughput (room
and planning value are then exactly ``relative_difference``'s gains); the share is a ratio of
differences of means. Every interval is a bootstrap over seeds, the same resampled seeds for
every planner, percentiles 2.5 and 97.5. A number whose runs are missing is None; a room of
zero or less gives a NaN share (nothing to share: say the room is small).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence

import numpy as np

REACTIVE, PERFECT, CV, SHIPPED, CLAIRVOYANT = (
    "reactive", "proactive:perfect", "proactive:constant-velocity", "proactive:track",
    "clairvoyant",
)  # fmt: skip
NUMBERS = {  # name: (the runs it needs, what it is)
    "room": ((CLAIRVOYANT, REACTIVE), "room: clairvoyant - reactive (% of reactive)"),
    "planning_value": ((PERFECT, REACTIVE), "planning value: proactive:perfect - reactive (%)"),
    "forecast_value": ((PERFECT, CV, REACTIVE),
                           "forecast value: proactive:perfect - proactive:constant-velocity (%)"),
    "shipped_share": ((SHIPPED, REACTIVE, CLAIRVOYANT),
                      "shipped share: (proactive:track - reactive) / room"),
}  # fmt: skip
SMALL_ROOM_PCT = 2.0  # a room under this (% of reactive) is called small


def _statistics(means: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    """Each number from the (R,) means of every run (one entry per resample)."""
    out = {}
    base = means.get(REACTIVE)
    if base is None:
        return out
    scale = 100.0 / np.where(base > 0, base, np.nan)
    if CLAIRVOYANT in means:
        out["room"] = (means[CLAIRVOYANT] - base) * scale
    if PERFECT in means:
        out["planning_value"] = (means[PERFECT] - base) * scale
        if CV in means:
            out["forecast_value"] = (means[PERFECT] - means[CV]) * scale
    if SHIPPED in means and CLAIRVOYANT in means:
        room = means[CLAIRVOYANT] - base
        with np.errstate(divide="ignore", invalid="ignore"):
            out["shipped_share"] = np.where(room > 0, (means[SHIPPED] - base) / room, np.nan)
    return out


def paired_bootstrap(
    columns: dict[str, np.ndarray],
    statistics: Callable[[dict[str, np.ndarray]], dict[str, np.ndarray]],
    resamples: int = 10_000,
    seed: int = 0,
) -> dict[str, tuple[float, float, float]]:
    """(value, low, high) of every statistic of the columns' means: the value on the seeds as
    they are, the interval over ``resamples`` resamplings of the seeds (the same rows of every
    column), NaN resamples left out."""
    names = list(columns)
    data = np.stack([np.asarray(columns[n], dtype=np.float64) for n in names])  # (C, S)
    ok = np.isfinite(data).all(axis=0)
    data = data[:, ok]
    if data.shape[1] == 0:
        nan = (math.nan, math.nan, math.nan)
        return {k: nan for k in statistics({n: np.full(1, np.nan) for n in names})}
    point = statistics({n: data[i].mean(keepdims=True) for i, n in enumerate(names)})
    rng = np.random.default_rng(seed)
    index = rng.integers(0, data.shape[1], size=(resamples, data.shape[1]))
    boot = statistics({n: data[i][index].mean(axis=1) for i, n in enumerate(names)})
    out = {}
    for key, value in point.items():
        sample = boot[key][np.isfinite(boot[key])]
        low, high = np.percentile(sample, [2.5, 97.5]) if len(sample) else (math.nan, math.nan)
        out[key] = (float(value[0]), float(low), float(high))
    return out


def room_numbers(throughput: dict[str, np.ndarray], resamples: int = 10_000) -> dict:
    """The four numbers (module docstring) from per-seed throughput of each run (paired
    arrays); a number whose runs are missing is None, and ``small_room`` says whether the room
    is under :data:`SMALL_ROOM_PCT` % of reactive (None without a clairvoyant run)."""
    needed = {run for runs, _ in NUMBERS.values() for run in runs}
    columns = {k: v for k, v in throughput.items() if k in needed}
    values = paired_bootstrap(columns, _statistics, resamples) if REACTIVE in columns else {}
    out: dict = {k: values.get(k) for k in NUMBERS}
    room = out["room"]
    out["small_room"] = None if room is None else bool(not room[0] >= SMALL_ROOM_PCT)
    return out


def at_least(a: np.ndarray, b: np.ndarray) -> float:
    """The share of paired shifts where ``a`` >= ``b`` (NaN pairs left out)."""
    ok = np.isfinite(a) & np.isfinite(b)
    return float(np.mean(a[ok] >= b[ok])) if ok.any() else math.nan


def format_room(numbers: dict) -> str:
    """Markdown: the four numbers with their intervals."""
    lines = ["| number | value | 95 % interval |", "| --- | ---: | --- |"]
    for key, (_, title) in NUMBERS.items():
        triple = numbers.get(key)
        if triple is None:
            missing = ", ".join(NUMBERS[key][0])
            lines.append(f"| {title} | n/a | needs {missing} |")
            continue
        value, low, high = triple
        if key == "shipped_share":
            cell = "n/a (no room)" if not math.isfinite(value) else f"{value:.2f}"
            interval = "" if not math.isfinite(low) else f"[{low:.2f}, {high:.2f}]"
        else:
            cell = f"{value:+.1f}" if math.isfinite(value) else "n/a"
            interval = "" if not math.isfinite(low) else f"[{low:+.1f}, {high:+.1f}]"
        lines.append(f"| {title} | {cell} | {interval} |")
    if numbers.get("small_room"):
        lines.append("")
        lines.append(f"The room is small here (under {SMALL_ROOM_PCT:g} % of reactive): little "
                     "for any planner to gain, and the shipped share is noisy.")  # fmt: skip
    return "\n".join(lines)


def beats(throughput: dict[str, np.ndarray], reference: str, planners: Sequence[str]) -> dict:
    """Per planner, the share of shifts where ``reference``'s throughput is at least its."""
    if reference not in throughput:
        return {}
    return {p: at_least(throughput[reference], throughput[p]) for p in planners
            if p in throughput and p != reference}  # fmt: skip
