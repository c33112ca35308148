"""The collaboration benchmark's references: what bounds the room a planner has on a shift.

Each is simulated against the true shift (the same person, routine, workcell and units as the
planners' runs), and none is a policy a cell could run:

- ``clairvoyant``: a rollout of the reactive planner on forks of the true simulation
  (:mod:`forehand.hrc.bench.clairvoyant`): at least reactive on every shift by construction,
  the room any planner has with this robot and these safety rules;
- ``ghost``: the reactive planner with the supervisor and the person's hold-off turned off
  (:class:`~forehand.hrc.safety.ghost.GhostSupervisor`; the person neither holds off the arm
  nor makes room for it): what the cell would do if safety cost nothing, an upper reference
  on throughput (its separation audit counts the violations such a cell would have);
- ``noise-floor``: the best of ``NOISE_RUNS`` runs of one planner (its own run and reseeded
  ones: the tracker's noise and dropouts and the planner's own random seeds, never the
  person): how much a best-of-N picked after the fact gains from noise alone. (Until the
  references existed, a best-of-14 runs called ``hindsight`` stood for the room; results files
  with it still load, under that old name.)
"""

from __future__ import annotations

import time
from dataclasses import replace

from forehand.hrc.bench.clairvoyant import run_clairvoyant
from forehand.hrc.bench.shift_metrics import ShiftMetrics, shift_metrics
from forehand.hrc.cell.workcell import Workcell
from forehand.hrc.scenario.shift import ShiftConfig, run_shift
from forehand.hrc.sim.routine import RoutineBook

CLAIRVOYANT, GHOST, NOISE_FLOOR = "clairvoyant", "ghost", "noise-floor"
REFERENCES = (CLAIRVOYANT, GHOST, NOISE_FLOOR)
LEGACY = "hindsight"  # the best of 14 runs of older results files (loads, never made anew)
NOISE_RUNS = 5
GHOST_PLANNER = "reactive"
LABELS = {
    CLAIRVOYANT: "clairvoyant (reference: rollout on the true shift)",
    GHOST: "ghost (upper reference, not a policy: no safety)",
    NOISE_FLOOR: "noise-floor (reference: best of 5 reseeded runs)",
    LEGACY: "hindsight (old reference: best of 14 runs)",
}


def parse_references(text: str) -> tuple[str, ...]:
    """``"clairvoyant,ghost"`` -> the names; ``""`` or ``"none"``: none. ValueError naming an
    unknown one and the known ones."""
    names = [n.strip() for n in text.split(",") if n.strip()]
    if names == ["none"]:
        return ()
    for name in names:
        if name not in REFERENCES:
            raise ValueError(f"--references: unknown reference {name!r}; known: "
                             f"{', '.join(REFERENCES)} (or none)")  # fmt: skip
    return tuple(dict.fromkeys(names))


def noise_planner(planners: tuple[str, ...], chosen: str | None = None) -> str:
    """The planner the noise floor reseeds: ``chosen``, else the shipped one
    (``proactive:track``) when it runs, else the first proactive one, else reactive."""
    if chosen:
        return chosen
    if "proactive:track" in planners:
        return "proactive:track"
    return next((p for p in planners if p.startswith("proactive:")), "reactive")


def reseeded(config: ShiftConfig, seed: int, run: int) -> ShiftConfig:
    """``config`` with the tracker's noise of shift ``seed`` drawn anew for ``run`` (0: as the
    planners' runs draw it)."""
    if run == 0:
        return config
    base = config.hand_source.seed or int(seed) + 1
    return replace(config, hand_source=replace(config.hand_source, seed=base + 7919 * run))


def run_reference(
    name: str,
    workcell: Workcell,
    seed: int,
    config: ShiftConfig,
    *,
    routines: RoutineBook | None = None,
    planners: dict[str, ShiftMetrics] | None = None,
    noise: str | None = None,
    clairvoyant=None,
) -> tuple[ShiftMetrics, str]:
    """(metrics, a note on how it came about) of reference ``name`` on shift ``seed``.
    ``planners``: the planners' metrics on this shift (the noise floor reuses its planner's
    own run); ``noise``: the planner it reseeds (:func:`noise_planner`); ``clairvoyant``: its
    :class:`~forehand.hrc.bench.clairvoyant.ClairvoyantConfig`."""
    began = time.perf_counter()
    planners = planners or {}
    if name == CLAIRVOYANT:
        run, stats = run_clairvoyant(workcell, seed, config, clairvoyant, routines=routines)
        note = (f"{stats.choices} choices, {stats.forks} forks, {stats.completions} completions, "
                f"{stats.switches} switches from the base policy")  # fmt: skip
        metrics = shift_metrics(run)
    elif name == GHOST:
        run = run_shift(workcell, seed, GHOST_PLANNER, config, routines=routines, ghost=True)
        metrics, note = shift_metrics(run), f"{GHOST_PLANNER}, no supervisor, no hold-off"
    elif name == NOISE_FLOOR:
        spec = noise or "reactive"
        best, best_run = None, -1
        for k in range(NOISE_RUNS):
            if k == 0 and spec in planners:
                metrics = planners[spec]
            else:
                run = run_shift(workcell, seed, spec, reseeded(config, seed, k), routines=routines,
                                planner_seed=None if k == 0 else k)  # fmt: skip
                metrics = shift_metrics(run)
            if best is None or better(metrics, best):
                best, best_run = metrics, k
        metrics, note = best, f"{spec} run {best_run} of {NOISE_RUNS}"
    else:
        raise ValueError(f"unknown reference {name!r}; known: {', '.join(REFERENCES)}")
    return replace(metrics, wall_seconds=time.perf_counter() - began), note


def better(a: ShiftMetrics, b: ShiftMetrics) -> bool:
    """``a`` beats ``b``: finished sooner (a finished shift beats an unfinished one), or, both
    unfinished, more inspections."""
    if a.finished != b.finished:
        return a.finished
    if a.finished:
        return a.time_to_finish < b.time_to_finish
    return a.inspections > b.inspections
