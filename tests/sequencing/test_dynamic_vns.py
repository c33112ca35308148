"""DynamicVNS: cycle-by-cycle plans, each feasible and optimal for its own cycle's windows."""

from pathlib import Path

import numpy as np
import pytest

from forehand.sequencing import Cycle, DynamicInstance, GVNSParams, ProblemData, evaluate, read
from forehand.sequencing.bench.dynamic import read_best_tours
from forehand.sequencing.bench.sequences import SequenceSettings, make_sequence
from forehand.sequencing.dynamic_vns import DynamicVNSParams, repair, solve_dynamic
from forehand.sequencing.exact import solve_exact

SHARED = Path(__file__).resolve().parents[3] / "shared" / "tsptw"
TOURS = read_best_tours(SHARED / "best_known_tours" / "Dumas.txt")


def line_instance() -> DynamicInstance:
    """Four workpieces on a line. Cycle 0's windows force the order 1, 2, 3, 4; in cycle 1 a
    hand occupies piece 1 until t = 60 and will reach piece 4 at t = 41."""
    x = np.array([0.0, 10.0, 20.0, 30.0, 40.0])
    d = np.abs(x[:, None] - x[None, :])
    free = ((0.0, 1000.0),)
    by = [((0.0, due),) for due in (1000.0, 15.0, 25.0, 35.0, 45.0)]
    cycles = (
        Cycle((0, 1, 2, 3, 4), tuple(by)),
        Cycle((0, 1, 2, 3, 4), (free, ((60.0, 1000.0),), free, free, ((0.0, 41.0),))),
        Cycle((0, 2, 3, 4), (free, free, free, free)),  # piece 1 done, it leaves
    )
    return DynamicInstance(d, cycles, "line")


def test_each_cycle_plan_is_feasible_for_its_own_windows():
    """Cycle 1 forbids the cycle-0 order (piece 1 first); the warm-started GVNS plan adapts
    and is optimal."""
    inst = line_instance()
    result = solve_dynamic(inst, params=DynamicVNSParams(exact_up_to=0))
    assert {c.result.solver for c in result.cycles} == {"forehand-gvns"}
    assert result.tours[0] == (1, 2, 3, 4)
    assert not evaluate(inst.cycle_problem(1), result.tours[0]).feasible  # old order now fails
    for k, cycle_plan in enumerate(result.cycles):
        data = inst.cycle_problem(k)
        plan = evaluate(data, cycle_plan.result.tour)
        assert plan.feasible
        assert plan.cost == solve_exact(data).cost
    assert result.tours[1][-1] == 1  # piece 1 only once the hand has left
    assert sorted(result.tours[2]) == [2, 3, 4]


def test_repair_drops_absent_and_inserts_new_nodes():
    """repair keeps the previous order of present nodes and inserts new ones feasibly."""
    x = np.arange(6, dtype=float) * 10
    d = np.abs(x[:, None] - x[None, :])
    data = ProblemData.from_windows(d[np.ix_([0, 2, 3, 5], [0, 2, 3, 5])], [0] * 4, [1000] * 4)
    tour = repair([3, 1, 2, 4], data, (0, 2, 3, 5))
    assert sorted(tour) == [1, 2, 3]
    assert tour.index(2) < tour.index(1)  # node 3 (local 2) stayed before node 2 (local 1)


@pytest.mark.parametrize("name", ["n20w20.001.txt", "n20w40.002.txt", "n20w60.001.txt"])
def test_dynamic_vns_optimal_on_dumas_sequences(name):
    """On 5-cycle sequences from Dumas n20, every cycle's DynamicVNS cost is the DP optimum."""
    data = read(SHARED / "Dumas" / name)
    inst = make_sequence(data, TOURS[name], seed=3)
    result = solve_dynamic(inst, params=DynamicVNSParams(warm=GVNSParams(num_starts=5)), seed=1)
    assert result.feasible
    for k, cost in enumerate(result.costs):
        assert cost == solve_exact(inst.cycle_problem(k)).cost


def test_warm_and_cold_reach_same_costs():
    """DynamicVNS and GVNS from scratch end at the same per-cycle costs on a sequence."""
    data = read(SHARED / "Dumas" / "n40w40.001.txt")
    inst = make_sequence(data, TOURS["n40w40.001.txt"], seed=0)
    warm = solve_dynamic(inst, params=DynamicVNSParams(warm=GVNSParams(num_starts=10)))
    cold = solve_dynamic(inst, params=DynamicVNSParams(warm_start=False))
    assert warm.costs == cold.costs


