"""The clairvoyant reference's shortcuts give exactly what playing every fork gives: a play
stopped at its horizon goes on to the same end as one whole play, a play to the end scores
any later continuation of itself as a fork of that instant does, and the whole search makes
the same choices, stats and run as the plain search (a fork per candidate, each completion
replayed from the choice)."""

import copy
import math

import numpy as np
import pytest

from forehand.hrc.bench import clairvoyant as cv
from forehand.hrc.bench.shift_metrics import shift_metrics
from forehand.hrc.cell.layouts import LayoutFamily, make_layout
from forehand.hrc.scenario.shift import ShiftConfig, build_planner, finish_shift, prepare_shift

SHORT = ShiftConfig(units=1, max_seconds=60.0)
FAMILY = LayoutFamily(kinds=("row",), workpieces=(4, 4))


def _committed_sim(seed, bases=("reactive", "proactive:perfect"), config=SHORT):
    sim = prepare_shift(make_layout(seed, FAMILY), seed, bases[0], config)
    run = sim.run
    planners = [run.loop.planner] + [build_planner(sim, spec) for spec in bases[1:]]
    run.loop.planner = cv._Committed(planners, run.loop)
    return sim


def _advance_to_idle(sim, instants=1):
    """Decide ``sim``'s instants with its planner until its ``instants``-th idle one."""
    run = sim.run
    seen = 0
    while (state := run.advance()) is not None:
        if run.loop.phase == "idle" and not run.loop.planner.holding():
            seen += 1
            if seen == instants:
                return state
        run.decide(run.loop.planner.plan(state))
    raise AssertionError("the shift ended before its idle instant")


def _ended(sim):
    log = finish_shift(sim).log
    return log.visits, log.q.tobytes(), log.hands.tobytes(), cv._throughput(sim.run)


@pytest.mark.parametrize("horizon", [1, 2])
def test_a_play_stopped_at_its_horizon_goes_on_to_the_end_of_one_whole_play(horizon):
    sim = _committed_sim(3)
    state = _advance_to_idle(sim)
    commit = cv._Commit(1, state.remaining[-1], state.time + 1.0, len(sim.run.loop.visits))
    whole, stopped = cv._fork(sim), cv._fork(sim)
    score = cv._play(whole, commit, None)
    counts = cv._start(stopped, commit)
    cv._go_on(stopped, counts, cv._until(counts, horizon))
    cv._go_on(stopped, counts, None)
    assert -score == cv._throughput(stopped.run)
    assert _ended(whole) == _ended(stopped)


def test_a_track_scores_a_later_continuation_as_a_fork_of_that_instant_plays_it():
    sim = _committed_sim(2)
    _advance_to_idle(sim)
    own = cv._fork(sim)
    keep = cv._Commit(1, None)
    counts = cv._start(own, keep)
    cv._go_on(own, counts, None)
    track = cv._Track(0, counts, own)
    # the real run takes the same commit and goes on: every later instant is on the track
    run = sim.run
    run.loop.planner.take(keep)
    run.decide(run.loop.planner.plan(run.pending))
    instant, checked = 0, 0
    while (state := run.advance()) is not None:
        instant += 1
        if instant % 4 == 0:
            for horizon in (1, 3) if checked else (1, 2, 3, None):
                assert track.score(instant, horizon) == cv._play(cv._fork(sim), keep, horizon)
            checked += 1
        run.decide(run.loop.planner.plan(state))
    assert checked >= 3
    assert cv._throughput(run) == cv._throughput(own.run)


