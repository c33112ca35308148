"""The simulation-time collaboration loop with a trivial planner, and its safety property."""

import math

import numpy as np
import pytest

from forehand.hrc.arm.travel import travel_time_matrix
from forehand.hrc.cell.workcell import Workcell
from forehand.hrc.perception.hands import HandSourceConfig
from forehand.hrc.planning.contract import PlanDecision
from forehand.hrc.planning.planners import OraclePlanner
from forehand.hrc.runtime.run import observed_hands, oracle_truth, run_episode, true_future
from forehand.hrc.safety.supervisor import SafetyConfig
from forehand.hrc.sim.people import HandEpisode, generate_episode

PERFECT = HandSourceConfig.perfect()  # the truth at once: exact expectations


class InOrder:
    name = "in-order"

    def __init__(self):
        self.states = []

    def plan(self, state):
        self.states.append(state)
        return PlanDecision(tuple(state.remaining))


class AvoidHands:
    """Visits workpieces far from the hands seen now first."""

    name = "avoid-hands"

    def __init__(self, workcell):
        self.centres = np.array([w.position for w in workcell.workpieces])

    def plan(self, state):
        hands = state.hands_now_m[~np.isnan(state.hands_now_m[:, 0]), :2]
        near = [
            len(hands) > 0 and np.linalg.norm(hands - self.centres[w], axis=1).min() < 0.2
            for w in state.remaining
        ]
        order = sorted(state.remaining, key=lambda w: (near[state.remaining.index(w)], w))
        return PlanDecision(tuple(order))


class Shuffled:
    name = "bad"

    def plan(self, state):
        return PlanDecision((0, 0))


@pytest.fixture(scope="module")
def workcell():
    return Workcell()


def still_hand(workcell, seconds, start, where, fps=30.0):
    """An episode with the left hand appearing at ``where`` at ``start`` s and staying."""
    n = int(round(seconds * fps))
    positions = np.zeros((n, 2, 3))
    positions[:, 0] = where
    present = np.zeros((n, 2), dtype=bool)
    present[int(round(start * fps)) :, 0] = True
    occupancy = np.zeros((n, len(workcell.workpieces)), dtype=bool)
    return HandEpisode(positions, present, np.zeros((n, 2)), (), occupancy, fps)


def test_no_hands_makespan_is_the_travel_time_sum(workcell):
    """Without hands the robot visits every workpiece once, in order, and is home at the sum."""
    planner = InOrder()
    log = run_episode(
        workcell, still_hand(workcell, 1.0, 5.0, [0, 0, 0]), planner, hand_source=PERFECT,
        safety_mode="strict",  # pfl would slow the arm in the collaborative zone
    )
    durations = travel_time_matrix(workcell)
    route = [0, 1, 2, 3, 4, 0]
    expected = sum(durations[a, b] for a, b in zip(route, route[1:]))
    assert log.finished and log.makespan == pytest.approx(expected, abs=1e-6)
    assert [v.workpiece for v in log.visits] == [0, 1, 2, 3]
    for visit, piece in zip(log.visits, workcell.workpieces):
        assert visit.service_start == visit.arrival
        assert visit.end - visit.service_start == pytest.approx(piece.service_time)
    np.testing.assert_allclose(log.q[-1], workcell.robot.home_joints, atol=1e-12)
    assert log.safety_stops == 0 and log.paused_seconds == 0 and math.isinf(log.min_distance)
    assert len(log.solve_seconds) == len(log.decisions) == len(planner.states)
    assert planner.states[0].robot_node == 0 and planner.states[0].remaining == (0, 1, 2, 3)


def test_oracle_truth_is_the_dense_future_and_states_carry_none(workcell):
    """The oracle's truth (its constructor's) is the true hands every 3 frames for 8 s; the
    planning state carries only what perception and the forecaster give."""
    episode = generate_episode(workcell, duration_s=6.0, rng=3)
    planner = InOrder()
    calls = []
    run_episode(workcell, episode, planner, forecast_fn=lambda t: calls.append(t), max_seconds=3,
                hand_source=PERFECT)  # fmt: skip
    assert not hasattr(planner.states[0], "true_future_m")
    future, times = oracle_truth(episode)(0.0)
    assert future.shape == (80, 2, 3) and times.shape == (80,)
    np.testing.assert_allclose(times[:3], np.array([1, 4, 7]) / 30)
    np.testing.assert_array_equal(future[5], observed_hands(episode, 16))
    assert calls == [s.time for s in planner.states]
    future, times = true_future(episode, episode.num_frames)
    assert np.isnan(future).all() and math.isnan(times[-1])


def test_robot_waits_for_a_hand_on_its_target(workcell):
    """A hand resting on the first workpiece holds the robot on its final approach (not at
    home) until the episode (and hand) ends."""
    piece = workcell.workpieces[0]
    episode = still_hand(workcell, 6.0, 0.0, [*piece.position, 0.07])
    log = run_episode(workcell, episode, InOrder(), hand_source=PERFECT, safety_mode="strict")
    assert log.finished and log.visits[0].workpiece == 0
    assert log.visits[0].arrival > 6.0
    # stopped, then allowed only slow creeps (speed and separation monitoring), never there
    assert log.safety_stops >= 1 and log.separation_violations == 0
    first_hold = int(np.argmax(log.paused))
    assert 0 < first_hold and log.times[first_hold] < 3.0  # it set off, slowed, then stopped
    assert np.any(log.q[first_hold] != log.q[0])
    # between the first hold and the hand's leaving the arm is held or creeps at a tenth of
    # its speed or less; it is not on the workpiece before the hand has gone
    assert log.paused_seconds >= 0.5 * (6.0 - log.times[first_hold])