def test_initial_tour_warm_starts_first_cycle():
    """An initial tour for cycle 0 is used: with the optimum as target, one start suffices."""
    data = read(SHARED / "Dumas" / "n20w20.001.txt")
    inst = DynamicInstance.from_problem(data, [Cycle(tuple(range(21)), data.windows)])
    best = TOURS["n20w20.001.txt"]
    result = solve_dynamic(inst, initial_tour=best, target_costs=[378])
    assert result.costs == (378,)
    assert result.cycles[0].result.num_starts == 1


def test_sequences_are_reproducible_and_feasible():
    """The same seed gives the same sequence; every cycle has a feasible tour."""
    data = read(SHARED / "Dumas" / "n40w40.001.txt")
    settings = SequenceSettings(num_cycles=5)
    a = make_sequence(data, TOURS["n40w40.001.txt"], seed=7, settings=settings)
    b = make_sequence(data, TOURS["n40w40.001.txt"], seed=7, settings=settings)
    assert [c.nodes for c in a.cycles] == [c.nodes for c in b.cycles]
    assert [c.windows for c in a.cycles] == [c.windows for c in b.cycles]
    assert a.num_cycles == 5
    sizes = [len(c.nodes) for c in a.cycles]
    assert len(set(sizes)) > 1  # nodes leave and appear
    changed = sum(
        a.cycles[k].windows[i] != data.windows[v]
        for k in range(5)
        for i, v in enumerate(a.cycles[k].nodes)
    )
    assert changed > 0  # some windows shift
    result = solve_dynamic(a)
    assert result.feasible


def test_cycle_without_depot_is_rejected():
    """A dynamic cycle that removes the depot is an error naming the cycle."""
    d = np.zeros((3, 3))
    free = ((0.0, 10.0),)
    with pytest.raises(ValueError, match="cycle 1 removes the depot"):
        DynamicInstance(d, (Cycle((0, 1, 2), (free,) * 3), Cycle((1, 2), (free,) * 2)))


def test_target_costs_length_checked():
    """One target cost per cycle is required."""
    with pytest.raises(ValueError, match="2 target costs for 3 cycles"):
        solve_dynamic(line_instance(), target_costs=[1, 2])


def test_small_cycles_use_the_exact_solver():
    """Cycles with at most exact_up_to customers are solved by the DP; 0 turns it off."""
    inst = line_instance()
    assert {c.result.solver for c in solve_dynamic(inst).cycles} == {"exact"}
    off = solve_dynamic(inst, params=DynamicVNSParams(exact_up_to=0))
    assert {c.result.solver for c in off.cycles} == {"forehand-gvns"}
    assert off.costs == solve_dynamic(inst).costs
    with pytest.raises(ValueError, match="exact_up_to"):
        DynamicVNSParams(exact_up_to=40)


def test_cycle_problem_matches_a_validated_instance():
    """cycle_problem skips re-validation but builds the same data as ProblemData would."""
    inst = DynamicInstance(
        np.array([[0, 3, 4], [3, 0, 5], [4, 5, 0]]),
        (Cycle((0, 2, 1), ([(0, 50)], [[1, 4], (9, 20)], ((0, 30),))),),
        "mixed",
    )
    fast = inst.cycle_problem(0)
    slow = ProblemData(inst.durations[np.ix_([0, 2, 1], [0, 2, 1])], inst.cycles[0].windows)
    assert (
        fast.windows == slow.windows == (((0.0, 50.0),), ((1.0, 4.0), (9.0, 20.0)), ((0.0, 30.0),))
    )
    for name in ("durations", "tw_start", "tw_end", "tw_ptr"):
        assert np.array_equal(getattr(fast, name), getattr(slow, name))
    assert not fast.durations.flags.writeable


def _shifted_cycle():
    """Dumas n100w60.003, sequence 0: cycle 1's problem and cycle 0's optimal plan repaired
    for it (cycle 1's reference cost, best of three cold 30-start runs, is 726)."""
    from forehand.sequencing import solve

    data = read(SHARED / "Dumas" / "n100w60.003.txt")
    inst = make_sequence(data, TOURS["n100w60.003.txt"], seed=0)
    first = solve(inst.cycle_problem(0), params=GVNSParams(init="due"), target_cost=704)
    assert first.cost == 704
    previous = tuple(inst.cycles[0].nodes[c] for c in first.tour)
    return inst.cycle_problem(1), repair(previous, inst.cycle_problem(1), inst.cycles[1].nodes)


