"""Tune the shipped planner's settings (proactive on the track forecaster) on development shifts.

    python benchmarks/tune_track_planner.py                        # risk, pfl, 12 dev shifts
    python benchmarks/tune_track_planner.py --grid risk=0.5,0.7,0.9 \\
        --grid min_future_weight=0.05,0.15 --safety pfl,ssm,strict --seeds 50000-50011
    python benchmarks/tune_track_planner.py --try risk=0.9 --try "risk=0.9;min_future_weight=0.3"
    python benchmarks/tune_track_planner.py --quick                # 1 short shift, checks only

Every setting (each combination of the ``--grid`` values, over the shipped
:class:`~forehand.hrc.planning.probabilistic.ProbabilisticConfig`), the shipped setting itself
and the reactive baseline run the same development shifts (seeds away from the ones the shipped
track forecaster was trained on, 0-339; never held-out seeds: this tunes) in every safety mode
asked for; the table gives throughput against reactive with paired bootstrap 95 % intervals,
per mode and pooled over modes (the setting chosen is the best pooled one: one planner ships
for every cell). The shipped setting's run is checked against ``run_shift(..., "proactive:
track")`` on the first shift (the same planner built the same way must give the same row).
Writes ``benchmarks/results/track_planner_tuning.md``.
"""

from __future__ import annotations

import argparse
import itertools
import multiprocessing as mp
import time
from dataclasses import fields, replace

import numpy as np
from _results import parse_args, write_report

SHIPPED = "shipped"


def _settings(overrides: dict):
    from forehand.hrc.planning.probabilistic import ProbabilisticConfig

    return replace(ProbabilisticConfig(), **overrides)


def _run(job):
    seed, mode, overrides, units, seconds = job
    from forehand.hrc.bench.shift_metrics import shift_metrics
    from forehand.hrc.cell.layouts import make_layout
    from forehand.hrc.planning.probabilistic import ProbabilisticPlanner
    from forehand.hrc.runtime.specs import track_checkpoint, track_forecaster
    from forehand.hrc.scenario.shift import ShiftConfig, run_shift
    from forehand.hrc.scenario.track_observer import ShiftObserver
    from forehand.hrc.tracks.forecaster import LiveTrackForecast

    cell = make_layout(seed)
    config = ShiftConfig(units=units, max_seconds=seconds)
    if overrides is None:
        run = run_shift(cell, seed, "reactive", config, safety_mode=mode)
        return seed, mode, None, shift_metrics(run).throughput
    if overrides == SHIPPED:
        run = run_shift(cell, seed, "proactive:track", config, safety_mode=mode)
        return seed, mode, SHIPPED, shift_metrics(run).throughput
    settings = _settings(overrides)

    def factory(wc, worker, board, hands):
        # as forehand.hrc.scenario.shift builds proactive:track, with these settings
        live = LiveTrackForecast(track_forecaster(track_checkpoint("track"), wc), observer)
        return ProbabilisticPlanner(wc, predict=live, settings=settings)

    forecaster = track_forecaster(track_checkpoint("track"), cell)
    observer = ShiftObserver(forecaster.history_seconds)
    run = run_shift(cell, seed, "track", config, planner_factory=factory, observer=observer,
                    safety_mode=mode)  # fmt: skip
    return seed, mode, tuple(sorted(overrides.items())), shift_metrics(run).throughput


def _grid(texts: list[str]) -> list[dict]:
    from forehand.hrc.planning.probabilistic import ProbabilisticConfig

    known = {f.name: f for f in fields(ProbabilisticConfig)}
    axes = []
    for text in texts:
        name, _, values = text.partition("=")
        if name not in known:
            raise SystemExit(f"--grid {text}: ProbabilisticConfig has no field {name!r}")
        default = getattr(ProbabilisticConfig(), name)
        cast = type(default) if not isinstance(default, bool) else (lambda v: v == "true")
        axes.append([(name, cast(v)) for v in values.split(",")])
    return [dict(combo) for combo in itertools.product(*axes)]


