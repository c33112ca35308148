"""``forehand bench tsptw|dynamic|collab``: the sequencer's benchmark protocols and the
collaboration benchmark (forehand.hrc.bench.collab)."""

from __future__ import annotations

import argparse
from pathlib import Path


def _shared_tsptw() -> Path:
    """shared/tsptw beside the repository, the usual place of the benchmark sets."""
    return Path(__file__).resolve().parents[4] / "shared" / "tsptw"


def _ints(text: str) -> list[int]:
    return [int(v) for v in text.split(",") if v]


def add_parser(commands: argparse._SubParsersAction) -> None:
    p = commands.add_parser("bench", help="run benchmark protocols")
    kinds = p.add_subparsers(dest="bench", metavar="KIND", required=True)

    t = kinds.add_parser("tsptw", help="solvers x seeds over instance folders, gaps to best-known")
    t.add_argument(
        "folders",
        nargs="*",
        type=Path,
        help="instance folders or files (default: every set in shared/tsptw)",
    )
    t.add_argument(
        "--solvers", default="forehand", help="comma list of forehand,pyvrp,ortools,exact"
    )
    t.add_argument("--seeds", type=_ints, default=[0], help="comma list, e.g. 0,1,2")
    t.add_argument(
        "--time-limit", type=float, default=10.0, metavar="S", help="per instance and run"
    )
    t.add_argument("--pattern", default="*", help="glob of instance files inside each set folder")
    t.add_argument(
        "--best-known", type=Path, default=None, help="CSV (default: shared/tsptw/best_known.csv)"
    )
    t.add_argument("--output", type=Path, default=Path("bench-tsptw.csv"))
    t.add_argument("--resume", action="store_true", help="continue an interrupted run in --output")
    t.add_argument(
        "--stop-at-best-known",
        action="store_true",
        help="let forehand and PyVRP (integer instances) stop at the best-known cost",
    )
    t.set_defaults(run=run_tsptw)

    d = kinds.add_parser("dynamic", help="the paper's Table 2: DynamicVNS vs GVNS from scratch")
    d.add_argument("--set", default="Dumas", help="set folder in shared/tsptw (default: Dumas)")
    d.add_argument("--pattern", default="n20w*", help="instance glob (default: n20w*)")
    d.add_argument("--sequences", type=int, default=2, help="sequences per instance")
    d.add_argument("--repeats", type=int, default=5)
    d.add_argument("--time-cap", type=float, default=5.0, help="seconds per cycle at most")
    d.add_argument("--tsptw-dir", type=Path, default=None, help="default: shared/tsptw")
    d.set_defaults(run=run_dynamic)

    c = kinds.add_parser(
        "collab",
        help="planners on paired shifts of a person with a routine, with references and intervals",
        description="Every planner runs the same shifts (person, routine, workcell, units); "
        "differences against reactive get bootstrap 95 % intervals. Rows per seed and planner "
        "go to --json as they finish (resume an interrupted run with --resume).",
    )
    c.add_argument("--workcell", type=Path, default=None, metavar="TOML",
                   help="one workcell for every shift (default: the layout family, drawn per seed)")
    c.add_argument("--routines", type=Path, default=None, metavar="TOML",
                   help="the routines people follow ([[routines]] tables; default: built-in)")
    c.add_argument("--split", choices=("dev", "heldout"), default=None,
                   help="dev seeds tune, heldout seeds report (default: dev; heldout with "
                   "--sweep, a map being a report)")
    c.add_argument("--seeds", default=None, metavar="A-B",
                   help="explicit seeds (A-B or a comma list), overriding the split's")
    c.add_argument("--episodes", type=int, default=100, metavar="N", help="shifts (default 100)")
    c.add_argument("--units", type=int, default=8, metavar="N",
                   help="the fixed workload: units of work per shift (default 8)")
    c.add_argument("--seconds", type=float, default=300.0, metavar="S",
                   help="a shift ends unfinished after S seconds (default 300)")
    c.add_argument("--forecaster", default="track", metavar="NAME",
                   help="what a bare 'proactive' in --planners plans on: track (the shipped "
                   "track forecaster), video (the shipped video forecaster on the shift's "
                   "frames), routine, knowable, perfect, constant-velocity, or a checkpoint .pt "
                   "of either forecaster (default track)")
    c.add_argument("--planners", default=",".join(_default_planners()), metavar="LIST",
                   help="comma list of static, reactive, gate-first, priority:RULE[+Ns], "
                   "proactive[:FORECAST] (default: %(default)s)")
    c.add_argument("--deviation", default="0.1", metavar="RATES",
                   help="the person's deviation rate, or a comma list to sweep (default 0.1)")
    c.add_argument("--safety", default=None, metavar="MODE",
                   help="safety mode: pfl, ssm or strict (default: the workcell's [safety] mode)")
    c.add_argument("--sweep", action="append", default=[], metavar="AXIS=V1,V2",
                   help="a map over the cell family: every combination of the axes' values is a "
                   "cell (repeat for more axes): safety (pfl,ssm,strict), spacing (m between "
                   "workpieces), speed (the person's pace), service (factor on service times), "
                   "order (adjacent,spread,assigned), workpieces (count), deviation")
    c.add_argument("--references", default="clairvoyant,ghost,noise-floor", metavar="LIST",
                   help="comma list of the references run beside the planners: clairvoyant "
                   "(a rollout on the true shift: the room), ghost (no safety: an upper "
                   "reference, not a policy), noise-floor (best of 5 reseeded runs of the "
                   "shipped planner), or none (default: %(default)s)")
    c.add_argument("--no-hindsight", action="store_true",
                   help=argparse.SUPPRESS)  # deprecated: --references none
    c.add_argument("--workers", type=int, default=2,
                   help="processes (default 2; with --executor ray and no --ray-address: the "
                   "local Ray's CPUs)")
    c.add_argument("--executor", choices=("local", "ray"), default="local",
                   help="where the shifts run: local processes (default) or Ray tasks "
                   "(pip install 'forehand[ray]')")
    c.add_argument("--ray-address", default=None, metavar="ADDR",
                   help="with --executor ray: an existing cluster (HOST:PORT, ray://HOST:PORT or "
                   "auto; default: a local Ray for the run)")
    c.add_argument("--json", type=Path, default=Path("bench-collab.json"), metavar="FILE")
    c.add_argument("--resume", action="store_true", help="continue an interrupted run in --json")
    c.add_argument("--overwrite", action="store_true",
                   help="replace an existing --json (and --plot) instead of refusing")
    c.add_argument("--plot", type=Path, default=None, metavar="PNG",
                   help="with several deviation rates: throughput gain over reactive per rate; "
                   "with --sweep: a heat map of the per-cell numbers")
    c.set_defaults(run=run_collab)


