"""The penalised ILS: its time-warp bookkeeping against a schedule from scratch, its moves, and
what it reaches that the GVNS does not."""

from pathlib import Path

import numpy as np
import pytest

from forehand.sequencing import GVNSParams, ProblemData, evaluate, read, solve
from forehand.sequencing import _penalised as P
from forehand.sequencing._timing import TOL

SHARED = Path(__file__).resolve().parents[3] / "shared" / "tsptw"


def warp_from_scratch(route, D, ready, late):
    """Total time warp of a route, one arrival at a time (each late arrival pulled back)."""
    t, warp = ready[0], 0.0
    for u, v in zip(route[:-1], route[1:]):
        t += D[u, v]
        if t > late[v]:
            warp += t - late[v]
            t = late[v]
        t = max(t, ready[v])
    return warp


def arrays(data: ProblemData):
    ready = np.ascontiguousarray(data.ready)
    late = np.ascontiguousarray(data.due) + TOL
    return data.durations, ready, late


def state(route, D, ready, late):
    size = route.shape[0]
    ft, fw, fd, fb, sw, sl = (np.empty(size) for _ in range(6))
    pos = np.empty(size - 1, dtype=np.int64)
    P._refresh(route, pos, 0, size - 1, D, ready, late, ft, fw, fd, fb, sw, sl)
    return pos, (ft, fw, fd, fb, sw, sl)


@pytest.fixture(scope="module")
def wide():
    return read(SHARED / "GendreauDumasExtended" / "n80w200.001.txt")


def random_route(rng, data):
    return np.array([0, *rng.permutation(np.arange(1, data.num_nodes)), 0], dtype=np.int64)


def test_prefix_and_suffix_agree_on_the_warp_and_on_feasibility(wide):
    """The prefix schedule's warp, the suffix segment data's warp (Vidal's concatenation) and
    a schedule from scratch agree on random (late) tours; zero warp is `evaluate`'s feasible."""
    D, ready, late = arrays(wide)
    rng = np.random.default_rng(0)
    for _ in range(20):
        route = random_route(rng, wide)
        _, (ft, fw, fd, fb, sw, sl) = state(route, D, ready, late)
        expected = warp_from_scratch(route, D, ready, late)
        assert expected > 0
        assert fw[-1] == pytest.approx(expected, rel=1e-12)
        assert sw[0] == pytest.approx(expected, rel=1e-9)
        assert fd[-1] == pytest.approx(evaluate(wide, tuple(route[1:-1])).cost)
    best = np.array([0, *solve(wide, seed=0).plan.tour, 0], dtype=np.int64)
    _, (ft, fw, *_rest) = state(best, D, ready, late)
    assert fw[-1] == 0.0 and evaluate(wide, tuple(best[1:-1])).feasible


def test_every_move_prices_the_warp_of_the_tour_it_makes(wide):
    """Block moves (both directions, 1-3 customers), swaps and reversals: the warp each
    evaluation returns is the warp of the tour after the move, from scratch."""
    D, ready, late = arrays(wide)
    rng = np.random.default_rng(1)
    last = wide.num_nodes
    for _ in range(300):
        route = random_route(rng, wide)
        _, (ft, fw, fd, fb, sw, sl) = state(route, D, ready, late)
        i, j = sorted(rng.choice(np.arange(1, last), size=2, replace=False))
        moved = route.copy()
        moved[i], moved[j] = moved[j], moved[i]
        warp = P._swap_warp(route, i, j, np.inf, D, ready, late, ft, fw, sw, sl)
        assert warp == pytest.approx(warp_from_scratch(moved, D, ready, late), rel=1e-9)
        assert P._swap_delta(route, i, j, D) == pytest.approx(
            D[moved[:-1], moved[1:]].sum() - D[route[:-1], route[1:]].sum()
        )
        reversed_ = route.copy()
        reversed_[i : j + 1] = route[i : j + 1][::-1]
        warp = P._reversal_warp(route, i, j, np.inf, D, ready, late, ft, fw, sw, sl)
        assert warp == pytest.approx(warp_from_scratch(reversed_, D, ready, late), rel=1e-9)
        assert P._reversal_delta(route, i, j, D, fd, fb) == pytest.approx(
            D[reversed_[:-1], reversed_[1:]].sum() - D[route[:-1], route[1:]].sum()
        )
        length = int(rng.integers(1, 4))
        start = int(rng.integers(1, last - length + 1))
        targets = [t for t in range(0, last) if not start - 1 <= t <= start + length - 1]
        target = int(rng.choice(targets))
        warp = P._block_move_warp(route, start, length, target, np.inf, D, ready, late, ft, fw,
                                  sw, sl)  # fmt: skip
        block_moved = route.copy()
        P._apply_block_move(block_moved, start, length, target)
        assert sorted(block_moved) == sorted(route)
        assert warp == pytest.approx(warp_from_scratch(block_moved, D, ready, late), rel=1e-9)


