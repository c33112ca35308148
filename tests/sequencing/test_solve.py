"""forehand's GVNS against exact optima, best-known tours and bad input."""

from itertools import permutations
from pathlib import Path

import numpy as np
import pytest

from forehand.sequencing import GVNSParams, ProblemData, evaluate, read, solve
from forehand.sequencing.exact import solve_exact

SHARED = Path(__file__).resolve().parents[3] / "shared" / "tsptw"
BEST_KNOWN = {
    (row.split(",")[0], row.split(",")[1]): float(row.split(",")[3])
    for row in (SHARED / "best_known.csv").read_text().splitlines()[1:]
}


def brute_force(data: ProblemData) -> float:
    best = np.inf
    for tour in permutations(range(1, data.num_nodes)):
        plan = evaluate(data, tour)
        if plan.feasible:
            best = min(best, plan.cost)
    return best


def random_instance(rng: np.random.Generator, n: int, asymmetric: bool, two_windows: bool):
    xy = rng.uniform(0, 100, size=(n + 1, 2))
    d = np.floor(np.linalg.norm(xy[:, None] - xy[None], axis=-1))
    if asymmetric:
        d = d + rng.integers(0, 15, size=d.shape)
        np.fill_diagonal(d, 0)
    windows = [((0.0, 2000.0),)]
    for _ in range(n):
        a = float(rng.integers(0, 300))
        w = float(rng.integers(20, 120))
        if two_windows and rng.random() < 0.5:
            windows.append(((a, a + w / 2), (a + w, a + 2 * w)))
        else:
            windows.append(((a, a + w),))
    return ProblemData(d, tuple(windows))


@pytest.mark.parametrize("name", sorted(p.name for p in (SHARED / "Dumas").glob("n20w*")))
def test_gvns_reaches_exact_optimum_on_dumas_n20(name):
    """On every shipped Dumas n20 instance, GVNS finds the DP optimum (= best known)."""
    data = read(SHARED / "Dumas" / name)
    result = solve(data, seed=0)
    assert result.is_feasible()
    assert result.cost == solve_exact(data).cost == BEST_KNOWN[("Dumas", name)]


@pytest.mark.parametrize("name", ["rbg010a.tw", "rbg016a.tw", "rbg019c.tw", "rbg027a.tw"])
def test_gvns_on_asymmetric_afg_reaches_best_known(name):
    """Asymmetric AFG instances (2-opt must be costed exactly) reach their best-known cost."""
    data = read(SHARED / "AFG" / name)
    result = solve(data, seed=1)
    assert result.is_feasible()
    assert result.cost == BEST_KNOWN[("AFG", name)]


def test_kernel_cost_matches_exact_evaluation_on_asymmetric():
    """The compiled search's own running cost equals the evaluator's (no drift on AFG)."""
    from forehand.sequencing import _optimisation as k
    from forehand.sequencing._timing import incompatible_arcs

    data = read(SHARED / "AFG" / "rbg041a.tw")
    inc = incompatible_arcs(data.durations, data.ready, data.due)
    route, cost, late, *_ = k.multistart(
        data.durations,
        data.tw_start,
        data.tw_end,
        data.tw_ptr,
        data.ready,
        data.due,
        inc,
        np.empty(0, np.int64),
        0,
        3,
        8,
        30,
        1.0,
        1000,
        30,
        0,
        True,
        20,
        50,
        1e18,
        -np.inf,
        7,
        np.zeros(64),
        np.zeros(64),
    )
    assert late == 0.0
    assert cost == pytest.approx(evaluate(data, route[1:-1]).cost, abs=1e-9)


def test_the_kernels_clock_is_perf_counters():
    """Deadlines are set from Python and read in compiled code: one clock, to the microsecond."""
    import time

    from forehand.sequencing._timing import now

    now()  # (loaded before timing)
    before = time.perf_counter()
    t = now()
    after = time.perf_counter()
    assert before - 1e-6 <= t <= after + 1e-6


