"""Peer-solver adapters (PyVRP, OR-Tools) return forehand Results in original units."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

from forehand.sequencing import ProblemData, evaluate, read
from forehand.sequencing.peers import INSTALL_HINT, solve_ortools, solve_pyvrp

TSPTW = Path(__file__).parents[3] / "shared" / "tsptw"
DUMAS = TSPTW / "Dumas" / "n20w20.001.txt"
SPB = TSPTW / "SolomonPotvinBengio" / "rc_201.1.txt"
DUMAS_BEST = 378
SPB_BEST = 444.5425


def best_known_tour(set_name: str, instance: str) -> list[int]:
    for line in (TSPTW / "best_known_tours" / f"{set_name}.txt").read_text().splitlines():
        fields = line.split()
        if fields and fields[0] == instance:
            return [int(c) for c in fields[2:]]
    raise LookupError(f"{instance} not in best_known_tours/{set_name}.txt")


def unreachable_instance() -> ProblemData:
    """Three customers 10 apart; customer 2 is due at 5, so no tour can be on time."""
    durations = np.full((4, 4), 10.0)
    np.fill_diagonal(durations, 0.0)
    return ProblemData.from_windows(durations, [0, 0, 0, 0], [1000, 1000, 5, 1000], name="tiny")


def assert_consistent(result, data: ProblemData) -> None:
    """The plan is forehand's evaluation of the tour and the history ends at its cost."""
    again = evaluate(data, result.tour)
    assert result.cost == pytest.approx(again.cost, abs=1e-9)
    assert result.is_feasible() == again.feasible
    costs = [cost for _, cost in result.history]
    times = [seconds for seconds, _ in result.history]
    assert costs == sorted(costs, reverse=True) and times == sorted(times)
    if result.is_feasible():
        assert costs and costs[-1] == pytest.approx(result.cost, abs=1e-9)
    else:
        assert costs == []


def test_pyvrp_reaches_best_known_on_dumas():
    """PyVRP finds a feasible tour of the best-known cost 378 on n20w20.001 within 1 s."""
    pytest.importorskip("pyvrp")
    data = read(DUMAS)
    result = solve_pyvrp(data, time_limit=1.0, seed=1)
    assert result.solver == "pyvrp" and result.seed == 1
    assert result.is_feasible()
    assert result.cost == DUMAS_BEST
    assert result.time_to_cost(DUMAS_BEST) is not None
    assert result.runtime < 5
    assert_consistent(result, data)


def test_ortools_finds_feasible_tour_on_dumas():
    """OR-Tools returns a feasible tour within 5 % of 378 on n20w20.001 within 1 s."""
    pytest.importorskip("ortools")
    data = read(DUMAS)
    result = solve_ortools(data, time_limit=1.0)
    assert result.solver == "ortools"
    assert result.is_feasible()
    assert DUMAS_BEST <= result.cost <= 1.05 * DUMAS_BEST
    assert result.runtime < 5
    assert_consistent(result, data)


def test_pyvrp_stops_at_a_target_on_integer_instances_only():
    """With the best-known cost as target PyVRP returns once it has it (well inside a 10 s
    limit); on a real-valued instance, whose rounded cost is not exact, the target is not
    used and the whole limit runs."""
    pytest.importorskip("pyvrp")
    data = read(DUMAS)
    result = solve_pyvrp(data, time_limit=10.0, target_cost=DUMAS_BEST)
    assert result.cost == DUMAS_BEST and result.runtime < 2.0
    assert_consistent(result, data)
    real = solve_pyvrp(read(SPB), time_limit=0.5, target_cost=1e9)
    assert real.runtime >= 0.5


@pytest.mark.parametrize("solver", ["pyvrp", "ortools"])
def test_real_valued_instance_is_scaled_and_reported_in_original_units(solver):
    """On real-valued rc_201.1 the plan cost is in original units, feasible, near 444.5425."""
    pytest.importorskip(solver)
    data = read(SPB)
    solve = solve_pyvrp if solver == "pyvrp" else solve_ortools
    result = solve(data, time_limit=1.0)
    assert result.is_feasible()
    # Scaled integers would be ~4.4e6; the exact re-evaluation keeps the file's units.
    assert SPB_BEST - 1e-6 <= result.cost <= 1.02 * SPB_BEST
    assert_consistent(result, data)
    if solver == "pyvrp":
        assert result.cost == pytest.approx(SPB_BEST, abs=1e-6)


def rounding_trap() -> ProblemData:
    """0-1-2-0 costs 1.8 and is on time; 0-2-1-0 costs 2.2, reaches 1 at 1.8 > 1.4, late.

    Rounded to integers (scale 1) the late order looks both cheaper (1 vs 3) and on time.
    """
    durations = np.array([[0, 0.6, 1.4], [0.4, 0, 0.6], [0.6, 0.4, 0]])
    return ProblemData.from_windows(durations, [0, 0, 0], [100, 1.4, 100], name="trap")


