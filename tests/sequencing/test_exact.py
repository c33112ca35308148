"""Exact subset DP: best-known costs on Dumas n20, brute force on random small instances."""

from __future__ import annotations

import csv
import itertools
import math
from pathlib import Path

import numpy as np
import pytest

from forehand.sequencing.exact import optimal_cost, solve_exact
from forehand.sequencing.plan import evaluate
from forehand.sequencing.problem import ProblemData
from forehand.sequencing.read import read

SHARED = Path(__file__).resolve().parents[3] / "shared"
TSPTW = SHARED / "tsptw"


def _best_known(set_name: str, prefixes: tuple[str, ...]) -> list[tuple[str, float]]:
    with open(TSPTW / "best_known.csv", newline="") as stream:
        return [
            (row["instance"], float(row["best_known_cost"]))
            for row in csv.DictReader(stream)
            if row["set"] == set_name and row["instance"].startswith(prefixes)
        ]


DUMAS_N20 = _best_known("Dumas", ("n20w20.", "n20w40."))


def test_dumas_n20_instances_are_present():
    """The shared folder holds the Dumas n20w20/n20w40 instances these tests solve."""
    assert len(DUMAS_N20) >= 5


@pytest.mark.parametrize("name, best", DUMAS_N20, ids=[name for name, _ in DUMAS_N20])
def test_exact_matches_best_known_on_dumas_n20(name, best):
    """On Dumas n20w20/n20w40 the DP's optimum equals the best-known cost, feasibly."""
    data = read(TSPTW / "Dumas" / name)
    result = solve_exact(data)
    assert result.solver == "exact"
    assert result.is_feasible()
    assert result.cost == best
    assert evaluate(data, result.tour).cost == result.cost  # the plan is a real re-evaluation


def test_larger_tight_instance_with_raised_limit():
    """max_customers can be raised: Dumas n40w20.001 (tight windows) solves to 500."""
    data = read(TSPTW / "Dumas" / "n40w20.001.txt")
    with pytest.raises(ValueError, match="40 customers"):
        solve_exact(data)
    assert solve_exact(data, max_customers=40).cost == 500


def test_label_limit_raises_memory_error():
    """A DP that needs more labels than allowed stops with MemoryError instead of thrashing."""
    data = read(TSPTW / "GendreauDumasExtended" / "n20w200.001.txt")
    with pytest.raises(MemoryError, match="labels"):
        solve_exact(data, max_labels=1000)


def _random_instance(rng: np.random.Generator, n: int) -> ProblemData:
    """Asymmetric matrix (triangle inequality usually violated), windows around a random tour.

    About a third of the nodes get two windows. In "loose" instances every window contains the
    planted tour's arrival (feasible); in the others windows may miss it, so some are infeasible.
    """
    size = n + 1
    durations = np.round(rng.uniform(0.0, 20.0, (size, size)), 1)
    np.fill_diagonal(durations, 0.0)
    order = rng.permutation(np.arange(1, size))
    arrival = np.zeros(size)
    t = 0.0
    previous = 0
    for node in order:
        t += durations[previous, node] + rng.uniform(0.0, 5.0)
        arrival[node] = t
        previous = node
    horizon = t + durations[previous, 0] + 10.0
    windows = [((0.0, float(np.round(horizon, 1))),)]
    spread = 1.0 if rng.random() < 0.5 else 2.5  # how far a window may sit from the arrival
    for node in range(1, size):
        width = float(rng.choice([2.0, 6.0, 15.0, 40.0]))
        centre = arrival[node] + spread * rng.uniform(-width, width) / 2
        a = float(np.round(max(0.0, centre - width / 2), 1))
        b = max(float(np.round(centre + width / 2, 1)), a + 1.0)
        if rng.random() < 0.35 and b - a > 2.0:
            # Split into two windows with a gap: arriving inside the gap must wait.
            cut = float(np.round(a + (b - a) * rng.uniform(0.3, 0.6), 1))
            gap = float(np.round(rng.uniform(0.5, 8.0), 1))
            windows.append(((a, cut), (cut + gap, b + gap)))
        else:
            windows.append(((a, b),))
    return ProblemData(durations, tuple(windows), name=f"random{n}")


