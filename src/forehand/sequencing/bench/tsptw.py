"""``forehand bench tsptw``: solvers x seeds over benchmark instances, gaps to best-known.

Rows are appended to the CSV as they finish (flushed each time), so an interrupted run resumes
where it stopped with ``resume=True``; nothing already measured is redone or lost.
"""

from __future__ import annotations

import csv
import statistics
from collections.abc import Callable, Collection, Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path

from ..read import read
from ..result import Result

FIELDS = [
    "set",
    "instance",
    "n",
    "solver",
    "seed",
    "time_limit",
    "cost",
    "feasible",
    "best_known",
    "gap_pct",
    "runtime",
    "time_to_best_known",
]
SOLVERS = ("forehand", "pyvrp", "ortools", "exact")


@dataclass(frozen=True)
class BenchCase:
    path: Path
    set_name: str
    best_known: float | None


def best_known_table(csv_path: Path) -> dict[tuple[str, str], float]:
    """(set, instance file name) -> best-known cost, from shared/tsptw/best_known.csv."""
    with open(csv_path, newline="") as f:
        return {(r["set"], r["instance"]): float(r["best_known_cost"]) for r in csv.DictReader(f)}


def find_cases(
    folders: Sequence[Path], best_known: dict[tuple[str, str], float], pattern: str = "*"
) -> list[BenchCase]:
    """Instance files in ``folders`` (a set folder, or a parent of set folders)."""
    cases = []
    for folder in folders:
        folder = Path(folder)
        if folder.is_file():
            files = [folder]
        elif not folder.is_dir():
            raise FileNotFoundError(f"{folder}: no such instance folder")
        else:
            subdirs = sorted(
                p for p in folder.iterdir() if p.is_dir() and p.name != "best_known_tours"
            )
            roots = subdirs if subdirs else [folder]
            files = [f for root in roots for f in sorted(root.glob(pattern)) if f.is_file()]
        for f in files:
            if f.suffix in (".csv", ".md") or f.name.startswith("."):
                continue
            cases.append(BenchCase(f, f.parent.name, best_known.get((f.parent.name, f.name))))
    if not cases:
        raise FileNotFoundError(f"no instance files under {', '.join(map(str, folders))}")
    return cases


def solver_function(name: str) -> Callable[..., Result]:
    """The solve function of a solver name (peer solvers imported only when asked for)."""
    if name == "forehand":
        from ..params import GVNSParams
        from ..solve import solve

        def run(data, time_limit, seed, target):
            params = GVNSParams.anytime()
            return solve(data, time_limit=time_limit, seed=seed, params=params, target_cost=target)

        return run
    if name == "pyvrp":
        from ..peers.pyvrp_adapter import solve_pyvrp

        return lambda data, time_limit, seed, target: solve_pyvrp(
            data, time_limit=time_limit, seed=seed, target_cost=target
        )
    if name == "ortools":
        from ..peers.ortools_adapter import solve_ortools

        return lambda data, time_limit, seed, target: solve_ortools(
            data, time_limit=time_limit, seed=seed
        )
    if name == "exact":
        from ..exact import solve_exact

        return lambda data, time_limit, seed, target: solve_exact(data)
    raise ValueError(f"unknown solver {name!r}; choose from {', '.join(SOLVERS)}")


def _done_keys(output: Path) -> set[tuple[str, str, str, str, str]]:
    with open(output, newline="") as f:
        return {
            (r["set"], r["instance"], r["solver"], r["seed"], r["time_limit"])
            for r in csv.DictReader(f)
        }


