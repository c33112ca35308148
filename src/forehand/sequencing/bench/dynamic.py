"""``forehand bench dynamic``: the paper's Table 2, DynamicVNS against GVNS from scratch.

Protocol. Each benchmark instance with a best-known tour gives reproducible 5-cycle D-TSPTW
sequences (:mod:`.sequences`). Each cycle's reference cost is the best of a cold multi-start
GVNS run with several seeds. Both methods then solve every cycle until they reach that cost (or
a time cap): GVNS from scratch starts each cycle from new paths of the chosen init strategy;
DynamicVNS starts from the previous cycle's repaired plan (the repair is timed with it), shakes
it briefly, and alternates new paths with kicks of its incumbent after that. Both use the same
optimisation phase, so the measured time is the time to the same final cost, which is checked.
Warm starting can only act from the second cycle on (the first has no previous plan), so the
speed-up is reported over cycles 2..5 and, separately, over whole sequences.
"""

from __future__ import annotations

import statistics
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..dynamic import DynamicInstance
from ..dynamic_vns import DynamicVNSParams, solve_dynamic
from ..params import INIT_STRATEGIES, GVNSParams
from ..read import read
from .sequences import SequenceSettings, make_sequence


@dataclass(frozen=True)
class DynamicRow:
    init: str
    method: str  # "dynamicvns" or "gvns"
    sequence: str
    repeat: int
    warm_cycles_time: float  # seconds over cycles 2..K
    total_time: float
    reached_reference: bool


def read_best_tours(path: Path) -> dict[str, list[int]]:
    """instance -> tour, from a shared/tsptw/best_known_tours/<set>.txt file."""
    tours = {}
    for line in Path(path).read_text().splitlines():
        if line.strip() and not line.startswith("#"):
            name, _cost, *tour = line.split()
            tours[name] = [int(c) for c in tour]
    return tours


def build_sequences(
    instance_files: Sequence[Path],
    tours: dict[str, list[int]],
    sequences_per_instance: int,
    settings: SequenceSettings | None = None,
) -> list[DynamicInstance]:
    out = []
    for path in instance_files:
        if path.name not in tours:
            raise ValueError(f"{path}: no best-known tour to build sequences around")
        data = read(path)
        for s in range(sequences_per_instance):
            out.append(make_sequence(data, tours[path.name], seed=s, settings=settings))
    return out


def reference_costs(instance: DynamicInstance, seeds: Sequence[int] = (0, 1, 2)) -> list[float]:
    """Per cycle, the best cost of cold 30-start GVNS runs over ``seeds``."""
    params = DynamicVNSParams(warm_start=False, exact_up_to=0)
    runs = [solve_dynamic(instance, params=params, seed=1000 + s).costs for s in seeds]
    return [min(costs) for costs in zip(*runs)]


def run_table2(
    instances: Sequence[DynamicInstance],
    repeats: int = 5,
    time_cap: float = 5.0,
    inits: Sequence[str] = INIT_STRATEGIES,
    progress: bool = True,
) -> list[DynamicRow]:
    from tqdm import tqdm

    unlimited = GVNSParams(num_starts=None)
    # DynamicVNS: the previous plan's start shakes briefly (3 tries a level: it is either at
    # the new cycle's optimum or a few moves off it) and every second later start kicks the
    # incumbent (see ``GVNSParams.warm_kick``). GVNS from scratch is the paper's, unchanged.
    warm = unlimited.with_(warm_tries_per_level=3, warm_kick=8)
    methods = {
        "dynamicvns": DynamicVNSParams(gvns=unlimited, warm=warm, exact_up_to=0),
        "gvns": DynamicVNSParams(gvns=unlimited, warm_start=False, exact_up_to=0),
    }
    refs = {
        inst.name: reference_costs(inst)
        for inst in tqdm(instances, disable=not progress, desc="reference costs")
    }
    rows = []
    jobs = [
        (i, inst, m, r)
        for i in inits
        for inst in instances
        for m in methods
        for r in range(repeats)
    ]
    for init, inst, method, rep in tqdm(jobs, disable=not progress, desc="table 2"):
        result = solve_dynamic(
            inst,
            params=methods[method],
            seed=rep,
            init=init,
            time_limit_per_cycle=time_cap,
            target_costs=refs[inst.name],
        )
        times = [c.result.runtime + c.repair_seconds for c in result.cycles]
        reached = result.feasible and all(
            c <= ref + 1e-6 for c, ref in zip(result.costs, refs[inst.name])
        )
        rows.append(DynamicRow(init, method, inst.name, rep, sum(times[1:]), sum(times), reached))
    return rows


