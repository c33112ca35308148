"""The job as the cell knows it: release times and the gate in the planning state; gate-first."""

import numpy as np
import pytest

from forehand.hrc.cell.layouts import LayoutFamily, make_layout
from forehand.hrc.planning.contract import PlanningState
from forehand.hrc.planning.priority import PriorityPlanner
from forehand.hrc.runtime.specs import parse_planner
from forehand.hrc.scenario.shift import ShiftConfig, run_shift
from forehand.hrc.sim.worker import WAITING, WORKING

WORKCELL = make_layout(5, LayoutFamily(kinds=("row",), workpieces=(4, 4)))


@pytest.fixture(scope="module")
def probed():
    """A short shift under a slow robot (it waits 4 s before every move), so that the person
    waits for it; per plan the state and what the simulated person is doing then."""
    seen = []

    def factory(wc, worker, board, hands):
        class Probe(PriorityPlanner):
            def plan(self, state):
                units = [u for u in worker.units if u.gated(board)]
                seen.append((state, units[0].workpiece if units else None,
                             worker.states[-1] if worker.states else None, worker._wanted,
                             {w: board.released_at(w) for w in board.pending()}))  # fmt: skip
                return super().plan(state)

        return Probe(wc, "fifo", delay=4.0)

    run = run_shift(WORKCELL, 3, "probe", ShiftConfig(units=3, max_seconds=120.0),
                    planner_factory=factory)  # fmt: skip
    return run, seen


def test_the_state_carries_release_times_aligned_with_remaining(probed):
    run, seen = probed
    assert any(state.remaining for state, *_ in seen)
    for state, _, _, _, released in seen:
        assert len(state.released_at) == len(state.remaining)
        for w, t in zip(state.remaining, state.released_at):
            assert t == pytest.approx(released[w] - run.warmup)  # loop clock
            assert t <= state.time + 1e-9


def test_the_gate_is_the_pending_piece_the_person_waits_for_now(probed):
    _, seen = probed
    gates = [s.gate for s, *_ in seen if s.gate is not None]
    assert gates, "the person never waited for an inspection: the probe shows nothing"
    for state, gated_piece, person_state, wanted, _ in seen:
        if state.gate is None:
            continue
        assert state.gate in state.remaining
        assert person_state in (WAITING, WORKING)  # waiting, or the other hand still busy
        # a mid-unit inspection first, else the piece their next unit needs
        assert state.gate == (gated_piece if gated_piece is not None else wanted)
    # and when a unit is gated on a pending inspection, the state says so
    for state, gated_piece, _, _, _ in seen:
        if gated_piece is not None and gated_piece in state.remaining:
            assert state.gate == gated_piece


def test_a_jobs_object_without_the_job_fields_gives_an_empty_view():
    from forehand.hrc.runtime.jobs import job_view

    class Bare:
        def pending(self):
            return (1, 2)

    assert job_view(Bare(), [1, 2]) == ((), None)
    assert job_view(None, []) == ((), None)


def _state(remaining, released, gate):
    return PlanningState(time=10.0, robot_node=0, remaining=remaining,
                         hands_now_m=np.full((2, 3), np.nan), released_at=released, gate=gate)  # fmt: skip


def test_gate_first_serves_the_gate_then_first_released_first():
    planner = PriorityPlanner(WORKCELL, "gate")
    assert planner.plan(_state((3, 0, 2), (4.0, 1.0, 2.0), 2)).order == (2, 0, 3)
    assert planner.plan(_state((3, 0, 2), (4.0, 1.0, 2.0), None)).order == (0, 2, 3)
    assert planner.plan(_state((3, 0, 2), (), 0)).order == (0, 3, 2)  # no times: release order
    assert parse_planner("gate-first") == ("priority", "gate")


def test_the_needed_rule_puts_the_piece_needed_now_first():
    # the person is at workpiece 2 (waiting for its mid-unit inspection): 2 first, then 3, 0
    needed = PriorityPlanner(WORKCELL, "needed", sequence=(0, 1, 2, 3), needed_after=lambda: 2)
    assert needed.plan(_state((0, 3, 2), (), None)).order == (2, 3, 0)
    between = PriorityPlanner(WORKCELL, "needed", sequence=(1, 0, 2, 3), needed_after=lambda: None)
    assert between.plan(_state((3, 0, 1), (), None)).order == (1, 0, 3)


def test_gate_first_runs_a_shift_from_its_spec():
    run = run_shift(WORKCELL, 11, "gate-first", ShiftConfig(units=2, max_seconds=120.0))
    assert run.log.finished and run.log.planner == "gate-first"


def test_the_knowable_motion_is_not_the_drawn_one():
    """A reach in flight: the observable extrapolation ends at the step's nominal place and
    lasts the model's time, where the person's drawn motion ends at their aim after their own
    reach and manipulation times."""
    from forehand.hrc.sim.worker import JobBoard, Worker, draw_person

    worker = Worker(WORKCELL, draw_person(4, WORKCELL), JobBoard(2), seed=4)
    model = lambda hand, step: 1.0  # noqa: E731  (a model's manipulation seconds)
    for frame in range(1, 600):
        worker.advance_to(frame)
        flying = [h for h, hand in enumerate(worker.hands) if hand.step is not None
                  and hand.arrive_in > 2 and hand.unit.steps[hand.step][3] >= 0]  # fmt: skip
        if flying:
            break
    assert flying, "no reach to a workpiece in 20 s"
    h = flying[0]
    hand = worker.hands[h]
    nominal = np.asarray(hand.unit.steps[hand.step][2])
    drawn = worker.committed()[h]
    known = worker.observable_committed(model)[h]
    assert np.allclose(known[-1], nominal)  # the work instruction's place
    assert not np.allclose(drawn[hand.arrive_in - 1], nominal)  # the person's aim differs
    reach = len(known) - 30
    assert len(known[reach:]) == 30 and np.allclose(known[reach:], nominal)  # 1.0 s there