def _every_fork(workcell, seed, config, settings):
    """The search as first written: every candidate on a fork of its own, every completion
    replayed from the choice, the real run stepping through the shift."""
    sim = prepare_shift(workcell, seed, settings.bases[0], config)
    run = sim.run
    bases = [run.loop.planner] + [build_planner(sim, spec) for spec in settings.bases[1:]]
    planner = cv._Committed(bases, run.loop)
    run.loop.planner = planner
    rollout = (range(len(bases)) if settings.rollout is None
               else [settings.bases.index(settings.rollout)])  # fmt: skip
    stats = cv.ClairvoyantStats()
    incumbent, last = math.nan, None
    while (state := run.advance()) is not None:
        loop = run.loop
        key = (len(loop.visits), tuple(sorted(loop.remaining)))
        if planner.holding() or loop.phase not in ("idle", "parking") or key == last:
            run.decide(planner.plan(state))
            continue
        last = key
        stats.choices += 1
        keep = cv._Commit(planner.active, None)
        if math.isnan(incumbent):
            for b, spec in enumerate(settings.bases):
                value = -cv._play(cv._fork(sim), cv._Commit(b, None), None)
                stats.base_throughput[spec] = value
                stats.completions += 1
                if math.isnan(incumbent) or value > incumbent:
                    incumbent, keep = value, cv._Commit(b, None)
        candidates = [cv._Commit(b, None) for b in range(len(bases)) if b != keep.base]
        candidates += [cv._Commit(b, w, state.time + d, len(loop.visits)) for b in rollout
                       for w in sorted(loop.remaining) for d in settings.delays]  # fmt: skip
        scored = [(cv._play(cv._fork(sim), keep, settings.horizon), 0, keep)]
        for i, commit in enumerate(candidates, 1):
            scored.append((cv._play(cv._fork(sim), commit, settings.horizon), i, commit))
        stats.forks += len(scored)
        choice = keep
        for score, _, commit in sorted(scored, key=lambda t: t[:2])[: settings.completions]:
            if commit is keep:
                break
            if settings.horizon is None:
                value = -score
            else:
                value = -cv._play(cv._fork(sim), commit, None)
                stats.completions += 1
            if value > incumbent:
                choice, incumbent = commit, value
                stats.switches += 1
                delay = None if commit.workpiece is None else commit.depart_at - state.time
                stats.committed.append((state.time, settings.bases[commit.base],
                                        commit.workpiece, delay))  # fmt: skip
                break
        planner.take(choice)
        run.decide(planner.plan(state))
    return finish_shift(sim), stats


@pytest.mark.parametrize("seed,units,settings,switches", [
    # a switch, a second completion that loses, candidates left uncompleted
    (0, 2, cv.ClairvoyantConfig(delays=(0.0, 1.5), horizon=1, completions=2), 1),
    # every candidate played to the end, a base policy per rollout
    (0, 1, cv.ClairvoyantConfig(bases=("reactive", "gate-first"), delays=(0.0,), horizon=None,
                                rollout=None), 0),
])  # fmt: skip
def test_the_search_chooses_and_runs_exactly_as_playing_every_fork(seed, units, settings,
                                                                    switches):  # fmt: skip
    cell = make_layout(seed, FAMILY)
    config = ShiftConfig(units=units, max_seconds=60.0)
    fast, fast_stats = cv.run_clairvoyant(cell, seed, config, settings)
    plain, plain_stats = _every_fork(cell, seed, config, settings)
    fast_stats.seconds = plain_stats.seconds = 0.0
    assert fast_stats == plain_stats
    assert fast_stats.choices >= 2 and fast_stats.switches == switches
    a, b = fast.log, plain.log
    assert a.visits == b.visits and a.makespan == b.makespan
    for name in ("times", "q", "hands", "distance", "speed", "cause"):
        assert getattr(a, name).tobytes() == getattr(b, name).tobytes()
    assert [(t, d.order, d.depart_at) for t, d in a.decisions] == \
        [(t, d.order, d.depart_at) for t, d in b.decisions]  # fmt: skip
    fm, pm = shift_metrics(fast), shift_metrics(plain)
    assert {k: repr(v) for k, v in fm.__dict__.items() if k != "wall_seconds"} == \
        {k: repr(v) for k, v in pm.__dict__.items() if k != "wall_seconds"}  # NaN too
