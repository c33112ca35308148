"""forehand against PyVRP 0.14 on every shared set, one time limit, with the sequencer's targets.

    python benchmarks/tsptw_vs_pyvrp.py --time-limit 5      # -> results/tsptw_vs_pyvrp_5s.md
    python benchmarks/tsptw_vs_pyvrp.py --time-limit 10     # (run both: one process each)

``forehand bench tsptw --solvers forehand,pyvrp --seeds 0`` over all 507 instances, forehand
stopping at the best-known cost (its hits, gaps at the limit and times to the best-known cost
are those of a full run) and PyVRP always running its whole limit (its times to the best-known
cost come from its own improvement log).
Per set the targets are checked: forehand's hits >= PyVRP's, mean gap <= PyVRP's, median time
to the best-known cost <= 0.5x PyVRP's (over the runs that reach it, and over the instances
both reach, which does not favour the solver that reaches fewer). ``--resume`` continues an
interrupted run from its CSV; ``--part`` lets a second process run other sets into its own CSV,
and ``--report-only`` summarises every part together.
"""

from __future__ import annotations

import argparse
import csv
import statistics

from _results import RESULTS, SHARED_TSPTW, parse_args, provenance, write_report

from forehand.sequencing.bench.tsptw import (
    best_known_table,
    find_cases,
    format_paired,
    format_summary,
    paired_comparisons,
    run_bench,
    summarise,
)

SOLVERS = ("forehand", "pyvrp")


def target_table(rows: list[dict]) -> tuple[str, int, int]:
    """Per set: the three targets, each 'met' or 'MISSED' with both numbers; (table, sets
    meeting all three, sets)."""
    by_set = {(s.set_name, s.solver): s for s in summarise(rows)}
    header = (
        f"{'set':24s} {'hits f/p %':>13s} {'mean gap f/p %':>17s} {'med t-bk f/p s':>15s} "
        f"{'both-hit t-bk f/p s':>20s} {'ratio':>6s}  all met"
    )
    lines = [header, "-" * len(header)]
    met_all = 0
    sets = sorted({name for name, _ in by_set if all((name, s) in by_set for s in SOLVERS)})
    for name in sets:
        f, p = by_set[(name, "forehand")], by_set[(name, "pyvrp")]
        both = _both_hit_times(rows, name)
        f_t = statistics.median(t for t, _ in both) if both else None
        p_t = statistics.median(t for _, t in both) if both else None
        ratio = f_t / p_t if (f_t is not None and p_t) else None
        hits_ok = f.best_known_hits_pct >= p.best_known_hits_pct
        gap_ok = f.mean_gap_pct <= p.mean_gap_pct + 1e-9
        time_ok = ratio is not None and ratio <= 0.5
        ok = hits_ok and gap_ok and time_ok
        met_all += ok
        lines.append(
            f"{name:24s} {f.best_known_hits_pct:6.1f}/{p.best_known_hits_pct:5.1f} "
            f"{f.mean_gap_pct:8.4f}/{p.mean_gap_pct:7.4f} "
            f"{_fmt(f.median_time_to_best_known)}/{_fmt(p.median_time_to_best_known)} "
            f"{_fmt(f_t, 9)}/{_fmt(p_t, 9)} {_fmt(ratio, 5, 2)}  "
            f"{'yes' if ok else 'NO'} ({_mark(hits_ok)} hits, {_mark(gap_ok)} gap, "
            f"{_mark(time_ok)} time)"
        )
    return "\n".join(lines), met_all, len(sets)


def _both_hit_times(rows: list[dict], set_name: str) -> list[tuple[float, float]]:
    """(forehand, PyVRP) seconds to the best-known cost on the runs where both reach it."""
    runs: dict[tuple[str, str], dict[str, float]] = {}
    for r in rows:
        if r["set"] == set_name and r["time_to_best_known"] != "":
            runs.setdefault((r["instance"], r["seed"]), {})[r["solver"]] = float(
                r["time_to_best_known"]
            )
    return [(v["forehand"], v["pyvrp"]) for v in runs.values() if len(v) == 2]


def _fmt(value: float | None, width: int = 7, digits: int = 3) -> str:
    return f"{'-':>{width}s}" if value is None else f"{value:{width}.{digits}f}"


def _mark(ok: bool) -> str:
    return "met" if ok else "MISSED"


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--time-limit", type=float, default=5.0)
    parser.add_argument("--seeds", default="0")
    parser.add_argument("--resume", action="store_true")
    parser.add_argument("--sets", default="", help="comma list, in the order to run them")
    parser.add_argument(
        "--part", default="", help="run into tsptw_vs_pyvrp_<limit>s_<part>.csv (another process)"
    )
    parser.add_argument(
        "--report-only",
        action="store_true",
        help="summarise the run's CSVs (every part) as they are, without new runs",
    )
    parser.add_argument("--made-by", default="", help="with --report-only: the runs' commits")
    args = parse_args(parser)
    meta = provenance()
    best_known = best_known_table(SHARED_TSPTW / "best_known.csv")
    folders = [SHARED_TSPTW / name for name in args.sets.split(",") if name] or [SHARED_TSPTW]
    cases = find_cases(folders, best_known)
    seeds = [int(s) for s in args.seeds.split(",")]
    label = f"{args.time_limit:g}s"
    output = RESULTS / f"tsptw_vs_pyvrp_{label}{'_' + args.part if args.part else ''}.csv"
    if args.report_only:
        rows = []
        for path in sorted(RESULTS.glob(f"tsptw_vs_pyvrp_{label}*.csv")):
            with open(path, newline="") as f:
                rows += list(csv.DictReader(f))
        unique = {(r["set"], r["instance"], r["solver"], r["seed"]): r for r in reversed(rows)}
        rows = list(reversed(unique.values()))  # a run in two parts counts once (the first)
    else:
        rows = run_bench(
            cases, SOLVERS, seeds, args.time_limit, output, resume=args.resume,
            stop_at_best_known=True, early_stoppers=("forehand",),
        )  # fmt: skip
    done = {(r["set"], r["instance"]) for r in rows}
    coverage = f"{len(done)} of {len(cases)} instances run"
    summary = format_summary(summarise(rows))
    paired = format_paired(paired_comparisons(rows, "forehand"))
    targets, met, sets = target_table(rows)
    print(summary + "\n\n" + paired + "\n\n" + targets)
    made_by = f"Runs made at commit {args.made_by}; this summary written later.\n\n"
    body = ("" if not args.made_by else made_by) + (
        f"{coverage} ({', '.join(sorted({c.set_name for c in cases}))}), "
        f"{args.time_limit:g} s per solver and run, "
        f"seeds {args.seeds}; forehand stops at the best-known cost, PyVRP runs its whole "
        "limit. t-bk = seconds to the best-known cost over the runs that reach it; "
        "'both-hit' = medians over the runs where both reach it, 'ratio' forehand / PyVRP "
        "of those (target <= 0.5).\n\n"
        f"```\n{summary}\n```\n\nCost at the limit, paired by instance and seed:\n\n"
        f"```\n{paired}\n```\n\nThe sequencer's targets per set ({met} of {sets} sets meet "
        f"all three):\n\n```\n{targets}\n```"
    )
    write_report(
        f"tsptw_vs_pyvrp_{label}",
        f"forehand vs PyVRP on every shared set, {args.time_limit:g} s",
        body,
        meta=meta,
    )


if __name__ == "__main__":
    main()