def _default_planners() -> tuple[str, ...]:
    # forehand.hrc.bench.collab.DEFAULT_PLANNERS, written out: importing it would import numpy
    # and the simulator, and `forehand --help` must start at once (a test keeps them equal)
    return ("static", "reactive", "gate-first", "proactive:track", "proactive:constant-velocity",
            "proactive:routine", "proactive:knowable", "proactive:perfect")  # fmt: skip


def _seed_list(text: str) -> tuple[int, ...]:
    seeds: list[int] = []
    for part in text.split(","):
        part = part.strip()
        if not part:
            continue
        low, dash, high = part.partition("-")
        try:
            if dash:
                a, b = int(low), int(high)
                if b < a:
                    raise ValueError
                seeds += range(a, b + 1)
            else:
                seeds.append(int(part))
        except ValueError:
            raise ValueError(f"--seeds: {part!r} is not a seed or a range A-B (A <= B)") from None
    if not seeds:
        raise ValueError("--seeds: no seeds given")
    return tuple(seeds)


def _sweep_sections(args: argparse.Namespace, base, rates: list[float]):
    """With ``--sweep``: (the cells' sections, the document's ``sweep`` field) after every
    cell's workcells were built; several ``--deviation`` rates join as the deviation axis."""
    if not args.sweep:
        return None
    from forehand.hrc.bench.collab import with_deviation
    from forehand.hrc.bench.sweep import check_cells, parse_axis, sweep_record, sweep_sections

    axes = [parse_axis(text) for text in args.sweep]
    if len(rates) > 1:
        if any(name == "deviation" for name, _ in axes):
            raise ValueError("--deviation: several rates and --sweep deviation=...: give one")
        axes.append(("deviation", tuple(rates)))
    elif rates:
        base = with_deviation(base, rates[0])
    sections = sweep_sections(base, axes)
    check_cells(sections)
    return sections, {"sweep": sweep_record(axes)}