@pytest.mark.parametrize("solver", ["pyvrp", "ortools"])
def test_default_scale_keeps_decimals_and_explicit_scale_is_honoured(solver):
    """Real values are scaled by 10000 by default; an explicit coarse scale is used as given."""
    pytest.importorskip(solver)
    data = rounding_trap()
    solve = solve_pyvrp if solver == "pyvrp" else solve_ortools
    fine = solve(data, time_limit=0.3)
    assert fine.tour == (1, 2) and fine.is_feasible()
    assert fine.cost == pytest.approx(1.8, abs=1e-12)
    assert_consistent(fine, data)
    coarse = solve(data, time_limit=0.3, scale=1)
    assert coarse.tour == (2, 1)  # the rounded model's optimum, evaluated exactly
    assert not coarse.is_feasible() and 1 in coarse.plan.late_nodes
    assert_consistent(coarse, data)
    with pytest.raises(ValueError, match="scale"):
        solve(data, time_limit=0.3, scale=0)


@pytest.mark.parametrize("solver", ["pyvrp", "ortools"])
def test_warm_start_from_best_known_tour_keeps_best_cost(solver):
    """Warm-started from the best-known tour, the result is feasible with cost <= 378."""
    pytest.importorskip(solver)
    data = read(DUMAS)
    tour = best_known_tour("Dumas", DUMAS.name)
    assert evaluate(data, tour).cost == DUMAS_BEST
    solve = solve_pyvrp if solver == "pyvrp" else solve_ortools
    result = solve(data, time_limit=0.5, initial_tour=tour)
    assert result.is_feasible()
    assert result.cost <= DUMAS_BEST
    assert_consistent(result, data)
    if solver == "ortools":  # a cold start logs 380 first; the warm start begins at 378
        assert result.history[0][1] == DUMAS_BEST


@pytest.mark.parametrize("solver", ["pyvrp", "ortools"])
def test_warm_start_must_be_a_permutation(solver):
    """A warm-start tour that repeats a customer is rejected before any solving."""
    pytest.importorskip(solver)
    solve = solve_pyvrp if solver == "pyvrp" else solve_ortools
    with pytest.raises(ValueError, match="twice"):
        solve(read(DUMAS), time_limit=0.5, initial_tour=[1] * 20)


@pytest.mark.filterwarnings("ignore:\\s*A penalty parameter has reached:UserWarning")
@pytest.mark.parametrize("solver", ["pyvrp", "ortools"])
def test_unreachable_customer_is_reported_late(solver):
    """With no feasible tour the result is infeasible, covers every customer, names the late."""
    pytest.importorskip(solver)
    data = unreachable_instance()
    solve = solve_pyvrp if solver == "pyvrp" else solve_ortools
    result = solve(data, time_limit=0.3)
    assert sorted(result.tour) == [1, 2, 3]
    assert not result.is_feasible()
    assert 2 in result.plan.late_nodes
    assert result.history == ()
    assert_consistent(result, data)


def two_window_instance() -> ProblemData:
    """Customer 1 is open [0, 5] and [25, 30]; 0-1-2-0 (cost 30) is late, 0-2-1-0 (36) is not."""
    durations = np.array([[0, 10, 12], [12, 0, 10], [10, 12, 0]], dtype=float)
    windows = (((0.0, 1000.0),), ((0.0, 5.0), (25.0, 30.0)), ((0.0, 25.0),))
    return ProblemData(durations, windows, name="two-windows")


def test_ortools_models_window_gaps_exactly():
    """OR-Tools waits out the gap between windows, so it picks the only on-time order."""
    pytest.importorskip("ortools")
    data = two_window_instance()
    result = solve_ortools(data, time_limit=0.3)
    assert result.tour == (2, 1)
    assert result.is_feasible() and result.cost == 36
    assert_consistent(result, data)


def test_pyvrp_uses_the_window_envelope_but_reports_exactly():
    """PyVRP sees only the envelope [0, 30]; the exact plan reveals the resulting lateness."""
    pytest.importorskip("pyvrp")
    data = two_window_instance()
    result = solve_pyvrp(data, time_limit=0.3)
    assert result.tour == (1, 2)  # optimal under the envelope
    assert not result.is_feasible() and 2 in result.plan.late_nodes
    assert_consistent(result, data)


def _hide(monkeypatch: pytest.MonkeyPatch, package: str) -> None:
    # None in sys.modules makes every import of that name raise ImportError.
    for name in [package, *(m for m in sys.modules if m.startswith(package + "."))]:
        monkeypatch.setitem(sys.modules, name, None)


@pytest.mark.parametrize(("package", "solve"), [("pyvrp", solve_pyvrp), ("ortools", solve_ortools)])
def test_missing_dependency_says_how_to_install(monkeypatch, package, solve):
    """Without the peer package the adapter raises ImportError naming forehand[peers]."""
    _hide(monkeypatch, package)
    with pytest.raises(ImportError, match=r"pip install 'forehand\[peers\]'") as caught:
        solve(read(DUMAS), time_limit=0.5)
    assert package in str(caught.value)
    assert INSTALL_HINT in str(caught.value)
