"""The benchmark protocols behind `forehand bench`: CSV rows, resume, summaries, Table 2."""

import csv
from pathlib import Path

import pytest

from forehand.sequencing.bench.dynamic import (
    DynamicRow,
    build_sequences,
    format_table2,
    ratio_interval,
    read_best_tours,
    row_ratios,
    run_table2,
)
from forehand.sequencing.bench.tsptw import (
    best_known_table,
    find_cases,
    format_paired,
    format_summary,
    paired_comparisons,
    run_bench,
    summarise,
)

SHARED = Path(__file__).resolve().parents[3] / "shared" / "tsptw"


@pytest.fixture()
def cases():
    best = best_known_table(SHARED / "best_known.csv")
    return find_cases([SHARED / "Dumas"], best, pattern="n20w20.00[12].txt")


def test_find_cases_attaches_best_known(cases):
    """Cases carry their set name and best-known cost from best_known.csv."""
    assert [(c.set_name, c.path.name, c.best_known) for c in cases] == [
        ("Dumas", "n20w20.001.txt", 378.0),
        ("Dumas", "n20w20.002.txt", 286.0),
    ]


def test_stop_at_best_known_stops_the_solvers_it_names(tmp_path, cases):
    """With the early stop PyVRP returns once it has the best-known cost, well inside its
    limit; left out of ``early_stoppers`` it runs the whole limit, at the same cost."""
    pytest.importorskip("pyvrp")
    one = cases[:1]
    stopped = run_bench(one, ["pyvrp"], [0], 2.0, tmp_path / "a.csv", stop_at_best_known=True,
                        progress=False)  # fmt: skip
    full = run_bench(one, ["pyvrp"], [0], 2.0, tmp_path / "b.csv", stop_at_best_known=True,
                     early_stoppers=("forehand",), progress=False)  # fmt: skip
    assert float(stopped[0]["runtime"]) < 1.0 <= 2.0 <= float(full[0]["runtime"])
    assert stopped[0]["cost"] == full[0]["cost"] == "378.0000"


def test_run_bench_writes_rows_and_resumes(tmp_path, cases):
    """One row per run; a resumed run adds only the missing seeds; overwriting is refused."""
    out = tmp_path / "bench.csv"
    rows = run_bench(cases, ["forehand"], [0], 1.0, out, stop_at_best_known=True, progress=False)
    assert len(rows) == 2
    assert all(float(r["gap_pct"]) == 0.0 and r["feasible"] == "1" for r in rows)
    with pytest.raises(FileExistsError, match="--resume"):
        run_bench(cases, ["forehand"], [0], 1.0, out, progress=False)
    rows = run_bench(
        cases, ["forehand"], [0, 1], 1.0, out, resume=True, stop_at_best_known=True, progress=False
    )
    assert sorted((r["instance"], r["seed"]) for r in rows) == [
        ("n20w20.001.txt", "0"),
        ("n20w20.001.txt", "1"),
        ("n20w20.002.txt", "0"),
        ("n20w20.002.txt", "1"),
    ]
    with open(out, newline="") as f:
        assert len(list(csv.DictReader(f))) == 4


def test_summary_counts_hits_and_gaps():
    """Hits, gaps and best-of-seeds come out of the rows as defined."""
    rows = [
        {
            "set": "S",
            "solver": "x",
            "instance": "a",
            "feasible": "1",
            "gap_pct": "0.0",
            "time_to_best_known": "0.5",
            "runtime": "1",
        },
        {
            "set": "S",
            "solver": "x",
            "instance": "a",
            "feasible": "1",
            "gap_pct": "1.0",
            "time_to_best_known": "",
            "runtime": "2",
        },
        {
            "set": "S",
            "solver": "x",
            "instance": "b",
            "feasible": "0",
            "gap_pct": "",
            "time_to_best_known": "",
            "runtime": "3",
        },
    ]
    (s,) = summarise(rows)
    assert (s.instances, s.runs) == (2, 3)
    assert s.feasible_pct == pytest.approx(200 / 3)
    assert s.best_known_hits_pct == pytest.approx(100 / 3)
    assert s.mean_gap_pct == pytest.approx(0.5)
    assert s.max_gap_pct == 1.0
    assert s.best_of_seeds_gap_pct == 0.0
    assert s.median_time_to_best_known == 0.5
    assert "S" in format_summary([s])