def run_tsptw(args: argparse.Namespace) -> int:
    from forehand.sequencing.bench.tsptw import (
        best_known_table,
        find_cases,
        format_paired,
        format_summary,
        paired_comparisons,
        run_bench,
        summarise,
    )

    root = _shared_tsptw()
    best_known = best_known_table(args.best_known or root / "best_known.csv")
    cases = find_cases(args.folders or [root], best_known, args.pattern)
    solvers = [s for s in args.solvers.split(",") if s]
    rows = run_bench(
        cases,
        solvers,
        args.seeds,
        args.time_limit,
        args.output,
        resume=args.resume,
        stop_at_best_known=args.stop_at_best_known,
    )
    print(format_summary(summarise(rows)))
    paired = format_paired(paired_comparisons(rows, solvers[0]))
    if paired:  # several solvers: each against the first, run for run
        print("\ncost at the limit, paired by instance and seed:")
        print(paired)
    print(f"rows written to {args.output}")
    return 0


def run_dynamic(args: argparse.Namespace) -> int:
    from forehand.sequencing.bench.dynamic import (
        build_sequences,
        format_table2,
        read_best_tours,
        run_table2,
    )

    root = args.tsptw_dir or _shared_tsptw()
    files = sorted((root / args.set).glob(args.pattern))
    if not files:
        raise FileNotFoundError(f"no instances match {root / args.set / args.pattern}")
    tours = read_best_tours(root / "best_known_tours" / f"{args.set}.txt")
    instances = build_sequences(files, tours, args.sequences)
    rows = run_table2(instances, repeats=args.repeats, time_cap=args.time_cap)
    print(
        f"{len(instances)} sequences from {len(files)} {args.set} instances, {args.repeats} repeats"
    )
    print(format_table2(rows))
    return 0



