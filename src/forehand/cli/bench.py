"""``forehand bench tsptw|dynamic``: the benchmark protocols of forehand.sequencing.bench."""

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
        help="let forehand stop once it reaches the best-known cost",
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


def run_tsptw(args: argparse.Namespace) -> int:
    from forehand.sequencing.bench.tsptw import (
        best_known_table,
        find_cases,
        format_summary,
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