def test_ruin_and_recreate_keeps_a_permutation_and_its_bookkeeping(wide):
    D, ready, late = arrays(wide)
    rng = np.random.default_rng(2)
    neighbours = P.granular_neighbours(D, ready, late, 20)
    assert neighbours.shape == (wide.num_nodes, 20)
    assert not np.any(neighbours[1:] == 0)  # the depot is nobody's neighbour
    assert not np.any(neighbours[1:] == np.arange(1, wide.num_nodes)[:, None])
    P.seed(np.uint32(3))
    for removed in (1, 5, 15):
        route = random_route(rng, wide)
        pos, (ft, fw, fd, fb, sw, sl) = state(route, D, ready, late)
        active = np.zeros(wide.num_nodes, dtype=np.bool_)
        P.ruin_recreate(route, pos, removed, neighbours, 1.0, D, ready, late, ft, fw, fd, fb, sw,
                        sl, active)  # fmt: skip
        assert route[0] == 0 and route[-1] == 0
        assert sorted(route[1:-1]) == list(range(1, wide.num_nodes))
        assert np.all(pos[route[1:-1]] == np.arange(1, wide.num_nodes))
        assert active.sum() == removed
        assert fw[-1] == pytest.approx(warp_from_scratch(route, D, ready, late), rel=1e-9)
        assert sw[0] == pytest.approx(fw[-1], rel=1e-9)


def test_the_ils_reaches_the_best_known_tour_the_gvns_cannot(wide):
    """Gendreau n80w200.001: the GVNS's 492-tour is a local optimum for every feasible swap
    and block move (30 starts end there on seeds 1-7; seed 0 reaches 490); the penalised ILS
    from a random, late tour reaches the best-known 490."""
    assert solve(wide, seed=1, params=GVNSParams(num_starts=30)).cost > 490
    D, ready, late = arrays(wide)
    route = random_route(np.random.default_rng(1), wide)
    P.seed(np.uint32(1))
    history = np.zeros(64), np.zeros(64)
    neighbours = P.granular_neighbours(D, ready, late, 20)
    cost, n_hist, iterations = P.penalised_ils(route, D, ready, late, neighbours, P.now() + 60.0,
                                               490.0, 15, 300, 10_000, 0.65, 1.0, P.now(),
                                               *history, 0, np.inf)  # fmt: skip
    assert cost == 490.0
    plan = evaluate(wide, tuple(route[1:-1]))
    assert plan.feasible and plan.cost == 490.0
    assert history[1][n_hist - 1] == 490.0 and iterations > 1


def test_two_window_customers_are_left_to_the_gvns():
    """The ILS handles single windows only; a timed run with two-window customers still ends
    with a feasible tour (the GVNS's) within its limit."""
    rng = np.random.default_rng(4)
    xy = rng.uniform(0, 100, size=(15, 2))
    d = np.floor(np.linalg.norm(xy[:, None] - xy[None], axis=-1))
    windows = [((0.0, 10_000.0),)] + [((0.0, 300.0), (600.0, 2000.0)) for _ in range(14)]
    data = ProblemData(d, windows)
    assert data.has_multiple_windows
    result = solve(data, time_limit=0.3, params=GVNSParams.anytime())
    assert result.is_feasible() and result.runtime <= 0.3 * 1.02 + 0.05


@pytest.mark.parametrize(
    "change, message",
    [
        (dict(ils_after=1.0), "ils_after must be in"),
        (dict(ils_after=-0.1), "ils_after must be in"),
        (dict(ils_neighbours=0), "ils_neighbours must be positive"),
        (dict(ils_max_remove=0), "ils_max_remove must be positive"),
        (dict(ils_patience=0), "ils_patience must be positive"),
    ],
)
def test_bad_ils_settings_are_refused(change, message):
    with pytest.raises(ValueError, match=message):
        GVNSParams.anytime(**change)