def test_kicking_the_incumbent_reaches_what_new_due_paths_miss():
    """With due-time paths every cold start begins from the same path: on this shifted
    cycle they stay at 729 (300 starts in 3 s were measured), while starts that kick the
    incumbent reach the reference 726, for each seed."""
    from forehand.sequencing import solve

    data, warm = _shifted_cycle()
    params = GVNSParams(num_starts=None, init="due", warm_tries_per_level=3)
    stuck = solve(data, params=params, initial_tour=warm, target_cost=726, time_limit=1.0)
    assert stuck.cost > 726  # (729 here)
    for seed in range(3):
        kicked = solve(data, params=params.with_(warm_kick=8), initial_tour=warm,
                       target_cost=726, time_limit=8.0, seed=seed)  # fmt: skip
        assert kicked.cost == 726


def test_a_warm_start_at_the_target_returns_after_its_check():
    """A warm start already feasible at the target cost is returned as given, after one
    start and no search (its history has one entry), and its plan is timed exactly."""
    from forehand.sequencing import solve

    data, warm = _shifted_cycle()
    best = solve(data, params=GVNSParams(num_starts=None, init="due", warm_kick=8),
                 initial_tour=warm, target_cost=726, time_limit=8.0)  # fmt: skip
    again = solve(data, initial_tour=best.tour, target_cost=726)
    assert again.tour == best.tour and again.num_starts == 1 and len(again.history) == 1
    np.testing.assert_array_equal(again.plan.start, evaluate(data, best.tour).start)


def _reference_repair(previous, data, nodes):
    """repair's rule in plain Python: present nodes in their old order, then each new node
    (earliest due time first, ties by id) at its cheapest insertion."""
    from forehand.sequencing._construction import cheapest_insertion

    local = {v: k for k, v in enumerate(nodes)}
    route = np.array([0, *[local[v] for v in previous if v in local and v != 0], 0])
    new = sorted(
        (k for k in range(1, len(nodes)) if k not in set(route)), key=lambda k: data.due[k]
    )
    for k in new:
        route = cheapest_insertion(route, k, data.durations, data.tw_start, data.tw_end,
                                   data.tw_ptr, data.due)  # fmt: skip
    return route[1:-1].tolist()


@pytest.mark.parametrize("seed", range(6))
def test_compiled_repair_follows_the_rule(seed):
    """On sequences of Dumas n40 (nodes leaving, arriving and windows moving), the compiled
    repair gives the tour the rule gives, and a DynamicVNS cycle starts from it."""
    data = read(SHARED / "Dumas" / "n40w100.002.txt")
    inst = make_sequence(data, TOURS["n40w100.002.txt"], seed=seed)
    cold = solve_dynamic(inst, params=DynamicVNSParams(warm_start=False), seed=seed)
    for k in range(1, inst.num_cycles):
        cycle, problem = inst.cycles[k], inst.cycle_problem(k)
        previous = cold.tours[k - 1]
        assert repair(previous, problem, cycle.nodes) == _reference_repair(previous, problem,
                                                                            cycle.nodes)  # fmt: skip


def test_a_repaired_plan_at_the_target_ends_its_cycle():
    """When the previous plan, repaired, is feasible and at the cycle's target, the cycle's
    result is that tour after one start, timed as evaluate times it, its time counted."""
    data = read(SHARED / "Dumas" / "n40w100.002.txt")
    inst = make_sequence(data, TOURS["n40w100.002.txt"], seed=1)
    first = solve_dynamic(inst, params=DynamicVNSParams(warm_start=False)).tours[0]
    # A target every feasible tour meets: each warm cycle ends at its repair when feasible.
    warm = solve_dynamic(inst, params=DynamicVNSParams(exact_up_to=0), initial_tour=first,
                         target_costs=[1e9] * inst.num_cycles)  # fmt: skip
    ended = 0
    for k, cycle in enumerate(warm.cycles):
        problem = inst.cycle_problem(k)
        previous = first if k == 0 else warm.tours[k - 1]
        expected = repair(previous, problem, inst.cycles[k].nodes)
        if evaluate(problem, expected).feasible:
            assert list(cycle.result.tour) == expected and cycle.result.num_starts == 1
            np.testing.assert_array_equal(cycle.plan.start, evaluate(problem, expected).start)
            assert cycle.result.runtime > 0 and cycle.repair_seconds > 0
            ended += 1
        assert cycle.result.is_feasible()
    assert ended >= 3
