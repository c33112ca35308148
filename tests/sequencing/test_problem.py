"""ProblemData validation, evaluation edge cases, multiple windows, subproblems, DynamicInstance."""

from __future__ import annotations

import numpy as np
import pytest

from forehand.sequencing.dynamic import Cycle, DynamicInstance
from forehand.sequencing.plan import evaluate, service_start
from forehand.sequencing.problem import ProblemData

THREE = np.array([[0.0, 1.0, 2.0], [1.0, 0.0, 3.0], [2.0, 3.0, 0.0]])
OPEN = ((0.0, 100.0),)


def _three(windows=(OPEN, OPEN, OPEN), **kwargs) -> ProblemData:
    return ProblemData(THREE, tuple(windows), **kwargs)


@pytest.mark.parametrize(
    "durations, pattern",
    [
        (np.zeros((2, 3)), "square"),
        (np.zeros(3), "square"),
        (np.array([[0.0, np.nan], [1.0, 0.0]]), r"durations\[0\]\[1\] is NaN"),
        (np.array([[0.0, 1.0], [-1.0, 0.0]]), r"durations\[1\]\[0\] = -1.0 is negative"),
        (np.array([[0.0, np.inf], [1.0, 0.0]]), r"durations\[0\]\[1\] is not finite"),
    ],
)
def test_bad_durations_are_rejected(durations, pattern):
    """Non-square, NaN, negative and infinite travel times raise ValueError naming the entry."""
    n = durations.shape[0] if durations.ndim else 1
    with pytest.raises(ValueError, match=pattern):
        ProblemData(durations, (OPEN,) * n)


@pytest.mark.parametrize(
    "node_windows, pattern",
    [
        (((10.0, 20.0), (0.0, 5.0)), "sorted and disjoint"),  # unsorted
        (((0.0, 10.0), (5.0, 20.0)), "sorted and disjoint"),  # overlapping
        (((0.0, 10.0), (10.0, 20.0)), "sorted and disjoint"),  # touching counts as overlap
        (((7.0, 3.0),), "ready time 7.0 is after due time 3.0"),
        ((), "no time window"),
        (((-1.0, 3.0),), "ready time -1.0 is negative"),
        (((np.nan, 3.0),), "NaN"),
    ],
)
def test_bad_windows_are_rejected(node_windows, pattern):
    """Unsorted, overlapping, inverted, missing, negative and NaN windows raise for their node."""
    with pytest.raises(ValueError, match=f"node 1: .*{pattern}|node 1 has {pattern}"):
        _three((OPEN, node_windows, OPEN))


def test_window_count_must_match_nodes():
    """One window list per node is required."""
    with pytest.raises(ValueError, match="one per node"):
        _three((OPEN, OPEN))
    with pytest.raises(ValueError, match="ready has 3 entries but due has 2"):
        ProblemData.from_windows(THREE, [0, 0, 0], [9, 9])


def test_arrays_are_read_only():
    """ProblemData is immutable: its matrix cannot be modified in place."""
    data = _three()
    with pytest.raises(ValueError):
        data.durations[0, 1] = 5.0


def test_ready_and_due_are_first_and_last_window_ends_and_read_only():
    """With two windows a node is ready at its first window's start and due at its last
    window's end; the kept arrays cannot be changed in place (they are shared by every call)."""
    data = ProblemData(THREE, (((0.0, 50.0),), ((2.0, 4.0), (7.0, 9.0)), ((1.0, 6.0),)))
    assert data.ready.tolist() == [0.0, 2.0, 1.0]
    assert data.due.tolist() == [50.0, 9.0, 6.0]
    for array in (data.ready, data.due):
        with pytest.raises(ValueError):
            array[1] = 0.0


def test_depot_only_instance_evaluates_to_empty_feasible_plan():
    """N = 1: the empty tour costs 0, is feasible, and returns at the depot's ready time."""
    data = ProblemData(np.zeros((1, 1)), (((3.0, 10.0),),))
    plan = evaluate(data, ())
    assert plan.route == (0, 0)
    assert plan.cost == 0.0 and plan.feasible
    assert plan.makespan == 3.0 and plan.late_nodes == {}


def test_single_customer_instance():
    """N = 2: the only tour goes out and back; waiting and return are timed."""
    data = ProblemData.from_windows([[0, 4], [6, 0]], [0, 10], [50, 20])
    plan = evaluate(data, (1,))
    assert plan.cost == 10.0 and plan.feasible
    assert list(plan.arrival) == [0.0, 4.0, 16.0]
    assert list(plan.start) == [0.0, 10.0, 16.0]  # waits for the window at node 1


def test_single_customer_late_is_reported():
    """N = 2 with an unreachable due time: infeasible, lateness reported for that node."""
    data = ProblemData.from_windows([[0, 4], [6, 0]], [0, 0], [50, 3])
    plan = evaluate(data, (1,))
    assert not plan.feasible
    assert plan.late_nodes == {1: 1.0}
    assert plan.total_lateness == 1.0


