"""The map: the collaboration benchmark over a grid of cells of the workcell family.

``forehand bench collab --sweep AXIS=V1,V2 [--sweep AXIS2=...]`` runs every combination of the
axes' values (a *cell*: one section of the results file, named ``safety=pfl,spacing=0.12``),
each on the same seeds, every planner on the same shifts within a cell (paired). The axes and
the knob each one turns (:class:`Cell`):

- ``safety``: the workcells' safety mode (``pfl``, ``ssm``, ``strict``; BenchSettings.safety_mode);
- ``spacing``: metres between neighbouring workpieces in every layout kind
  (:attr:`~forehand.hrc.cell.layouts.LayoutFamily.spacing`);
- ``speed``: the person's pace, every reach's and manipulation's time divided by it (the
  population's ``speed``, ``fitts_a`` and ``fitts_b`` ranges of
  :class:`~forehand.hrc.sim.worker.PersonConfig`; reaches stay within ``reach_seconds``);
- ``service``: a factor on the inspections' service times (LayoutFamily.service_seconds);
- ``order``: how every person goes through the workpieces (``adjacent``, ``spread``,
  ``assigned``; PersonConfig.orders);
- ``workpieces``: how many workpieces every workcell has (LayoutFamily.workpieces);
- ``deviation``: the person's deviation rate (what ``--deviation`` sweeps on its own).

A value outside what the family can build is refused before anything runs: a value outside
the axis's range names the axis and the range, and every cell's workcells are built first
(:func:`check_cells`), so a spacing the person's zone cannot hold that many pieces at names the
cell and the seed. The per-cell numbers of the map (:func:`cell_numbers`) are what the
document's summaries hold.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass, fields, replace

from forehand.hrc.cell.safety_mode import MODES
from forehand.hrc.sim.worker import ORDERS

SPACING = (0.10, 0.50)  # m (LayoutFamily.spacing's SPACING_RANGE; a test keeps them equal)
SPEED = (0.5, 2.0)  # the pace: beyond it the reach clip (reach_seconds) decides, not the pace
SERVICE = (0.0, 4.0)  # factor on the family's 0.5-5 s service times (0: instantaneous)
WORKPIECES = (2, 8)  # the person's zone holds up to 8 pieces 0.10 m apart
# The most workpieces the person's zone holds at a spacing (measured over 30 held-out seeds,
# every kind; tests/hrc/bench/test_sweep.py builds them): the hint an error gives.
ZONE_HOLDS = ((0.25, 4), (0.18, 5), (0.15, 6), (0.14, 7), (0.12, 8))

AXES = {
    "safety": f"safety mode: {', '.join(MODES)}",
    "spacing": f"metres between neighbouring workpieces, {SPACING[0]:g}..{SPACING[1]:g}",
    "speed": f"the person's pace (times divided by it), {SPEED[0]:g}..{SPEED[1]:g}",
    "service": f"factor on the service times, > {SERVICE[0]:g} .. {SERVICE[1]:g}",
    "order": f"the person's order: {', '.join(ORDERS)}",
    "workpieces": f"workpieces per workcell, {WORKPIECES[0]}..{WORKPIECES[1]}",
    "deviation": "the person's deviation rate, 0..1",
}
FAMILY_AXES = ("spacing", "service", "workpieces")  # they need the family, not --workcell


@dataclass(frozen=True)
class Cell:
    """One cell of the map: the axes' values that override the benchmark's settings (None:
    the settings' own)."""

    safety: str | None = None
    spacing: float | None = None
    speed: float | None = None
    service: float | None = None
    order: str | None = None
    workpieces: int | None = None
    deviation: float | None = None

    def __post_init__(self) -> None:
        if self.safety is not None and self.safety not in MODES:
            raise ValueError(f"--sweep safety: unknown mode {self.safety!r}; valid: "
                             f"{', '.join(MODES)}")  # fmt: skip
        if self.order is not None and self.order not in ORDERS:
            raise ValueError(f"--sweep order: unknown order {self.order!r}; valid: "
                             f"{', '.join(ORDERS)}")  # fmt: skip
        _within("spacing", self.spacing, *SPACING)
        _within("speed", self.speed, *SPEED)
        _within("deviation", self.deviation, 0.0, 1.0)
        if self.service is not None and not (SERVICE[0] < self.service <= SERVICE[1]):
            raise ValueError(f"--sweep service: {self.service:g} is outside the valid range "
                             f"(> {SERVICE[0]:g} .. {SERVICE[1]:g})")  # fmt: skip
        if self.workpieces is not None:
            if isinstance(self.workpieces, bool) or int(self.workpieces) != self.workpieces:
                raise ValueError(f"--sweep workpieces: {self.workpieces!r} is not a count")
            _within("workpieces", self.workpieces, *WORKPIECES)

    def apply(self, settings):
        """``settings`` (a :class:`~forehand.hrc.bench.collab.BenchSettings`) in this cell."""
        used = [f.name for f in fields(self) if getattr(self, f.name) is not None]
        if settings.workcell is not None:
            family = [a for a in used if a in FAMILY_AXES]
            if family:
                raise ValueError(f"--sweep {family[0]}: an axis of the layout family; it "
                                 "cannot change a given --workcell")  # fmt: skip
        family, person = settings.family, settings.shift.person
        if self.spacing is not None:
            family = replace(family, spacing=self.spacing)
        if self.workpieces is not None:
            family = replace(family, workpieces=(int(self.workpieces),) * 2)
        if self.service is not None:
            family = replace(family, service_seconds=tuple(self.service * v for v in
                                                           family.service_seconds))  # fmt: skip
        if self.speed is not None:
            person = replace(person, **{name: tuple(v / self.speed for v in getattr(person, name))
                                        for name in ("speed", "fitts_a", "fitts_b")})  # fmt: skip
        if self.order is not None:
            person = replace(person, orders=(self.order,), order_weights=(1.0,))
        if self.deviation is not None:
            person = replace(person, deviation=float(self.deviation))
        shift = replace(settings.shift, person=person)
        safety = self.safety if self.safety is not None else settings.safety_mode
        return replace(settings, family=family, shift=shift, safety_mode=safety)


def _within(axis: str, value, low, high) -> None:
    if value is not None and not (math.isfinite(value) and low <= value <= high):
        raise ValueError(f"--sweep {axis}: {value:g} is outside the valid range {low:g}..{high:g}")


def parse_axis(text: str) -> tuple[str, tuple]:
    """``"spacing=0.1,0.14"`` -> ``("spacing", (0.1, 0.14))``; ValueError naming the axis."""
    name, sep, rest = text.partition("=")
    name = name.strip()
    if not sep:
        raise ValueError(f"--sweep: {text!r} is not AXIS=V1,V2 (axes: {', '.join(AXES)})")
    if name not in AXES:
        raise ValueError(f"--sweep: unknown axis {name!r}; known: {', '.join(AXES)}")
    raw = [v.strip() for v in rest.split(",") if v.strip()]
    if not raw:
        raise ValueError(f"--sweep {name}: no values given ({AXES[name]})")
    out = []
    for v in raw:
        if name in ("safety", "order"):
            out.append(v)
        else:
            try:
                number = int(v) if name == "workpieces" else float(v)
            except ValueError:
                raise ValueError(f"--sweep {name}: {v!r} is not a number ({AXES[name]})") from None
            out.append(number)
    if len(set(out)) < len(out):
        raise ValueError(f"--sweep {name}: a value is given twice: {rest}")
    Cell(**{name: out[0]})  # the range checks, before any cell is made
    for v in out:
        Cell(**{name: v})
    return name, tuple(out)


def cell_name(values: dict) -> str:
    """``safety=pfl,spacing=0.12``: a cell's section name, the axes in the order given."""
    return ",".join(f"{k}={v:g}" if isinstance(v, float) else f"{k}={v}" for k, v in values.items())


def sweep_cells(axes: list[tuple[str, tuple]]) -> dict[str, dict]:
    """Every combination of the axes' values, the first axis slowest: name -> values."""
    names = [name for name, _ in axes]
    if len(set(names)) < len(names):
        twice = next(n for n in names if names.count(n) > 1)
        raise ValueError(f"--sweep {twice}: the axis is given twice; give its values once")
    out = {}
    for combination in itertools.product(*(values for _, values in axes)):
        values = dict(zip(names, combination))
        out[cell_name(values)] = values
    return out


def sweep_sections(base, axes: list[tuple[str, tuple]]) -> dict:
    """The results file's sections: one BenchSettings per cell of the axes' grid."""
    return {name: Cell(**values).apply(base) for name, values in sweep_cells(axes).items()}


def check_cells(sections: dict) -> None:
    """Build every cell's workcell on every seed (milliseconds each): ValueError naming the
    cell, the seed and what the zone holds, before any shift runs."""
    from forehand.hrc.cell.layouts import make_layout

    for name, settings in sections.items():
        if settings.workcell is not None:
            continue
        for seed in settings.seeds:
            try:
                make_layout(seed, settings.family)
            except ValueError as error:
                family = settings.family
                spacing = family.spacing if family.spacing is not None else family.min_spacing
                holds = max((n for s, n in ZONE_HOLDS if s >= spacing - 1e-9), default=None)
                hint = "" if holds is None else (
                    f"; at {spacing:g} m the person's zone holds about {holds} workpieces")
                raise ValueError(f"--sweep cell {name}: seed {seed}: {error}{hint}") from None


def sweep_record(axes: list[tuple[str, tuple]]) -> dict:
    """The document's ``sweep``: the axes, their values, and each cell's values."""
    return {"axes": {name: list(values) for name, values in axes},
            "cells": sweep_cells(axes)}  # fmt: skip


# -- the per-cell numbers ------------------------------------------------------------------------

SHIPPED = "proactive:track"


def cell_numbers(section: dict, planner: str = SHIPPED) -> dict[str, tuple[float, float, float]]:
    """The numbers the map shows for one cell (a document's section): (mean, low, high) each.

    The four per-cell numbers (room, planning value, forecast value, shipped share), where the
    section's summary holds them (``summary["cell"]``, what the references add), else the
    throughput gain of ``planner`` over reactive (%), the summary every run has. The map plots
    ``room`` and ``shipped_share`` where they exist (:data:`MAP_NUMBERS`), the gain otherwise.
    """
    summary = section.get("summary")
    if summary is None:
        from forehand.hrc.bench.collab import section_results
        from forehand.hrc.bench.collab import summary as summarise

        results = section_results(section)
        summary = summarise(results) if results else {"planners": {}}
    out: dict[str, tuple[float, float, float]] = {}
    for name, triple in (summary.get("cell") or {}).items():
        if isinstance(triple, (list, tuple)) and len(triple) == 3:
            out[name] = tuple(float(v) for v in triple)
    row = summary.get("planners", {}).get(planner)
    if row is not None and "throughput_vs_reactive_pct" in row:
        out["gain_pct"] = tuple(float(v) for v in row["throughput_vs_reactive_pct"])
    return out


# What the map draws, in order of preference: the first pair whose numbers every cell has.
MAP_NUMBERS = (
    (("room", "room: clairvoyant - reactive (% of reactive)"),
     ("shipped_share", "shipped share: (proactive:track - reactive) / room")),
    (("gain_pct", "{planner} vs reactive, throughput (%)"),),
)  # fmt: skip


def map_planner(document: dict) -> str:
    """The planner whose gain the map shows: the shipped one (:data:`SHIPPED`) where it ran,
    else the first planner of the run that is neither the baseline nor a reference."""
    from forehand.hrc.bench.collab import BASELINE, HINDSIGHT

    planners = next(iter(document["sections"].values()))["settings"]["planners"]
    if SHIPPED in planners:
        return SHIPPED
    return next((p for p in planners if p not in (BASELINE, HINDSIGHT)), SHIPPED)


def map_numbers(document: dict) -> tuple[tuple[str, str], ...]:
    """(key, title) of the numbers the map shows: the first of :data:`MAP_NUMBERS` every cell
    of ``document`` has."""
    planner = map_planner(document)
    numbers = [cell_numbers(section, planner) for section in document["sections"].values()]
    for choice in MAP_NUMBERS:
        if numbers and all(key in n for n in numbers for key, _ in choice):
            return tuple((key, title.format(planner=planner)) for key, title in choice)
    return ()


def _triple(value) -> str:
    mean, low, high = value
    if not math.isfinite(mean):
        return "n/a"
    return f"{mean:+.2f} [{low:+.2f}, {high:+.2f}]" if abs(mean) < 2 else (
        f"{mean:+.1f} [{low:+.1f}, {high:+.1f}]")


def format_map(document: dict) -> str:
    """Markdown: one row per cell, its axes' values and the map's numbers with intervals."""
    cells = document.get("sweep", {}).get("cells", {})
    axes = list(document.get("sweep", {}).get("axes", {}))
    shown = map_numbers(document)
    head = "| " + " | ".join(axes + [title for _, title in shown] + ["shifts"]) + " |"
    lines = [head, "|" + " --- |" * len(axes) + " ---: |" * (len(shown) + 1)]
    planner = map_planner(document)
    for name, section in document["sections"].items():
        numbers = cell_numbers(section, planner)
        values = cells.get(name, {})
        row = [str(values.get(a, "")) for a in axes] + [_triple(numbers[k]) for k, _ in shown]
        shifts = len({r["seed"] for r in section["episodes"]})
        lines.append("| " + " | ".join(row + [str(shifts)]) + " |")
    return "\n".join(lines)