def test_a_shake_reports_the_moves_it_applied():
    """A shake that applies no move leaves the route (and its times) as they were, which is
    what lets the GVNS skip its descent; one that applies some changes the route."""
    from forehand.sequencing import _optimisation as k
    from forehand.sequencing._timing import init_schedule

    data = read(SHARED / "Dumas" / "n100w20.001.txt")
    route = np.array([0, *solve(data, seed=0, params=GVNSParams(num_starts=1)).plan.tour, 0])
    arr, dep = np.empty(route.shape[0]), np.empty(route.shape[0])
    init_schedule(route, arr, dep, data.durations, data.tw_start, data.tw_end, data.tw_ptr)
    counts = []
    for level in range(1, 200):
        x, x_arr, x_dep = route.copy(), arr.copy(), dep.copy()
        pos = np.empty(route.shape[0] - 1, dtype=np.int64)
        pos[x[:-1]] = np.arange(route.shape[0] - 1)
        applied = k.perturb(x, pos, x_arr, x_dep, 1 + level % 15, data.durations, data.tw_start,
                            data.tw_end, data.tw_ptr, data.due)  # fmt: skip
        counts.append(applied)
        if applied == 0:
            assert np.array_equal(x, route) and np.array_equal(x_dep, dep)
        assert evaluate(data, tuple(x[1:-1])).feasible  # every applied move kept it feasible
        assert np.all(pos[x[:-1]] == np.arange(route.shape[0] - 1))
    assert 0 in counts and max(counts) > 0  # both kinds happen on tight windows


@pytest.mark.parametrize("seed", range(12))
def test_gvns_matches_brute_force_on_random_small(seed):
    """Random asymmetric instances with one or two windows per node: GVNS = brute force."""
    rng = np.random.default_rng(seed)
    data = random_instance(rng, n=7, asymmetric=seed % 2 == 1, two_windows=seed % 3 == 0)
    optimum = brute_force(data)
    result = solve(data, seed=seed, params=GVNSParams(num_starts=10))
    if np.isinf(optimum):
        assert not result.is_feasible()
    else:
        assert result.is_feasible()
        assert result.cost == pytest.approx(optimum)


@pytest.mark.parametrize("seed", range(6))
def test_returned_plan_is_timed_exactly_as_evaluate_times_it(seed):
    """The plan ``solve`` returns (timed by the compiled schedule) equals ``evaluate`` of its
    tour in every array, feasible or not, with one or two windows per node."""
    rng = np.random.default_rng(100 + seed)
    data = random_instance(rng, n=6, asymmetric=seed % 2 == 1, two_windows=seed < 3)
    plan = solve(data, seed=seed, params=GVNSParams(num_starts=2)).plan
    again = evaluate(data, plan.tour)
    for field in ("arrival", "start", "lateness"):
        np.testing.assert_array_equal(getattr(plan, field), getattr(again, field))
    assert plan.cost == again.cost and plan.feasible == again.feasible
    assert plan.feasible == (seed not in (1, 5))  # both cases are covered


def test_waiting_for_second_window_is_used():
    """A node whose first window is missed is served in its second, on time."""
    d = np.array([[0, 10, 10], [10, 0, 10], [10, 10, 0]], dtype=float)
    windows = (((0.0, 100.0),), ((0.0, 5.0), (40.0, 50.0)), ((0.0, 15.0),))
    data = ProblemData(d, windows)
    result = solve(data)
    assert result.tour == (2, 1)
    assert result.plan.start.tolist() == [0.0, 10.0, 40.0, 50.0]
    assert result.is_feasible()


def test_same_seed_same_tour_and_different_seeds_run():
    """Runs are reproducible for a seed."""
    data = read(SHARED / "Dumas" / "n40w40.001.txt")
    a, b = solve(data, seed=5), solve(data, seed=5)
    assert a.tour == b.tour and a.cost == b.cost


def test_target_cost_stops_early():
    """With the optimum as target, the multi-start stops before its 30 starts."""
    data = read(SHARED / "Dumas" / "n20w20.001.txt")
    result = solve(data, target_cost=378)
    assert result.cost == 378 and result.num_starts < 30
    assert result.time_to_cost(378) is not None


def test_infeasible_instance_reports_least_late_tour():
    """Two customers that both must be served at time 10, 10 apart: no feasible tour, and
    the plan names the late node with the least total lateness (10)."""
    d = np.array([[0, 10, 10], [10, 0, 10], [10, 10, 0]], dtype=float)
    data = ProblemData.from_windows(d, [0, 0, 0], [100, 10, 10])
    assert solve_exact(data).is_feasible() is False
    result = solve(data, params=GVNSParams(num_starts=3, construction_restarts=5))
    assert not result.is_feasible()
    assert result.plan.total_lateness == pytest.approx(10.0)
    assert len(result.plan.late_nodes) == 1