def row_ratios(rows: Sequence[DynamicRow]) -> dict[str, float]:
    """init -> GVNS's mean time over cycles 2..K divided by DynamicVNS's (the 'ratio')."""
    out = {}
    for init in dict.fromkeys(r.init for r in rows):
        dyn = [r.warm_cycles_time for r in rows if r.init == init and r.method == "dynamicvns"]
        cold = [r.warm_cycles_time for r in rows if r.init == init and r.method == "gvns"]
        out[init] = statistics.fmean(cold) / statistics.fmean(dyn)
    return out


def ratio_interval(rows: Sequence[DynamicRow], init: str, level: float = 0.95,
                   resamples: int = 2000, seed: int = 0) -> tuple[float, float]:  # fmt: skip
    """Bootstrap interval of an init's 'ratio', resampling *sequences* (a sequence's repeats
    share its cycles, so they are not independent draws). On 16 wide-window sequences one
    basin-trapped repeat moved the mean by 2x (Gendreau n40w200.003: 24-243 ms over 5 repeats),
    so the point ratio alone says little about a row."""
    per_sequence: dict[str, dict[str, list[float]]] = {}
    for r in rows:
        if r.init == init:
            per_sequence.setdefault(r.sequence, {}).setdefault(r.method, []).append(
                r.warm_cycles_time
            )
    pairs = [
        (statistics.fmean(m["gvns"]), statistics.fmean(m["dynamicvns"]))
        for m in per_sequence.values()
        if m.get("gvns") and m.get("dynamicvns")
    ]
    if not pairs:
        raise ValueError(f"no sequence has runs of both methods for init {init!r}")
    cold, dyn = np.array(pairs).T
    picks = np.random.default_rng(seed).integers(0, len(pairs), size=(resamples, len(pairs)))
    ratios = cold[picks].sum(axis=1) / np.maximum(dyn[picks].sum(axis=1), 1e-12)
    tail = 100 * (1 - level) / 2
    lo, hi = np.percentile(ratios, [tail, 100 - tail])
    return float(lo), float(hi)


def format_table2(rows: Sequence[DynamicRow]) -> str:
    """One line per init; '95 % CI' = :func:`ratio_interval`; 'at ref' = the share of each
    method's runs that ended at the reference cost in every cycle (a run that did not stopped
    at the time cap)."""
    lines = [
        f"{'init':7s} {'DynamicVNS s':>13s} {'GVNS s':>10s} {'ratio':>7s} {'95 % CI':>12s} "
        f"{'DynVNS all s':>13s} {'GVNS all s':>11s} {'ratio all':>9s} "
        f"{'DynVNS at ref':>13s} {'GVNS at ref':>11s}",
    ]
    lines.append("-" * len(lines[0]))
    ratios = row_ratios(rows)
    for init, ratio in ratios.items():
        dyn = [r for r in rows if r.init == init and r.method == "dynamicvns"]
        cold = [r for r in rows if r.init == init and r.method == "gvns"]
        d_warm = statistics.fmean(r.warm_cycles_time for r in dyn)
        c_warm = statistics.fmean(r.warm_cycles_time for r in cold)
        d_all = statistics.fmean(r.total_time for r in dyn)
        c_all = statistics.fmean(r.total_time for r in cold)
        d_ref = 100 * sum(r.reached_reference for r in dyn) / len(dyn)
        c_ref = 100 * sum(r.reached_reference for r in cold) / len(cold)
        lo, hi = ratio_interval(rows, init)
        lines.append(
            f"{init:7s} {d_warm:13.5f} {c_warm:10.5f} {ratio:6.1f}x {f'{lo:.1f}-{hi:.1f}x':>12s} "
            f"{d_all:13.5f} {c_all:11.5f} {c_all / d_all:8.1f}x {d_ref:12.1f}% {c_ref:10.1f}%"
        )
    return "\n".join(lines)