def test_evaluate_rejects_non_tours():
    """A tour that misses, repeats or invents a customer raises ValueError."""
    data = _three()
    for bad, pattern in [((1,), "1 customers"), ((1, 1), "twice"), ((1, 3), "node 3")]:
        with pytest.raises(ValueError, match=pattern):
            evaluate(data, bad)


MULTI = (OPEN, ((2.0, 4.0), (10.0, 12.0)), OPEN)


@pytest.mark.parametrize(
    "arrival, start",
    [(1.0, 2.0), (3.0, 3.0), (4.0, 4.0), (5.0, 10.0), (11.0, 11.0), (12.0, 12.0), (13.0, 13.0)],
)
def test_service_start_waits_for_next_open_window(arrival, start):
    """Arriving early or between windows waits for the next one; inside a window starts at once."""
    assert service_start(MULTI[1], arrival) == start


def test_arriving_between_windows_waits_for_the_second():
    """A vehicle reaching a node between its two windows starts at the second one, on time."""
    data = ProblemData(np.array([[0, 5, 1], [1, 0, 1], [1, 1, 0]], dtype=float), MULTI)
    plan = evaluate(data, (1, 2))
    assert plan.arrival[1] == 5.0 and plan.start[1] == 10.0
    assert plan.feasible and plan.cost == 7.0
    assert data.ready[1] == 2.0 and data.due[1] == 12.0 and data.has_multiple_windows


def test_arriving_after_last_window_is_late():
    """Arriving after the last window is late by arrival minus the last due time."""
    data = ProblemData(np.array([[0, 15, 1], [1, 0, 1], [1, 1, 0]], dtype=float), MULTI)
    plan = evaluate(data, (1, 2))
    assert plan.start[1] == 15.0  # served at once, not waiting for a window that never comes
    assert plan.late_nodes == {1: 3.0}


def test_subproblem_restricts_matrix_and_windows():
    """subproblem keeps the listed nodes in order, with their (or new) windows."""
    data = _three(name="base")
    sub = data.subproblem([0, 2])
    assert sub.durations.tolist() == [[0.0, 2.0], [2.0, 0.0]]
    assert sub.windows == (OPEN, OPEN) and sub.name == "base"
    renewed = data.subproblem([0, 2, 1], windows=[OPEN, ((5.0, 6.0),), OPEN], name="sub")
    assert renewed.durations[1, 2] == THREE[2, 1] and renewed.windows[1] == ((5.0, 6.0),)
    assert renewed.name == "sub"


def test_subproblem_requires_depot_first():
    """A subproblem that does not start with the depot is rejected."""
    with pytest.raises(ValueError, match="depot"):
        _three().subproblem([1, 0])


def test_subproblem_rejects_bad_node_ids():
    """Negative or repeated node ids in a subproblem raise."""
    data = _three()
    for nodes in ([0, -1], [0, 1, 1]):
        with pytest.raises((ValueError, IndexError)):
            data.subproblem(nodes)


def _cycle(nodes, windows=None) -> Cycle:
    return Cycle(tuple(nodes), tuple(windows or [OPEN] * len(nodes)))


def test_dynamic_instance_cycle_problem_renumbers():
    """cycle_problem takes the present nodes' rows and columns and the cycle's windows."""
    inst = DynamicInstance(THREE, (_cycle([0, 1, 2]), _cycle([0, 2], [OPEN, ((1.0, 9.0),)])), "d")
    assert inst.num_cycles == 2
    second = inst.cycle_problem(1)
    assert second.durations.tolist() == [[0.0, 2.0], [2.0, 0.0]]
    assert second.windows[1] == ((1.0, 9.0),)


@pytest.mark.parametrize(
    "cycles, pattern",
    [
        ((), "at least one cycle"),
        ((_cycle([1, 2]),), "removes the depot"),
        ((_cycle([1, 0]),), "must be listed first"),
        ((_cycle([0, 3]),), r"nodes \[3\] outside 0..2"),
        ((_cycle([0, 1], [OPEN, ((5.0, 1.0),)]),), "cycle 0: node 1: ready time 5.0 is after"),
    ],
)
def test_dynamic_instance_errors(cycles, pattern):
    """DynamicInstance rejects no cycles, a missing or misplaced depot, bad ids and bad windows."""
    with pytest.raises(ValueError, match=pattern):
        DynamicInstance(THREE, cycles)


def test_cycle_errors():
    """A Cycle needs one window list per node and no repeated node."""
    with pytest.raises(ValueError, match="2 nodes but 1 window lists"):
        Cycle((0, 1), (OPEN,))
    with pytest.raises(ValueError, match="twice"):
        Cycle((0, 1, 1), (OPEN, OPEN, OPEN))
    with pytest.raises(ValueError, match="square"):
        DynamicInstance(np.zeros((2, 3)), (_cycle([0]),))
