"""Planning with probabilities: occupancy windows at a risk level, orders by expected cost."""

from dataclasses import dataclass

import numpy as np
import pytest

from forehand.forecasting.forecast import WorkpieceOccupancy
from forehand.hrc.planning.contract import PlanningState
from forehand.hrc.planning.probabilistic import ProbabilisticConfig, ProbabilisticPlanner

NO_HANDS = np.full((2, 3), np.nan)
TIMES = np.arange(0.1, 8.01, 0.1)


@dataclass
class Forecast:
    t0: float
    occupancy: WorkpieceOccupancy
    futures: list


def hands_on(cell, piece):
    """A future: the left hand on ``piece`` for the whole 8 s (None: no hands in view)."""
    points = np.full((len(TIMES), 2, 3), np.nan)
    if piece is not None:
        points[:, 0] = [*cell.workpieces[piece].position, 0.03]
    return points


def forecast(cell, busy=None, futures=((1.0, None),)):
    p = np.zeros((len(cell.workpieces), 32))
    for w, (a, b, prob) in (busy or {}).items():
        p[w, a:b] = prob
    return Forecast(0.0, WorkpieceOccupancy(p), [(w, hands_on(cell, k), TIMES) for w, k in futures])


def state(robot_q=None):
    return PlanningState(0.0, 0, (0, 1, 2, 3), NO_HANDS, robot_q=robot_q)


def test_a_bin_is_busy_from_the_risk_level_on(cell):
    likely = forecast(cell, {0: (0, 12, 0.8)})  # workpiece 0: 80 % occupied for 3 s
    cautious = ProbabilisticPlanner(cell, predict=lambda now: likely).plan(state())
    assert cautious.order[0] != 0
    assert cautious.planned_starts[cautious.order.index(0)] >= 3.0 - 1e-9
    bold = ProbabilisticPlanner(cell, predict=lambda now: likely,
                                settings=ProbabilisticConfig(risk=0.9)).plan(state())  # fmt: skip
    assert bold.order[0] == 0  # 80 % is below its risk level: free, and nearest the start


def test_a_workpiece_gets_a_window_between_two_busy_runs(cell):
    p = np.zeros((4, 32))
    p[:, :4] = 0.9  # everything busy for the first second...
    p[1, 20:] = 0.9  # ...and workpiece 1 again from 5 s to 8 s: windows [1, 3] and [8, inf)
    only = Forecast(0.0, WorkpieceOccupancy(p), [(1.0, hands_on(cell, None), TIMES)])
    planner = ProbabilisticPlanner(cell, predict=lambda now: only)
    service = cell.workpieces[1].service_time
    assert planner._issue(state()) is None  # fetches the forecast
    instance = planner._instance(state(), planner._start_matrix(state()), [])
    windows = instance.cycles[0].windows[2]  # node 2 = workpiece 1
    assert windows[0] == pytest.approx((1.0, 5.0 - service)) and windows[1][0] == 8.0
    decision = planner.plan(state())
    for w, start in zip(decision.order, decision.planned_starts):
        end = start + cell.workpieces[w].service_time
        assert start >= 1.0 - 1e-9  # nothing is served while every workpiece is busy
        if w == 1:
            assert end <= 5.0 + 1e-9 or start >= 8.0 - 1e-9


def test_rollouts_weigh_futures_by_their_probability(cell):
    home = np.array(cell.robot.home_joints)
    free = ProbabilisticPlanner(cell, predict=lambda now: forecast(cell)).plan(state(home))
    first = free.order[0]  # with nobody in the way
    likely = forecast(cell, futures=((0.7, first), (0.3, None)))
    assert ProbabilisticPlanner(cell, predict=lambda now: likely).plan(state(home)).order[0] \
        != first  # fmt: skip
    unlikely = forecast(cell, futures=((0.1, first), (0.9, None)))  # below min_future_weight
    assert ProbabilisticPlanner(cell, predict=lambda now: unlikely).plan(state(home)).order[0] \
        == first  # fmt: skip


def test_bad_forecasts_are_refused_or_fall_back(cell):
    planner = ProbabilisticPlanner(cell)
    assert "no probabilistic forecast" in planner.plan(state()).note
    none = ProbabilisticPlanner(cell, predict=lambda now: None).plan(state())
    assert none.extras["fallback"] == "reactive"
    bad = forecast(cell, futures=((-1.0, None),))
    with pytest.raises(ValueError, match="future probabilities"):
        ProbabilisticPlanner(cell, predict=lambda now: bad).plan(state())
    wrong = Forecast(0.0, WorkpieceOccupancy(np.zeros((3, 32))), [(1.0, hands_on(cell, None),
                                                                    TIMES)])  # fmt: skip
    with pytest.raises(ValueError, match="occupancy has 3 workpieces, the workcell 4"):
        ProbabilisticPlanner(cell, predict=lambda now: wrong).plan(state())
    with pytest.raises(ValueError, match="probabilistic.risk must be in"):
        ProbabilisticConfig(risk=0.0)