def run_collab(args: argparse.Namespace) -> int:
    import sys

    from tqdm.auto import tqdm

    from forehand.hrc.bench.collab import (
        BenchSettings,
        format_summary,
        run_to_file,
        section_results,
        with_deviation,
    )
    from forehand.hrc.cell.workcell import Workcell
    from forehand.hrc.runtime.specs import FORECASTS, is_track_forecaster, is_video_forecaster
    from forehand.hrc.scenario.shift import ShiftConfig
    from forehand.hrc.scenario.splits import split_seeds

    if args.safety is not None:
        from forehand.hrc.cell.safety_mode import parse_mode

        parse_mode(args.safety)  # a bad mode: an error naming the flag, nothing written
    if args.forecaster.endswith(".pt") and not Path(args.forecaster).is_file():
        raise FileNotFoundError(f"--forecaster: {args.forecaster}: checkpoint not found")
    known = (args.forecaster in FORECASTS or is_video_forecaster(args.forecaster)
             or is_track_forecaster(args.forecaster))  # fmt: skip
    if not known:
        raise ValueError(
            f"--forecaster: unknown {args.forecaster!r}; known: track, video, "
            f"{', '.join(FORECASTS)} or a checkpoint .pt"
        )
    planners = tuple(
        f"proactive:{args.forecaster}" if p.strip() == "proactive" else p.strip()
        for p in args.planners.split(",") if p.strip()
    )  # fmt: skip
    if args.episodes < 1:
        raise ValueError(f"--episodes must be at least 1, got {args.episodes}")
    from forehand.hrc.bench.references import parse_references

    references = parse_references(args.references)
    if args.no_hindsight:  # the best-of-14 hindsight is gone; its flag skips every reference
        print("forehand bench: --no-hindsight is deprecated; use --references none",
              file=sys.stderr)  # fmt: skip
        references = ()
    split = args.split or ("heldout" if args.sweep else "dev")
    seeds = _seed_list(args.seeds) if args.seeds else split_seeds(split, args.episodes)
    try:
        rates = [float(v) for v in args.deviation.split(",") if v.strip()]
    except ValueError:
        raise ValueError(f"--deviation: {args.deviation!r} is not a comma list of rates") from None
    workcell = Workcell.from_toml(args.workcell) if args.workcell else None
    routines = None
    if args.routines:
        from forehand.hrc.sim.routine import RoutineBook

        names = None if workcell is None else tuple(w.name for w in workcell.workpieces)
        routines = RoutineBook.from_toml(args.routines, names)
    shift = ShiftConfig(units=args.units, max_seconds=args.seconds)
    base = BenchSettings(seeds=seeds, planners=planners, shift=shift, workcell=workcell,
                         references=references, routines=routines,
                         safety_mode=args.safety)  # fmt: skip
    sections = {f"deviation={r:g}": with_deviation(base, r) for r in rates}
    sweep = _sweep_sections(args, base, rates)
    extra = {}
    if sweep is not None:
        sections, extra = sweep
    if args.resume and args.overwrite:
        raise ValueError("--resume and --overwrite: choose one")
    if args.json.exists() and not (args.resume or args.overwrite):  # before a Ray is started
        raise FileExistsError(f"{args.json} exists; pass --resume to continue it, --overwrite "
                              "to replace it, or choose another file")  # fmt: skip
    if args.plot is not None and args.plot.exists() and not args.overwrite:
        raise FileExistsError(f"--plot {args.plot} exists; pass --overwrite to replace it or "
                              "choose another file")  # fmt: skip
    from forehand.hrc.bench.executors import make_executor

    executor = make_executor(args.executor, workers=args.workers, address=args.ray_address)
    if args.executor == "ray":
        executor.connect()  # a cluster that does not answer fails now, before the file is made
    total = len(seeds) * len(sections)
    bar = tqdm(total=total, desc="shifts", unit="shift", file=sys.stderr)

    def progress(section: str, result) -> None:
        bar.update(1)
        bar.set_postfix_str(f"{section} seed {result.seed} ({result.layout})")

    from forehand.hrc.bench.collab import ShiftsLost

    try:
        document = run_to_file(sections, args.json, workers=args.workers, resume=args.resume,
                               progress=progress, executor=executor, overwrite=args.overwrite,
                               extra=extra)  # fmt: skip
    except ShiftsLost as error:
        bar.close()
        print(f"forehand bench: error: {error}", file=sys.stderr)
        return 3
    bar.close()
    for name, section in document["sections"].items():
        print(f"## {name}: {len(section['seeds'])} shifts, seeds {section['seeds'][0]}..{section['seeds'][-1]}")
        print(format_summary(section_results(section)))
        print()
    if sweep is not None:
        from forehand.hrc.bench.sweep import format_map

        print(format_map(document))
        print()
    if args.plot is not None:
        from forehand.hrc.reports.collab_plots import plot_deviation_sweep, plot_sweep_map

        if sweep is not None:
            plot_sweep_map(document, args.plot)
        else:
            plot_deviation_sweep(document, args.plot)
        print(f"plot written to {args.plot}")
    print(f"rows written to {args.json}")
    return 0