def _label(overrides, tuned: list[str]) -> str:
    """A row's name: the shipped setting with its values of the ``tuned`` fields, or the
    overrides."""
    if overrides == SHIPPED:
        return "shipped (" + ", ".join(f"{k}={getattr(_settings({}), k)}" for k in tuned) + ")"
    return ", ".join(f"{k}={v}" for k, v in overrides)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--seeds", default="50000-50011")
    parser.add_argument("--grid", action="append", default=[], metavar="FIELD=V1,V2",
                        help="every combination of the fields' values")
    parser.add_argument("--try", dest="tries", action="append", default=[],
                        metavar="FIELD=V[;FIELD=V]", help="one setting (repeat for more)")
    parser.add_argument("--safety", default="pfl")
    parser.add_argument("--units", type=int, default=8)
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--quick", action="store_true", help="1 short shift, nothing written")
    args = parse_args(parser)
    from forehand.cli.bench import _seed_list
    from forehand.hrc.bench.collab import relative_difference
    from forehand.hrc.scenario.splits import check_purpose

    grid = _grid(args.grid) if args.grid else []
    grid += [dict(kv for g in _grid(t.split(";")) for kv in g.items()) for t in args.tries]
    grid = grid or _grid(["risk=0.5,0.7,0.9"])
    tuned = list(dict.fromkeys(k for g in grid for k in g))
    seeds = _seed_list(args.seeds)[:1] if args.quick else _seed_list(args.seeds)
    check_purpose(seeds, "tune")
    modes = args.safety.split(",")
    units, seconds = (1, 60.0) if args.quick else (args.units, 300.0)
    shipped = _settings({})
    grid = [g for g in grid if _settings(g) != shipped]  # the shipped one runs as itself
    jobs = [(s, m, o, units, seconds) for s in seeds for m in modes
            for o in (None, SHIPPED, *grid)]  # fmt: skip
    if args.quick:  # the factory's planner is the shipped one: the same row
        check = _run((seeds[0], modes[0], {}, units, seconds))[3]
        ship = _run((seeds[0], modes[0], SHIPPED, units, seconds))[3]
        print(f"factory {check!r} vs proactive:track {ship!r}")
        assert check == ship, "the tuning's planner is not the shipped planner"
        return
    started = time.perf_counter()
    with mp.get_context("spawn").Pool(args.workers) as pool:
        results = pool.map(_run, jobs, chunksize=1)
    wall = time.perf_counter() - started
    by = {(s, m, o): t for s, m, o, t in results}
    keys = [SHIPPED] + [tuple(sorted(g.items())) for g in grid]
    head = "| setting | " + " | ".join(modes) + (" | pooled |" if len(modes) > 1 else " |")
    lines = [f"{len(seeds)} development shifts (seeds {args.seeds}) in each of {', '.join(modes)}"
             f", {args.units} units; wall {wall / 60:.1f} min on {args.workers} processes "
             "(shared machine). Throughput of proactive:track with each setting vs reactive "
             "on the same shifts, % with paired bootstrap 95 % intervals.", "", head,
             "|---|" + "---|" * (len(modes) + (len(modes) > 1))]  # fmt: skip
    pooled_gain = {}
    for key in keys:
        cells = []
        for m in modes:
            a = np.array([by[(s, m, key)] for s in seeds])
            b = np.array([by[(s, m, None)] for s in seeds])
            g = relative_difference(a, b)
            cells.append(f"{g[0]:+.1f} [{g[1]:+.1f}, {g[2]:+.1f}]")
        if len(modes) > 1:
            a = np.array([by[(s, m, key)] for m in modes for s in seeds])
            b = np.array([by[(s, m, None)] for m in modes for s in seeds])
            g = relative_difference(a, b)
            cells.append(f"{g[0]:+.1f} [{g[1]:+.1f}, {g[2]:+.1f}]")
        else:
            g = relative_difference(np.array([by[(s, modes[0], key)] for s in seeds]),
                                    np.array([by[(s, modes[0], None)] for s in seeds]))
        pooled_gain[key] = g[0]
        lines.append(f"| {_label(key, tuned)} | " + " | ".join(cells) + " |")
    best = max(keys, key=lambda k: pooled_gain[k])
    lines.append("")
    for m in modes:
        base = np.mean([by[(s, m, None)] for s in seeds])
        lines.append(f"reactive in {m}: {base:.2f} inspections per minute")
    lines.append(f"\nBest pooled: {_label(best, tuned)} ({pooled_gain[best]:+.1f} %).")
    print("\n".join(lines))
    write_report("track_planner_tuning", "Shipped planner: its settings, tuned on dev shifts",
                 "\n".join(lines))  # fmt: skip


if __name__ == "__main__":
    main()