def run_bench(
    cases: Sequence[BenchCase],
    solvers: Sequence[str],
    seeds: Sequence[int],
    time_limit: float,
    output: Path,
    resume: bool = False,
    stop_at_best_known: bool = False,
    progress: bool = True,
    early_stoppers: Collection[str] = ("forehand", "pyvrp"),
) -> list[dict]:
    """Run every (case, solver, seed) and append one CSV row each; returns all rows of the file.

    ``stop_at_best_known`` lets the solvers in ``early_stoppers`` stop once they reach the
    best-known cost (PyVRP on integer instances only; hits, gaps and times to it are what a
    whole run gives, since a run that reaches it can only tie it); every other run uses its
    whole time limit.
    """
    from tqdm import tqdm

    functions = {name: solver_function(name) for name in solvers}
    output = Path(output)
    if output.exists() and not resume:
        raise FileExistsError(
            f"{output} exists; pass --resume to continue it or choose another file"
        )
    done = _done_keys(output) if output.exists() else set()
    jobs = [
        (case, solver, seed)
        for case in cases
        for solver in solvers
        for seed in seeds
        if (case.set_name, case.path.name, solver, str(seed), f"{time_limit:g}") not in done
    ]
    output.parent.mkdir(parents=True, exist_ok=True)
    new_file = not output.exists()
    with open(output, "a", newline="") as f:
        writer = csv.DictWriter(f, FIELDS)
        if new_file:
            writer.writeheader()
        bar = tqdm(jobs, disable=not progress, unit="run", dynamic_ncols=True)
        data, data_path = None, None
        for case, solver, seed in bar:
            bar.set_description(f"{case.set_name}/{case.path.name} {solver}")
            if case.path != data_path:  # jobs come grouped by case: read each file once
                data, data_path = read(case.path), case.path
            # Best-known costs of real-valued sets are rounded to 4 decimals.
            stops = stop_at_best_known and solver in early_stoppers and case.best_known
            target = case.best_known + 5e-5 if stops else None
            result = functions[solver](data, time_limit, seed, target)
            writer.writerow(result_row(case, data.num_customers, solver, seed, time_limit, result))
            f.flush()
    with open(output, newline="") as f:
        return list(csv.DictReader(f))


def result_row(
    case: BenchCase, n: int, solver: str, seed: int, time_limit: float, result: Result
) -> dict:
    bk = case.best_known
    feasible = result.is_feasible()
    gap = (result.cost - bk) / bk * 100 if (bk and feasible) else ""
    if gap != "" and result.cost <= bk + 5e-5:
        gap = 0.0  # equal to 4 decimals, the precision of the table
    ttb = result.time_to_cost(bk) if (bk is not None and feasible) else None
    return {
        "set": case.set_name,
        "instance": case.path.name,
        "n": n,
        "solver": solver,
        "seed": seed,
        "time_limit": f"{time_limit:g}",
        "cost": f"{result.cost:.4f}",
        "feasible": int(feasible),
        "best_known": "" if bk is None else f"{bk:.4f}",
        "gap_pct": gap if gap == "" else f"{gap:.6f}",
        "runtime": f"{result.runtime:.4f}",
        "time_to_best_known": "" if ttb is None else f"{ttb:.6f}",
    }


@dataclass(frozen=True)
class Summary:
    set_name: str
    solver: str
    instances: int
    runs: int
    feasible_pct: float
    best_known_hits_pct: float
    mean_gap_pct: float
    max_gap_pct: float
    best_of_seeds_gap_pct: float
    median_time_to_best_known: float | None
    max_time_to_best_known: float | None
    mean_runtime: float


def summarise(rows: Iterable[dict]) -> list[Summary]:
    """Per set and solver. Gaps over feasible runs; hits = runs reaching best-known (+1e-4)."""
    groups: dict[tuple[str, str], list[dict]] = {}
    for r in rows:
        groups.setdefault((r["set"], r["solver"]), []).append(r)
    summaries = []
    for (set_name, solver), rs in sorted(groups.items()):
        gaps = [float(r["gap_pct"]) for r in rs if r["gap_pct"] != ""]
        hits = [r for r in rs if r["gap_pct"] != "" and float(r["gap_pct"]) <= 1e-4]
        per_instance: dict[str, list[float]] = {}
        for r in rs:
            if r["gap_pct"] != "":
                per_instance.setdefault(r["instance"], []).append(float(r["gap_pct"]))
        best = [min(g) for g in per_instance.values()]
        ttb = [float(r["time_to_best_known"]) for r in rs if r["time_to_best_known"] != ""]
        summaries.append(
            Summary(
                set_name,
                solver,
                len({r["instance"] for r in rs}),
                len(rs),
                100 * sum(int(r["feasible"]) for r in rs) / len(rs),
                100 * len(hits) / len(rs),
                statistics.fmean(gaps) if gaps else float("nan"),
                max(gaps) if gaps else float("nan"),
                statistics.fmean(best) if best else float("nan"),
                statistics.median(ttb) if ttb else None,
                max(ttb) if ttb else None,
                statistics.fmean(float(r["runtime"]) for r in rs),
            )
        )
    return summaries


