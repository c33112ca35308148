"""Shifts: the loop on a job stream, the person reacting to the robot, paired planners, forecasts."""

import math

import numpy as np
import pytest

from forehand.hrc.bench.shift_metrics import shift_metrics
from forehand.hrc.cell.layouts import LayoutFamily, make_layout
from forehand.hrc.planning.priority import PriorityPlanner
from forehand.hrc.runtime.specs import FORECASTS, parse_planner
from forehand.hrc.scenario.shift import ShiftConfig, run_shift
from forehand.hrc.scenario.shift_forecasts import HORIZON, make_forecast

WORKCELL = make_layout(5, LayoutFamily(kinds=("row",), workpieces=(4, 4)))
SHORT = ShiftConfig(units=2, max_seconds=120.0)


@pytest.fixture(scope="module")
def reactive_run():
    return run_shift(WORKCELL, 11, "reactive", SHORT)


def test_the_robot_inspects_every_release_once_and_finishes_home(reactive_run):
    run = reactive_run
    log, board = run.log, run.board
    assert log.finished and board.finished
    assert len(log.visits) == len(board.released) == 2 * SHORT.units
    released = [w for w, _ in board.released]
    assert sorted(v.workpiece for v in log.visits) == sorted(released)
    for visit in log.visits:  # each inspection after its release (loop clock = shift - warm-up)
        times = [t - run.warmup for w, t in board.released if w == visit.workpiece]
        assert any(t <= visit.arrival + 1e-9 for t in times)
    metrics = shift_metrics(run)
    assert metrics.inspections == 4
    assert math.isclose(metrics.throughput, 4 / (metrics.time_to_finish / 60))
    assert 0 <= metrics.person_waiting <= metrics.person_idle <= 1
    assert 0 <= metrics.concurrent <= 1 and 0 <= metrics.robot_paused <= 1


def test_every_planner_meets_the_same_person_until_the_robot_makes_a_difference(reactive_run):
    other = run_shift(WORKCELL, 11, "static", SHORT)
    warm = int(round(SHORT.warmup_seconds * 30))
    a, b = np.array(reactive_run.worker.history), np.array(other.worker.history)
    assert np.array_equal(a[: warm + 1], b[: warm + 1])  # the warm-up: the robot not yet moving
    assert reactive_run.worker.person == other.worker.person


def test_a_person_who_cannot_finish_in_time_leaves_the_shift_unfinished():
    run = run_shift(WORKCELL, 11, "reactive", ShiftConfig(units=6, max_seconds=15.0))
    metrics = shift_metrics(run)
    assert not metrics.finished and math.isnan(metrics.time_to_finish)
    assert metrics.seconds == pytest.approx(15.0, abs=0.05)


def test_planner_specs_are_checked():
    assert parse_planner("proactive:routine") == ("proactive", "routine")
    assert parse_planner("reactive") == ("reactive", None)
    with pytest.raises(ValueError, match="proactive needs a forecast"):
        parse_planner("proactive")
    with pytest.raises(ValueError, match="unknown planner 'oracle'"):
        parse_planner("oracle")


def test_forecasts_cover_the_horizon_in_loop_time_and_knowable_is_the_observable_motion():
    seen = {}

    def factory(wc, worker, board, hands):
        forecasts = {n: make_forecast(n, wc, worker, board, hands, SHORT.warmup_seconds)
                     for n in FORECASTS}  # fmt: skip

        class Probe(PriorityPlanner):
            def plan(self, state):
                if 2.0 <= state.time and not seen:
                    for name, forecast in forecasts.items():
                        seen[name] = forecast(state.time)
                    model = forecasts["routine"].manipulation_model()
                    seen["committed"] = worker.observable_committed(model)
                    seen["now"] = state.time
                return super().plan(state)

        return Probe(wc, "fifo")

    run_shift(
        WORKCELL, 11, "probe", ShiftConfig(units=1, max_seconds=30.0), planner_factory=factory
    )
    now = seen["now"]
    for name in FORECASTS:
        points, times = seen[name]
        assert points.shape == (len(times), 2, 3)
        assert times[0] > now - 1e-9 and times[-1] == pytest.approx(now + HORIZON, abs=0.11)
        assert np.all(np.diff(times) > 0)
    points, times = seen["knowable"]
    for h, committed in enumerate(seen["committed"]):
        k = min(len(committed), 3 * len(times))
        assert np.allclose(points[: k // 3, h], committed[2:k:3])  # every third frame



def test_priority_rules_order_the_pending_workpieces():
    from forehand.hrc.planning.contract import PlanningState

    state = PlanningState(
        time=1.0, robot_node=0, remaining=(3, 0, 2), hands_now_m=np.full((2, 3), np.nan)
    )
    assert PriorityPlanner(WORKCELL, "fifo").plan(state).order == (3, 0, 2)
    assert PriorityPlanner(WORKCELL, "rank", rank=(2, 1, 0, 3)).plan(state).order == (2, 0, 3)
    needed = PriorityPlanner(WORKCELL, "needed", sequence=(0, 1, 2, 3), needed_after=lambda: 1)
    assert needed.plan(state).order == (2, 3, 0)
    delayed = PriorityPlanner(WORKCELL, "fifo", delay=1.5)
    assert delayed.plan(state).depart_at == pytest.approx(2.5)
    later = PlanningState(
        time=2.0, robot_node=0, remaining=(3,), hands_now_m=np.full((2, 3), np.nan)
    )
    assert delayed.plan(later).depart_at == pytest.approx(2.5)  # from when it became idle
    with pytest.raises(ValueError, match="needs a permutation"):
        PriorityPlanner(WORKCELL, "rank", rank=(0, 0, 1, 2))


def test_the_video_forecaster_plans_on_the_shifts_frames_from_the_start():
    pytest.importorskip("torch")
    from forehand.hrc.runtime.specs import default_checkpoint

    if not default_checkpoint().is_file():
        pytest.skip("no default forecaster in this checkout")
    run = run_shift(WORKCELL, 11, "proactive:default", ShiftConfig(units=1, max_seconds=60.0))
    assert run.log.finished and len(run.log.visits) == 2
    # the warm-up gives the forecaster its 2 s of frames: no decision falls back to reactive
    assert all("fallback" not in d.extras for _, d in run.log.decisions)


def test_shift_frames_render_only_what_has_happened():
    from forehand.hrc.scenario.episode_frames import with_image_size
    from forehand.hrc.scenario.shift_frames import ShiftFrames
    from forehand.hrc.sim.worker import JobBoard, Worker, draw_person

    cell = with_image_size(WORKCELL, (160, 120))
    worker = Worker(cell, draw_person(2, cell), JobBoard(1), seed=2)
    worker.advance_to(10)
    frames = ShiftFrames(cell, worker, [], warm=90)
    assert frames.shape == (10, 120, 160, 3)
    images = frames[np.array([0, 9])]
    assert images.shape == (2, 120, 160, 3) and images.dtype == np.uint8
    assert frames[9].shape == (120, 160, 3)
    with pytest.raises(IndexError, match="not simulated yet"):
        frames[np.array([10])]
    frames.close()
