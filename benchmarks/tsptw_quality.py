"""Solution quality on every TSPTW set in shared/tsptw (the issue's protocol).

    python benchmarks/tsptw_quality.py                      # all sets, protocol defaults
    python benchmarks/tsptw_quality.py --sets Dumas --seeds 0,1,2 --resume

Protocol: Dumas and Gendreau 10 s per run, Ohlmann-Thomas, Solomon-Potvin-Bengio and
da Silva-Urrutia 30 s, the extra sets (AFG, Solomon-Pesant, Langevin) 10 s; seeds 0,1,2.
forehand stops a run early once it reaches the best-known cost (it cannot do better than
"hit", so hits and gaps are those of a full-length run; runtimes are then time to target).
Each set's rows go to results/tsptw_<set>.csv (resumable); the summary to results/tsptw_quality.md.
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

PROTOCOL = {
    "Dumas": 10.0,
    "GendreauDumasExtended": 10.0,
    "OhlmannThomas": 30.0,
    "SolomonPotvinBengio": 30.0,
    "DaSilvaUrrutia": 30.0,
    "AFG": 10.0,
    "SolomonPesant": 10.0,
    "Langevin": 10.0,
}


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--sets", default=",".join(PROTOCOL))
    parser.add_argument("--seeds", default="0,1,2")
    parser.add_argument("--time-limit", type=float, default=None, help="override the protocol")
    parser.add_argument("--resume", action="store_true")
    parser.add_argument("--summary-only", action="store_true", help="summarise existing CSVs")
    args = parse_args(parser)
    best_known = best_known_table(SHARED_TSPTW / "best_known.csv")
    seeds = [int(s) for s in args.seeds.split(",")]
    rows = []
    for set_name in args.sets.split(","):
        output = RESULTS / f"tsptw_{set_name}.csv"
        limit = args.time_limit or PROTOCOL[set_name]
        if args.summary_only:
            import csv

            with open(output, newline="") as f:
                rows += list(csv.DictReader(f))
            continue
        cases = find_cases([SHARED_TSPTW / set_name], best_known)
        rows += run_bench(
            cases, ["forehand"], seeds, limit, output, resume=args.resume, stop_at_best_known=True
        )
    table = format_summary(summarise(rows))
    print(table)
    limits = ", ".join(f"{k} {v:g} s" for k, v in PROTOCOL.items())
    seeds_used: dict[str, set[str]] = {}
    for r in rows:
        seeds_used.setdefault(r["set"], set()).add(r["seed"])
    seed_text = "; ".join(f"{k}: {','.join(sorted(v))}" for k, v in sorted(seeds_used.items()))
    body = (
        "forehand GVNS (GVNSParams.anytime()), time limit per run: "
        + limits
        + f".\nSeeds per set: {seed_text}.\n"
        "Runs stop at the best-known cost (hits/gaps as for full-length runs). Gaps in %; "
        "'mean gap' is the mean over runs (mean-of-seeds), 'best-of-seeds' the mean over "
        "instances of the best seed; t-bk = seconds to reach the best-known cost.\n\n"
        "```\n" + table + "\n```"
    )
    write_report("tsptw_quality", "TSPTW solution quality, all sets", body)


if __name__ == "__main__":
    main()
