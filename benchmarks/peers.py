"""forehand against PyVRP 0.14 and OR-Tools on the same instances, same time limit, one run.

    python benchmarks/peers.py [--time-limit 10]

Instances: 29, spread over the sets (every size and window class of Dumas and Gendreau, plus
Ohlmann-Thomas, Solomon-Potvin-Bengio, da Silva-Urrutia and AFG). Every solver gets the full
time limit (no early stop), so times to the best-known cost come from each solver's own
improvement history.
"""

from __future__ import annotations

import argparse

from _results import RESULTS, SHARED_TSPTW, parse_args, write_report

from forehand.sequencing.bench.tsptw import (
    best_known_table,
    find_cases,
    format_summary,
    run_bench,
    summarise,
)

INSTANCES = [
    "Dumas/n20w20.001.txt",
    "Dumas/n40w20.001.txt",
    "Dumas/n60w40.001.txt",
    "Dumas/n80w60.002.txt",
    "Dumas/n100w40.002.txt",
    "Dumas/n150w60.001.txt",
    "Dumas/n200w40.002.txt",
    "Dumas/n20w100.001.txt",
    "Dumas/n60w100.001.txt",
    "GendreauDumasExtended/n20w120.001.txt",
    "GendreauDumasExtended/n60w160.001.txt",
    "GendreauDumasExtended/n100w140.001.txt",
    "GendreauDumasExtended/n80w200.001.txt",
    "OhlmannThomas/n150w120.001.txt",
    "OhlmannThomas/n200w120.001.txt",
    "OhlmannThomas/n200w140.002.txt",
    "SolomonPotvinBengio/rc_201.1.txt",
    "SolomonPotvinBengio/rc_204.1.txt",
    "SolomonPotvinBengio/rc_206.3.txt",
    "SolomonPotvinBengio/rc_208.1.txt",
    "DaSilvaUrrutia/n200w100.001.txt",
    "DaSilvaUrrutia/n200w500.001.txt",
    "DaSilvaUrrutia/n300w200.002.txt",
    "DaSilvaUrrutia/n400w300.003.txt",
    "AFG/rbg016a.tw",
    "AFG/rbg027a.tw",
    "AFG/rbg041a.tw",
    "AFG/rbg050a.tw",
    "AFG/rbg092a.tw",
]


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--time-limit", type=float, default=10.0)
    parser.add_argument("--solvers", default="forehand,pyvrp,ortools")
    parser.add_argument("--resume", action="store_true")
    args = parse_args(parser)
    best_known = best_known_table(SHARED_TSPTW / "best_known.csv")
    cases = []
    for name in INSTANCES:
        path = SHARED_TSPTW / name
        if not path.exists():
            raise FileNotFoundError(f"{path}: listed benchmark instance is missing")
        cases += find_cases([path], best_known)
    output = RESULTS / "peers.csv"
    rows = run_bench(
        cases, args.solvers.split(","), [0], args.time_limit, output, resume=args.resume
    )
    for r in rows:
        r["set"] = "all 29"
    table = format_summary(summarise(rows))
    print(table)
    body = (
        f"{len(cases)} instances, {args.time_limit:g} s per solver and instance, seed 0, "
        "no early stop. feas% = runs with a feasible tour; gaps over feasible runs; "
        "t-bk = seconds to reach the best-known cost.\n\n```\n" + table + "\n```"
    )
    write_report("peers", "forehand vs PyVRP vs OR-Tools", body)


if __name__ == "__main__":
    main()
