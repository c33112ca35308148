"""The loop under each safety mode: contacts in a scripted scene, the Reduced zone measured on
the simulated arm's trajectory, and the accounting of where the paused time goes."""

import numpy as np
import pytest

from forehand.hrc.arm.travel import robot_poses
from forehand.hrc.arm.ur10e import base_transform
from forehand.hrc.bench.shift_metrics import CAUSE_FIELDS, time_accounting
from forehand.hrc.cell.workcell import Workcell
from forehand.hrc.perception.hands import HandSourceConfig
from forehand.hrc.planning.contract import PlanDecision
from forehand.hrc.runtime.run import run_episode
from forehand.hrc.safety.base import tool_tips
from forehand.hrc.safety.causes import CAUSES
from forehand.hrc.safety.pfl import zone_contains
from forehand.hrc.sim.people import HandEpisode

PERFECT = HandSourceConfig.perfect()


class InOrder:
    name = "in-order"

    def plan(self, state):
        return PlanDecision(tuple(state.remaining))


@pytest.fixture(scope="module")
def workcell():
    return Workcell()


def hand_episode(workcell, seconds, where, start=0.0, fps=30.0):
    """The left hand at ``where`` from ``start`` s to the episode's end (then gone)."""
    n = int(round(seconds * fps))
    positions = np.zeros((n, 2, 3))
    positions[:, 0] = where
    present = np.zeros((n, 2), dtype=bool)
    present[int(round(start * fps)):, 0] = True
    occupancy = np.zeros((n, len(workcell.workpieces)), dtype=bool)
    return HandEpisode(positions, present, np.zeros((n, 2)), (), occupancy, fps)


def test_a_hand_on_the_arms_path_is_a_contact_and_a_reset(workcell):
    """PFL: a hand where the tool passes on its first move (seen, but PFL has no proximity
    stops and it is off the target's footprint): one contact, a protective stop held reset_seconds, then the work goes on (the hand has left)."""
    poses = robot_poses(workcell)
    middle = 0.5 * (poses[0] + poses[1])  # movej: a straight line in joint space
    where = tool_tips(middle, base_transform(workcell.robot))
    episode = hand_episode(workcell, 3.0, where)
    log = run_episode(workcell, episode, InOrder(), hand_source=PERFECT, safety_mode="pfl")
    assert log.safety_mode == "pfl" and log.contacts == 1 and log.finished
    accounting = time_accounting(log)
    reset = workcell.safety.pfl.reset_seconds
    assert accounting["paused_contact_reset_s"] == pytest.approx(reset, abs=2 * log.dt)
    assert (log.cause == CAUSES.index("contact_reset")).any()


def test_the_zone_caps_the_tcp_speed_on_the_trajectory(workcell):
    """PFL without hands: wherever the tool tip is in the collaborative zone over a step, it
    moves at most 0.25 m/s (measured from the logged joints); elsewhere it goes faster."""
    episode = hand_episode(workcell, 1.0, [0, 0, 0], start=2.0)  # nobody
    log = run_episode(workcell, episode, InOrder(), hand_source=PERFECT, safety_mode="pfl")
    tips = tool_tips(log.q, base_transform(workcell.robot))
    speed = np.linalg.norm(np.diff(tips, axis=0), axis=1) / log.dt
    inside = zone_contains(tips[:-1], workcell) & zone_contains(tips[1:], workcell)
    assert inside.any() and (~inside).any()
    assert speed[inside].max() <= workcell.safety.pfl.reduced_tcp_speed * 1.01
    assert speed[~inside].max() > 0.3
    assert time_accounting(log)["slowed_reduced_speed_s"] > 0


@pytest.mark.parametrize("mode", ["pfl", "ssm", "strict"])
def test_the_paused_time_adds_up_over_causes_and_phases(workcell, mode):
    piece = workcell.workpieces[0]  # the first target: a functional hold in every mode
    episode = hand_episode(workcell, 4.0, [*piece.position, 0.07], start=0.5)
    log = run_episode(workcell, episode, InOrder(), hand_source=PERFECT, safety_mode=mode)
    accounting = time_accounting(log)
    assert set(accounting) == set(CAUSE_FIELDS)
    paused = log.paused.sum() * log.dt
    causes = sum(accounting[f"paused_{c}_s"] for c in CAUSES[1:5])
    phases = sum(accounting[f"paused_{p}_s"] for p in ("idle", "moving", "dwelling"))
    assert paused > 0 and causes == pytest.approx(paused) and phases == pytest.approx(paused)
    assert log.paused_seconds == pytest.approx(paused, abs=3 * log.dt)


def test_ssm_no_hands_runs_at_full_speed(workcell):
    """Without hands SSM only applies the Stopping Time limit (the default moves stop within
    it): the makespan is strict's."""
    episode = hand_episode(workcell, 1.0, [0, 0, 0], start=2.0)
    ssm = run_episode(workcell, episode, InOrder(), hand_source=PERFECT, safety_mode="ssm")
    strict = run_episode(workcell, episode, InOrder(), hand_source=PERFECT, safety_mode="strict")
    assert ssm.makespan == pytest.approx(strict.makespan) and ssm.paused_seconds == 0


def test_ssm_keeps_the_separation_on_held_out_shift_1000000_under_gate_first():
    """Regression (the held-out benchmark, gate-first, two violations within 2.0 m/s): the step
    where the supervisor cut the slider (0.6 -> 0.12) for a hand coming in was audited at the
    old speed for a whole check period, and a hand lost off the person's edge that came in under
    the arm was forgotten after lost_seconds (the arm resumed 7.6 cm from it)."""
    from forehand.hrc.bench.shift_metrics import shift_metrics
    from forehand.hrc.cell.layouts import make_layout
    from forehand.hrc.scenario.shift import ShiftConfig, run_shift

    seed = 1_000_000
    run = run_shift(make_layout(seed), seed, "gate-first", ShiftConfig(units=8), safety_mode="ssm")
    metrics = shift_metrics(run)
    assert metrics.finished and metrics.violations == 0 and metrics.fast_hand_violations == 0