def format_summary(summaries: Sequence[Summary]) -> str:
    header = (
        f"{'set':24s} {'solver':9s} {'inst':>4s} {'runs':>5s} {'feas%':>6s} {'bk-hit%':>7s} "
        f"{'mean gap%':>9s} {'max gap%':>8s} {'best-of-seeds%':>14s} {'med t-bk':>9s} "
        f"{'max t-bk':>9s} {'mean t':>7s}"
    )
    lines = [header, "-" * len(header)]
    fmt = lambda v: "-" if v is None else f"{v:.3f}"  # noqa: E731
    for s in summaries:
        lines.append(
            f"{s.set_name:24s} {s.solver:9s} {s.instances:4d} {s.runs:5d} {s.feasible_pct:6.1f} "
            f"{s.best_known_hits_pct:7.1f} {s.mean_gap_pct:9.4f} {s.max_gap_pct:8.4f} "
            f"{s.best_of_seeds_gap_pct:14.4f} {fmt(s.median_time_to_best_known):>9s} "
            f"{fmt(s.max_time_to_best_known):>9s} {s.mean_runtime:7.3f}"
        )
    return "\n".join(lines)


@dataclass(frozen=True)
class PairedComparison:
    """``solver`` against ``other`` on one set: runs paired by instance, seed and time limit,
    compared on cost at the limit (an infeasible run loses to a feasible one; two infeasible
    runs tie); ties within 5e-5, the precision of the best-known table."""

    set_name: str
    solver: str
    other: str
    wins: int
    ties: int
    losses: int


def paired_comparisons(rows: Iterable[dict], solver: str = "forehand") -> list[PairedComparison]:
    """Per set, ``solver`` against every other solver in ``rows`` (the same instance, seed and
    time limit)."""
    runs: dict[tuple[str, str, str, str], dict[str, dict]] = {}
    for r in rows:
        key = (r["set"], r["instance"], str(r["seed"]), str(r["time_limit"]))
        runs.setdefault(key, {})[r["solver"]] = r
    counts: dict[tuple[str, str], list[int]] = {}
    for (set_name, *_), by_solver in sorted(runs.items()):
        mine = by_solver.get(solver)
        if mine is None:
            continue
        for other, theirs in by_solver.items():
            if other == solver:
                continue
            tally = counts.setdefault((set_name, other), [0, 0, 0])
            tally[_compare(mine, theirs)] += 1
    return [PairedComparison(s, solver, o, *tally) for (s, o), tally in sorted(counts.items())]


def _compare(mine: dict, theirs: dict) -> int:
    """0 a win, 1 a tie, 2 a loss for ``mine``."""
    a, b = int(mine["feasible"]), int(theirs["feasible"])
    if a != b:
        return 0 if a else 2
    if not a:
        return 1
    x, y = float(mine["cost"]), float(theirs["cost"])
    return 1 if abs(x - y) <= 5e-5 else (0 if x < y else 2)


def format_paired(comparisons: Sequence[PairedComparison]) -> str:
    if not comparisons:
        return ""
    header = f"{'set':24s} {'solver':9s} {'against':9s} {'wins':>5s} {'ties':>5s} {'losses':>6s}"
    lines = [header, "-" * len(header)]
    for c in comparisons:
        lines.append(f"{c.set_name:24s} {c.solver:9s} {c.other:9s} {c.wins:5d} {c.ties:5d} "
                     f"{c.losses:6d}")  # fmt: skip
    return "\n".join(lines)