@pytest.mark.parametrize("num_nodes", [1, 2, 3])
def test_tiny_instances(num_nodes):
    """N = 1, 2, 3 give defined, feasible results."""
    d = np.full((num_nodes, num_nodes), 5.0)
    np.fill_diagonal(d, 0)
    data = ProblemData.from_windows(d, [0] * num_nodes, [100] * num_nodes)
    result = solve(data)
    assert result.is_feasible()
    assert sorted(result.tour) == list(range(1, num_nodes))
    assert result.cost == (0.0 if num_nodes == 1 else 5.0 * num_nodes)


def test_bad_arguments():
    """Bad time limits, initial tours and settings raise clear errors."""
    data = read(SHARED / "Dumas" / "n20w20.001.txt")
    with pytest.raises(ValueError, match="time_limit must be positive"):
        solve(data, time_limit=0)
    with pytest.raises(ValueError, match="visits node 1 twice"):
        solve(data, initial_tour=[1] * 20)
    with pytest.raises(ValueError, match="visits node 25, customers are 1..20"):
        solve(data, initial_tour=[*range(1, 20), 25])
    with pytest.raises(ValueError, match="has 20"):
        solve(data, initial_tour=np.arange(1, 20))
    with pytest.raises(ValueError, match="as integers, got float64"):
        solve(data, initial_tour=[float(c) for c in range(1, 21)])
    with pytest.raises(ValueError, match="init must be one of"):
        solve(data, init="sideways")
    with pytest.raises(ValueError, match="needs a time_limit"):
        solve(data, params=GVNSParams(num_starts=None))
    with pytest.raises(ValueError, match="level_max must be positive"):
        GVNSParams(level_max=0)
    with pytest.raises(ValueError, match="warm_kick must be >= 0, got -1"):
        GVNSParams(warm_kick=-1)
    with pytest.raises(ValueError, match="warm_tries_per_level must be positive"):
        GVNSParams(warm_tries_per_level=0)


def test_params_from_toml(tmp_path):
    """GVNSParams load from the shipped TOML and reject unknown keys."""
    config = Path(__file__).resolve().parents[2] / "configs" / "gvns.toml"
    assert GVNSParams.from_toml(config) == GVNSParams()
    bad = tmp_path / "bad.toml"
    bad.write_text("[gvns]\nlevels = 3\n")
    with pytest.raises(ValueError, match="unknown GVNS settings"):
        GVNSParams.from_toml(bad)


def test_anytime_toml_matches_preset():
    """configs/gvns_anytime.toml is GVNSParams.anytime(), "none" standing for None."""
    config = Path(__file__).resolve().parents[2] / "configs" / "gvns_anytime.toml"
    assert GVNSParams.from_toml(config) == GVNSParams.anytime()


def test_anytime_uses_the_time_limit_and_improves_on_hard_instance():
    """With a time limit, anytime settings keep starting until it and reach the best known
    on Dumas n100w20.001 (738)."""
    data = read(SHARED / "Dumas" / "n100w20.001.txt")
    result = solve(data, time_limit=2.0, params=GVNSParams.anytime(), target_cost=738)
    assert result.cost == 738


@pytest.mark.parametrize("path", ["OhlmannThomas/n200w140.003.txt", "DaSilvaUrrutia/n400w500.001.txt"])
def test_a_time_limit_is_kept_within_two_percent_and_50_ms(path):
    """On the largest instances (where one descent from a new route outlasts the allowance)
    the search returns within 2 % + 50 ms of its limit; the kernels' load is reported apart."""
    data = read(SHARED / path)
    # 1 s, not 0.4: Ohlmann-Thomas n200w140.003's first feasible tour comes at 0.29-0.39 s,
    # so at 0.4 s one run in ten (more under load) ended without one (a clean clone did).
    limit = 1.0
    result = solve(data, time_limit=limit, params=GVNSParams.anytime())
    assert result.runtime <= limit * 1.02 + 0.05
    assert result.runtime >= limit * 0.95  # anytime: it used the time it was given
    assert result.load_seconds >= 0.0 and result.is_feasible()
