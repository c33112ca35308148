"""``forehand solve``: solve one TSPTW instance and print the tour, cost and time."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

DEFAULT_INSTANCE = "n20w20.001.txt"  # Dumas, shipped in forehand/data; optimum 378


def add_parser(commands: argparse._SubParsersAction) -> None:
    p = commands.add_parser(
        "solve",
        help="solve a TSPTW instance file",
        description="Solve a TSPTW instance (LIB matrix, da Silva coordinates or forehand JSON). "
        "Without FILE, solves the shipped Dumas n20w20.001 instance.",
    )
    p.add_argument("file", nargs="?", type=Path, help="instance file (default: shipped example)")
    p.add_argument(
        "--time-limit",
        type=float,
        default=None,
        metavar="S",
        help="seconds; with a limit the multi-start runs until it (default: 30 starts)",
    )
    p.add_argument("--seed", type=int, default=0, metavar="N")
    p.add_argument(
        "--init",
        choices=("random", "due", "ready"),
        default=None,
        help="initial path of each construction (default: random)",
    )
    p.add_argument(
        "--solver", choices=("forehand", "pyvrp", "ortools", "exact"), default="forehand"
    )
    p.add_argument("--config", type=Path, default=None, help="TOML file with a [gvns] table")
    p.add_argument("--json", action="store_true", help="print the solution as JSON")
    p.add_argument("--output", type=Path, default=None, help="also write the solution JSON here")
    p.set_defaults(run=run)


def default_instance() -> Path:
    from importlib.resources import files

    return Path(str(files("forehand") / "data" / DEFAULT_INSTANCE))


def run(args: argparse.Namespace) -> int:
    import json

    from forehand.sequencing import GVNSParams, read
    from forehand.sequencing.bench.tsptw import solver_function

    path = args.file or default_instance()
    data = read(path)
    if args.solver == "forehand":
        from forehand.sequencing import solve

        if args.config:
            params = GVNSParams.from_toml(args.config)
        else:  # a time limit asks for the best tour in that time: anytime settings
            params = GVNSParams() if args.time_limit is None else GVNSParams.anytime()
        result = solve(
            data, time_limit=args.time_limit, seed=args.seed, params=params, init=args.init
        )
    else:
        result = solver_function(args.solver)(data, args.time_limit or 10.0, args.seed, None)
    if args.output:
        from forehand.sequencing.io_json import write_solution_json

        write_solution_json(result, args.output, data.name)
    if args.json:
        from forehand.sequencing.io_json import solution_dict

        json.dump(solution_dict(result, data.name), sys.stdout, indent=2)
        print()
    else:
        print(f"instance  {path}  ({data.num_customers} customers)")
        print(f"tour      {' '.join(map(str, result.tour))}")
        print(f"cost      {result.cost:.10g}")
        print(f"feasible  {result.is_feasible()}")
        if not result.is_feasible():
            late = ", ".join(f"{v}: +{t:g}" for v, t in result.plan.late_nodes.items())
            print(f"late      total {result.plan.total_lateness:g} ({late})")
        starts = f"{result.num_starts} starts, " if result.solver.startswith("forehand") else ""
        print(f"time      {result.runtime:.3f} s ({starts}{result.solver})")
        if result.load_seconds >= 0.05:
            print(f"load      {result.load_seconds:.3f} s (the search kernels, before the search)")
    return 0 if result.is_feasible() else 1