def _brute_force(data: ProblemData) -> float:
    """Cheapest feasible permutation by evaluating all of them (inf when none is feasible)."""
    best = math.inf
    for tour in itertools.permutations(range(1, data.num_nodes)):
        plan = evaluate(data, tour)
        if plan.feasible and plan.cost < best:
            best = plan.cost
    return best


CASES = [(seed, n) for seed in range(12) for n in range(1, 8)] + [(100 + s, 8) for s in range(4)]


@pytest.mark.parametrize("seed, n", CASES)
def test_exact_equals_brute_force(seed, n):
    """On random small instances (multi-windows, no triangle inequality) DP = brute force."""
    data = _random_instance(np.random.default_rng(seed), n)
    expected = _brute_force(data)
    result = solve_exact(data)
    if math.isinf(expected):
        assert not result.is_feasible()
        assert optimal_cost(data) == math.inf
    else:
        assert result.is_feasible()
        assert result.cost == pytest.approx(expected, abs=1e-9)
        assert evaluate(data, result.tour).cost == result.cost


def test_random_cases_cover_the_hard_parts():
    """The random cases include infeasible ones, multi-window nodes and triangle violations."""
    instances = [_random_instance(np.random.default_rng(seed), n) for seed, n in CASES if n <= 5]
    outcomes = {math.isinf(_brute_force(data)) for data in instances}
    assert outcomes == {True, False}
    assert any(data.has_multiple_windows for data in instances)

    def violates_triangle(c: np.ndarray) -> bool:
        return bool((c[:, None, :] > c[:, :, None] + c[None, :, :]).any())

    assert any(violates_triangle(data.durations) for data in instances)


def test_indirect_path_is_not_pruned():
    """Without the triangle inequality, a node too far by its direct arc is reached via another.

    From customer 1 the arc to 3 takes 100 > due(3) = 5, but 1 -> 2 -> 3 arrives at 3; a direct-arc
    reachability prune would wrongly call the instance infeasible.
    """
    slow = 100.0
    durations = np.full((4, 4), slow)
    np.fill_diagonal(durations, 0.0)
    durations[0, 1] = durations[1, 2] = durations[2, 3] = durations[3, 0] = 1.0
    open_window = ((0.0, 1000.0),)
    data = ProblemData(durations, (open_window, open_window, open_window, ((0.0, 5.0),)))
    result = solve_exact(data)
    assert result.is_feasible()
    assert result.tour == (1, 2, 3) and result.cost == 4.0


def test_infeasible_instance_is_reported_infeasible():
    """An instance where one customer cannot be reached in time gives an infeasible result."""
    durations = np.array([[0, 10, 1], [10, 0, 1], [1, 1, 0]], dtype=float)
    data = ProblemData.from_windows(durations, [0, 0, 0], [100, 1.5, 100])  # 1 is >= 2 away
    result = solve_exact(data)
    assert not result.is_feasible()
    assert result.tour == (1, 2)  # earliest-due-date order, as documented
    assert 1 in result.plan.late_nodes
    assert optimal_cost(data) == math.inf
    assert result.history == ()


def test_depot_only_and_single_customer():
    """N = 1 gives the empty tour at cost 0; N = 2 gives the only tour."""
    depot_only = ProblemData(np.zeros((1, 1)), (((0.0, 5.0),),))
    assert solve_exact(depot_only).tour == () and optimal_cost(depot_only) == 0.0
    two = ProblemData.from_windows([[0, 3], [4, 0]], [0, 5], [20, 9])
    result = solve_exact(two)
    assert result.tour == (1,) and result.cost == 7.0 and result.is_feasible()


def test_too_many_customers_is_refused():
    """Instances above max_customers raise ValueError unless the limit is raised."""
    size = 23
    durations = np.ones((size, size))
    np.fill_diagonal(durations, 0.0)
    # A chain of tight windows: visiting in id order is the only feasible tour.
    windows = [((0.0, 1000.0),)] + [((float(k), float(k)),) for k in range(1, size)]
    data = ProblemData(durations, tuple(windows))
    with pytest.raises(ValueError, match="22 customers"):
        solve_exact(data)
    result = solve_exact(data, max_customers=None)
    assert result.tour == tuple(range(1, size)) and result.cost == size