def test_unknown_solver_is_refused(tmp_path, cases):
    """An unknown solver name is an error listing the known ones."""
    with pytest.raises(ValueError, match="forehand, pyvrp, ortools, exact"):
        run_bench(cases, ["gurobi"], [0], 1.0, tmp_path / "x.csv", progress=False)


def test_missing_folder_is_an_error():
    """A folder that does not exist is reported by name."""
    with pytest.raises(FileNotFoundError, match="no-such-set"):
        find_cases([SHARED / "no-such-set"], {})


def test_table2_protocol_reaches_reference_costs():
    """Both methods end at each cycle's reference cost on a small Dumas sequence."""
    tours = read_best_tours(SHARED / "best_known_tours" / "Dumas.txt")
    instances = build_sequences([SHARED / "Dumas" / "n20w40.002.txt"], tours, 1)
    rows = run_table2(instances, repeats=1, time_cap=2.0, inits=("ready",), progress=False)
    assert {r.method for r in rows} == {"dynamicvns", "gvns"}
    assert all(r.reached_reference for r in rows)
    assert "ready" in format_table2(rows)


def _table2_rows(times: dict[str, tuple[list[float], list[float]]]) -> list[DynamicRow]:
    """Rows of one init from {sequence: (DynamicVNS times, GVNS times)}."""
    return [
        DynamicRow("random", method, seq, rep, t, t, True)
        for seq, (dyn, cold) in times.items()
        for method, ts in (("dynamicvns", dyn), ("gvns", cold))
        for rep, t in enumerate(ts)
    ]


def test_ratio_interval_resamples_sequences_not_repeats():
    """Sequences that all run 3x faster warm give exactly [3, 3]; one sequence whose warm
    repeats are trapped (as on Gendreau n40w200.003) pulls the point ratio below 1 while the
    interval, over sequences, reaches well above it; an init without both methods is refused."""
    steady = {f"s{k}": ([1.0 + k, 1.0 + k], [3.0 + 3 * k, 3.0 + 3 * k]) for k in range(6)}
    rows = _table2_rows(steady)
    assert row_ratios(rows)["random"] == pytest.approx(3.0)
    assert ratio_interval(rows, "random") == pytest.approx((3.0, 3.0))
    trapped = {f"s{k}": ([1.0], [3.0]) for k in range(15)} | {"trap": ([80.0, 80.0], [30.0, 30.0])}
    rows = _table2_rows(trapped)
    lo, hi = ratio_interval(rows, "random")
    assert row_ratios(rows)["random"] < 1.0 < hi
    assert lo < row_ratios(rows)["random"]
    assert hi > 2.5  # the resamples without the trapped sequence
    with pytest.raises(ValueError, match="'due'"):
        ratio_interval(rows, "due")
    assert "95 % CI" in format_table2(rows)


def test_paired_comparison_counts_wins_ties_and_losses_run_for_run():
    """Runs pair by set, instance, seed and limit; lower cost wins, equal to 5e-5 ties, a
    feasible run beats an infeasible one, and unpaired runs are not counted."""

    def row(solver, instance, seed, cost, feasible=1, set_="S"):
        return {"set": set_, "instance": instance, "seed": seed, "time_limit": "5",
                "solver": solver, "cost": f"{cost:.4f}", "feasible": feasible}  # fmt: skip

    rows = [
        row("forehand", "a", 0, 100.0), row("pyvrp", "a", 0, 101.0),  # win
        row("forehand", "a", 1, 100.0), row("pyvrp", "a", 1, 100.00004),  # tie
        row("forehand", "b", 0, 200.0), row("pyvrp", "b", 0, 199.0),  # loss
        row("forehand", "c", 0, 50.0, feasible=0), row("pyvrp", "c", 0, 60.0),  # loss
        row("forehand", "d", 0, 10.0),  # no partner
        row("forehand", "a", 0, 5.0, set_="T"), row("pyvrp", "a", 0, 5.0, set_="T"),  # tie
    ]
    s, t = paired_comparisons(rows, "forehand")
    assert (s.set_name, s.other, s.wins, s.ties, s.losses) == ("S", "pyvrp", 1, 1, 2)
    assert (t.set_name, t.wins, t.ties, t.losses) == ("T", 0, 1, 0)
    assert "pyvrp" in format_paired([s, t]) and format_paired([]) == ""