def test_paused_robot_is_retargeted(workcell):
    """A hand arriving at the target while the robot moves: the planner's new first is taken."""
    piece = workcell.workpieces[0]
    episode = still_hand(workcell, 30.0, 0.5, [*piece.position, 0.07])
    log = run_episode(
        workcell, episode, AvoidHands(workcell), planning_period=0.5, hand_source=PERFECT
    )
    assert [v.workpiece for v in log.visits][0] != 0
    assert 0 not in [v.workpiece for v in log.visits][:3]


def test_bad_order_is_rejected(workcell):
    """An order that is not a permutation of the remaining workpieces names the planner."""
    with pytest.raises(ValueError, match="'bad'"):
        run_episode(
            workcell, still_hand(workcell, 1.0, 5.0, [0, 0, 0]), Shuffled(), hand_source=PERFECT
        )


@pytest.mark.parametrize(
    "seed, planner", [(seed, "in-order") for seed in range(6)] + [(0, "oracle"), (1, "oracle")]
)
def test_safety_property(workcell, seed, planner):
    """With random hands, seen through the default (noisy, late, occluded) tracker, no link
    ever touches a hand and the arm never moves closer than it could stop (no separation
    violation); whenever a reported hand is within the static clearances the robot is held, and
    an arm that still moves then is braking; also with a planner that re-targets moving
    robots (the oracle)."""
    config = SafetyConfig()
    episode = generate_episode(workcell, duration_s=20.0, rng=seed)
    chosen = (
        InOrder() if planner == "in-order" else OraclePlanner(workcell, truth=oracle_truth(episode))
    )
    log = run_episode(workcell, episode, chosen, supervisor_config=config, safety_mode="strict")
    assert log.finished and sorted(v.workpiece for v in log.visits) == [0, 1, 2, 3]
    assert log.true_min_distance > 0 and log.separation_violations == 0
    moving = np.any(log.q[1:] != log.q[:-1], axis=1)
    close = (log.distance[:-1] < config.distance) | (
        log.target_distance[:-1] < config.target_distance
    )
    assert np.all(log.paused[:-1][close])
    speed = np.abs(log.qd).max(axis=1)
    assert np.all(speed[1:][moving & close] <= speed[:-1][moving & close] + 1e-9)  # braking


class TurnAway:
    """Orders 0 first, then, from ``at`` s on, 3 first with ``retarget`` (a planner that found
    workpiece 0 busy); optionally asks an idle robot to wait until ``depart``."""

    name = "turn-away"

    def __init__(self, at, retarget=True, depart=None):
        self.at, self.retarget_flag, self.depart = at, retarget, depart

    def plan(self, state):
        order = list(state.remaining)
        if state.time >= self.at and 3 in order:
            order.remove(3)
            order.insert(0, 3)
            return PlanDecision(tuple(order), retarget=self.retarget_flag)
        return PlanDecision(tuple(order), depart_at=self.depart)


def test_retarget_turns_a_moving_robot_without_a_pause(workcell):
    """A decision with ``retarget`` re-targets a robot mid-move (no supervisor hold needed);
    without it the robot keeps its target."""
    empty = still_hand(workcell, 1.0, 5.0, [0, 0, 0])
    log = run_episode(workcell, empty, TurnAway(at=0.5), planning_period=0.5, hand_source=PERFECT)
    assert [v.workpiece for v in log.visits][0] == 3 and log.safety_stops == 0
    assert np.any(log.target[: int(0.5 * 30)] == 0)  # it was on its way to 0 first
    kept = run_episode(
        workcell, empty, TurnAway(at=0.5, retarget=False), planning_period=0.5, hand_source=PERFECT
    )
    assert [v.workpiece for v in kept.visits][0] == 0


def test_idle_robot_sets_off_at_depart_at(workcell):
    """An idle robot waits where it is until the decision's ``depart_at``."""
    empty = still_hand(workcell, 1.0, 5.0, [0, 0, 0])
    log = run_episode(workcell, empty, TurnAway(at=math.inf, depart=1.5), hand_source=PERFECT)
    moving = np.flatnonzero(np.any(log.q[1:] != log.q[:-1], axis=1))
    assert log.times[moving[0]] == pytest.approx(1.5, abs=1.0 / 30 + 1e-9)
    assert log.finished and log.safety_stops == 0


def test_a_planner_that_always_wants_to_wait_longer_cannot_keep_the_robot_idle():
    """Every replan asks to set off 1 s from now; the wait begun is not extended."""

    class Procrastinator:
        name = "procrastinator"

        def plan(self, state):
            return PlanDecision(tuple(state.remaining), depart_at=state.time + 1.0)

    workcell = Workcell()
    episode = generate_episode(workcell, duration_s=40.0, rng=3)
    log = run_episode(workcell, episode, Procrastinator(), planning_period=0.25,
                      hand_source=PERFECT)  # fmt: skip
    assert log.finished
    departed = log.times[np.flatnonzero(log.target >= 0)[0]]
    assert departed == pytest.approx(1.0, abs=log.dt + 1e-9)  # after the first wait, not never
