"""The paper's Table 2: DynamicVNS against GVNS from scratch (see forehand.sequencing.bench.dynamic).

python benchmarks/dynamic_table2.py [--pattern 'n20w*'] [--sequences 2] [--repeats 5]
"""

from __future__ import annotations

import argparse
import statistics

from _results import SHARED_TSPTW, parse_args, write_report

from forehand.sequencing.bench.dynamic import (
    build_sequences,
    format_table2,
    read_best_tours,
    row_ratios,
    run_table2,
)


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--set", default="Dumas")
    parser.add_argument("--patterns", default="n20w*,n60w*,n100w*,n200w*")
    parser.add_argument("--sequences", type=int, default=1)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--time-cap", type=float, default=5.0)
    args = parse_args(parser)
    tours = read_best_tours(SHARED_TSPTW / "best_known_tours" / f"{args.set}.txt")
    sections = []
    ratios: list[float] = []
    for pattern in args.patterns.split(","):
        files = sorted((SHARED_TSPTW / args.set).glob(pattern))
        instances = build_sequences(files, tours, args.sequences)
        rows = run_table2(instances, repeats=args.repeats, time_cap=args.time_cap)
        table = format_table2(rows)
        ratios.extend(row_ratios(rows).values())
        header = f"{args.set} {pattern}: {len(instances)} sequences x {args.repeats} repeats"
        print(header + "\n" + table)
        sections.append(f"{header}\n\n```\n{table}\n```")
    overall = (
        f"Over the {len(ratios)} rows: ratio (cycles 2-5) min {min(ratios):.1f}x, "
        f"mean {statistics.fmean(ratios):.1f}x, geometric mean "
        f"{statistics.geometric_mean(ratios):.1f}x."
    )
    print(overall)
    body = (
        "Mean seconds per 5-cycle sequence to reach every cycle's reference cost (best of "
        "three cold 30-start GVNS runs), per init strategy; a cycle not at its reference "
        "cost by the time cap counts the cap. DynamicVNS counts the repair of the previous "
        "plan. 'ratio' is over cycles 2-5 (where a previous plan exists), 'ratio all' over "
        "whole sequences; 'at ref' = the method's runs that ended at the reference cost in "
        "every cycle.\n\n" + "\n\n".join(sections) + "\n\n" + overall
    )
    # Dumas is where the warm-start settings were chosen; other sets are held out.
    name = "dynamic_table2" if args.set == "Dumas" else f"dynamic_table2_{args.set}"
    write_report(name, f"Table 2: DynamicVNS vs GVNS from scratch ({args.set})", body)


if __name__ == "__main__":
    main()
