"""The clairvoyant reference: a rollout of a base policy on forks of the true simulation.

At every choice of the robot (it is idle or parking and something changed since the last
choice: a visit ended or a workpiece was released) the shift is forked (``copy.deepcopy`` of
the whole :class:`~forehand.hrc.scenario.shift.ShiftSim`: person, robot, tracker, supervisor,
planner, random states; :class:`~forehand.hrc.runtime.run.LoopRun` stops at planning instants
for this). Each fork tries one candidate: the base policy's own decision, or "go to workpiece
``w`` after ``d`` s" for every pending ``w`` and every delay of :attr:`ClairvoyantConfig.
delays`, and then follows the base policy. A fork is scored on the next ``horizon`` visits
(the end of its ``horizon``-th visit, earlier is better; ``horizon=None``: the whole shift's
throughput). With several base policies, switching to another one is a candidate too.

**At least its base policy on every shift, by construction.** The reference keeps an
*incumbent*: the full completion of what it has committed so far, with its throughput, the
base policy's own run at the first choice. At a choice the best candidate by the truncated
score is completed to the end of the shift; it is committed only if that completion beats the
incumbent, which it then becomes; otherwise the base policy's decision is committed, which
continues the incumbent itself. The committed step is the chosen fork's own (the simulation
is deterministic given its full state), so the incumbent's throughput never falls and the
shift ends with exactly the incumbent's: at least the base policy's run (Bertsekas's rollout
argument, kept under truncation by the one full completion per choice). :func:`run_clairvoyant`
checks that equality at the end and raises if the replay was not exact.

It is a reference, not a policy: it reads the true future by simulating it.
"""

from __future__ import annotations

import copy
import math
import time
from dataclasses import dataclass, field

from forehand.hrc.cell.workcell import Workcell
from forehand.hrc.planning.contract import PlanDecision, PlanningState
from forehand.hrc.runtime.specs import STATE_RULES, parse_planner
from forehand.hrc.scenario.shift import (
    ShiftConfig,
    ShiftRun,
    build_planner,
    finish_shift,
    prepare_shift,
)
from forehand.hrc.scenario.shift_forecasts import HORIZON as FORECAST_HORIZON
from forehand.hrc.sim.routine import RoutineBook

CLAIRVOYANT = "clairvoyant"
# the forecasts a forked shift can plan on (objects reading the simulated person; the learned
# forecasters keep frames and observers outside the shift's state)
FORKABLE_FORECASTS = ("perfect", "knowable", "routine", "constant-velocity")


@dataclass(frozen=True)
class ClairvoyantConfig:
    """``bases``: the policies completing the forks (planner specs a forked shift can run:
    reactive, static, gate-first, priority:fifo, proactive:perfect ...; several: each is a
    candidate at every choice, and the reference is at least each one's own run); ``delays``:
    the departure delays tried with each pending workpiece (s); ``horizon``: the visits a
    candidate is scored on (None: each completed to the end of the shift); ``completions``:
    how many of the best-scored candidates are completed to the end to challenge the
    incumbent; ``rollout``: the base the workpiece candidates follow (None: each base, a
    candidate per base), the others only being kept or switched to.

    The default: reactive (the benchmark's baseline, so the room is never negative) and
    the proactive planner on the person's intended future (the best planner of the
    benchmark, so the reference is at least it on every shift; forkable since the perfect
    forecast is an object reading the forked person); the workpiece candidates follow the
    latter, the stronger completion."""

    bases: tuple[str, ...] = ("reactive", "proactive:perfect")
    delays: tuple[float, ...] = (0.0, 1.0, 2.0)
    # 3 visits: on dev shifts as good as completing every candidate (2 lost 1.5 %; see
    # benchmarks/results/references_lookahead.md)
    horizon: int | None = 3
    completions: int = 1
    rollout: str | None = "proactive:perfect"

    def __post_init__(self) -> None:
        object.__setattr__(self, "bases", tuple(self.bases))
        if not self.bases:
            raise ValueError("clairvoyant.bases: at least one base policy is needed")
        for spec in self.bases:
            name, arg = parse_planner(spec)
            if (name == "proactive" and arg not in FORKABLE_FORECASTS) or (
                name == "priority" and arg.partition("+")[0] not in STATE_RULES
            ):
                raise ValueError(f"clairvoyant.bases: {spec!r} cannot run on a forked shift; "
                                 "use reactive, static, gate-first, priority:fifo|tour|gate or "
                                 f"proactive:{'|'.join(FORKABLE_FORECASTS)}")  # fmt: skip
        delays = tuple(float(d) for d in self.delays)
        if not delays or any(not (math.isfinite(d) and d >= 0) for d in delays):
            raise ValueError(f"clairvoyant.delays must be finite and >= 0, got {self.delays!r}")
        object.__setattr__(self, "delays", delays)
        if self.horizon is not None and (isinstance(self.horizon, bool) or self.horizon < 1):
            raise ValueError(f"clairvoyant.horizon must be a positive integer or None, "
                             f"got {self.horizon!r}")  # fmt: skip
        if self.rollout is not None and self.rollout not in self.bases:
            raise ValueError(f"clairvoyant.rollout: {self.rollout!r} is not one of the bases "
                             f"{', '.join(self.bases)}")  # fmt: skip
        if self.completions < 1:
            raise ValueError(f"clairvoyant.completions must be >= 1, got {self.completions}")


@dataclass
class ClairvoyantStats:
    """What the search did on one shift."""

    choices: int = 0  # choice points searched
    forks: int = 0  # candidate rollouts (truncated or full)
    completions: int = 0  # full completions (the bases' own runs and the challengers')
    switches: int = 0  # choices where a candidate beat the incumbent
    base_throughput: dict = field(default_factory=dict)  # each base policy's own run
    seconds: float = 0.0
    committed: list = field(default_factory=list)  # (time, base, workpiece, delay) per switch


@dataclass(frozen=True)
class _Commit:
    base: int  # the base policy followed from here
    workpiece: int | None  # None: the base policy's own decision
    depart_at: float = 0.0  # loop seconds
    visits: int = 0  # the visits done when it was committed: it holds until the next one ends


class _Committed:
    """The loop's planner in a clairvoyant run: the active base policy, except while a
    committed workpiece holds (it first, its departure, no re-targeting) until its visit
    ends. It asks the active base policy at every instant either way, so that the base
    planner's own state goes on the same in every fork."""

    def __init__(self, bases: list, loop) -> None:
        self.bases, self.loop = bases, loop
        self.name = CLAIRVOYANT
        self.active = 0
        self.commit: _Commit | None = None

    def take(self, commit: _Commit) -> None:
        self.active = commit.base
        self.commit = commit if commit.workpiece is not None else None

    def holding(self) -> bool:
        if self.commit is not None and len(self.loop.visits) > self.commit.visits:
            self.commit = None
        return self.commit is not None

    def plan(self, state: PlanningState) -> PlanDecision:
        decision = self.bases[self.active].plan(state)
        if not self.holding():
            return decision
        first = self.commit.workpiece
        order = (first,) + tuple(w for w in decision.order if w != first)
        return PlanDecision(order=order, depart_at=self.commit.depart_at, note="clairvoyant")


def _throughput(run) -> float:
    """Inspections per minute of an ended run, as :func:`~forehand.hrc.bench.shift_metrics.
    shift_metrics` counts them."""
    loop = run.loop
    seconds = loop.makespan if loop.phase == "done" else run.columns["times"][-1] + run.period
    return len(loop.visits) / (seconds / 60.0) if seconds > 0 else math.nan


def _play(sim, commit: _Commit, horizon: int | None) -> float:
    """Decide the pending instant of ``sim`` (a fork) with ``commit``, follow its base
    policy, and score: with ``horizon`` the end of the ``horizon``-th visit from now (s, lower
    is better; the end of the shift when it comes first), else minus the throughput of the
    whole shift."""
    counts = _start(sim, commit)
    return _score(sim, counts, horizon, _go_on(sim, counts, _until(counts, horizon)))


def _start(sim, commit: _Commit) -> list[int]:
    """Decide the pending instant of ``sim`` with ``commit``: the play's visit counts so far
    (one per planning instant, the visits done when it came; this one first)."""
    run = sim.run
    planner = run.loop.planner
    planner.take(commit)
    counts = [len(run.loop.visits)]
    run.decide(planner.plan(run.pending))
    return counts


def _until(counts: list[int], horizon: int | None) -> int | None:
    return None if horizon is None else counts[0] + horizon


def _go_on(sim, counts: list[int], until: int | None) -> bool:
    """Follow the planner of ``sim`` from where its play stands until a planning instant with
    ``until`` visits done (True) or the end of the shift (False), counting the visits at every
    instant. Stopping and going on again plays exactly as one play does."""
    run = sim.run
    planner, visits = run.loop.planner, run.loop.visits
    while (state := run.advance()) is not None:
        run.decide(planner.plan(state))
        n = len(visits)
        counts.append(n)
        if until is not None and n >= until:
            return True
    return False


def _score(sim, counts: list[int], horizon: int | None, reached: bool) -> float:
    """:func:`_play`'s score of a play stopped by :func:`_go_on` (``reached``: at its
    horizon)."""
    run = sim.run
    if horizon is None:
        return -_throughput(run)
    if reached:
        return run.loop.visits[counts[0] + horizon - 1].end
    if run.loop.phase == "done":
        return run.loop.makespan
    return math.inf  # ran out of time: the worst


@dataclass
class _Track:
    """A play to the end of the shift begun at the real run's planning instant ``start``:
    its visit counts per instant (:func:`_go_on`) and its ended fork. A play of the same
    commit from the same state goes the same way (the simulation is deterministic given its
    full state), so any later play that continues it (the incumbent's own continuation at a
    later choice, a base policy's own decision at the first) is scored from it unplayed."""

    start: int
    counts: list[int]
    sim: object

    def score(self, instant: int, horizon: int | None) -> float:
        """:func:`_play`'s score of continuing this play from the real run's planning instant
        ``instant`` (one this play passed through) with ``horizon``."""
        run = self.sim.run
        if horizon is None:
            return -_throughput(run)
        counts = self.counts[instant - self.start :]
        until = counts[0] + horizon
        if any(n >= until for n in counts[1:]):
            return run.loop.visits[until - 1].end
        return _score(self.sim, counts, horizon, False)


def _fork(sim):
    return copy.deepcopy(sim, {id(sim.workcell): sim.workcell})


def run_clairvoyant(
    workcell: Workcell,
    seed: int,
    config: ShiftConfig | None = None,
    settings: ClairvoyantConfig | None = None,
    *,
    routines: RoutineBook | None = None,
    safety_mode: str | None = None,
) -> tuple[ShiftRun, ClairvoyantStats]:
    """The clairvoyant reference on shift ``seed`` (module docstring): its run and what the
    search did. Raises RuntimeError if the committed run does not replay its incumbent.

    Plays whose outcome is already known are not played again (the same choices, scores and
    run as playing each on a fork of its own): the incumbent's own continuation is scored
    from the incumbent's completion, the base policies' own decisions at the first choice
    from their own runs, and the best candidate's completion goes on from its truncated
    play; the person's intended future at a choice is made once for all its forks."""
    settings = settings or ClairvoyantConfig()
    started = time.perf_counter()
    stats = ClairvoyantStats()
    sim = prepare_shift(workcell, seed, settings.bases[0], config, routines=routines,
                        safety_mode=safety_mode)  # fmt: skip
    run = sim.run
    bases = [run.loop.planner] + [build_planner(sim, spec) for spec in settings.bases[1:]]
    planner = _Committed(bases, run.loop)
    run.loop.planner = planner
    rollout = (range(len(bases)) if settings.rollout is None
               else [settings.bases.index(settings.rollout)])  # fmt: skip
    horizon = settings.horizon
    # the person's intended future at a choice, made once before forking: each fork's perfect
    # forecast then goes on from it (Worker.future: the same future, not simulated again)
    perfect = any(parse_planner(spec) == ("proactive", "perfect") for spec in settings.bases)
    incumbent = math.nan  # the throughput of completing what is committed
    track: _Track | None = None  # the incumbent's completion
    last = None  # (visits, pending) at the last choice
    instant = -1  # the real run's planning instants so far, this one counted
    while (state := run.advance()) is not None:
        instant += 1
        loop = run.loop
        key = (len(loop.visits), tuple(sorted(loop.remaining)))
        if planner.holding() or loop.phase not in ("idle", "parking") or key == last:
            run.decide(planner.plan(state))
            continue
        last = key
        stats.choices += 1
        if perfect:
            sim.world.worker.future(FORECAST_HORIZON)
        keep = _Commit(planner.active, None)  # go on as the incumbent goes on
        own: dict[int, _Track] = {}  # the base policies' own runs from here (first choice)
        if math.isnan(incumbent):  # nothing committed yet: each base policy's own run
            for b, spec in enumerate(settings.bases):
                fork = _fork(sim)
                counts = _start(fork, _Commit(b, None))
                _go_on(fork, counts, None)
                own[b] = _Track(instant, counts, fork)
                value = _throughput(fork.run)
                stats.base_throughput[spec] = value
                stats.completions += 1
                if math.isnan(incumbent) or value > incumbent:
                    incumbent, keep, track = value, _Commit(b, None), own[b]
        candidates = [_Commit(b, None) for b in range(len(bases)) if b != keep.base]
        candidates += [_Commit(b, w, state.time + d, len(loop.visits)) for b in rollout
                       for w in sorted(loop.remaining) for d in settings.delays]  # fmt: skip
        scored = [(track.score(instant, horizon), 0, keep)]
        plays: dict[int, tuple] = {}  # the forks of the best candidates, to complete
        for i, commit in enumerate(candidates, 1):
            if commit.workpiece is None and commit.base in own:
                scored.append((own[commit.base].score(instant, horizon), i, commit))
                continue
            fork = _fork(sim)
            counts = _start(fork, commit)
            reached = _go_on(fork, counts, _until(counts, horizon))
            scored.append((_score(fork, counts, horizon, reached), i, commit))
            plays[i] = (fork, counts)
            best = {j for _, j, _ in sorted(scored, key=lambda t: t[:2])[: settings.completions]}
            plays = {j: play for j, play in plays.items() if j in best}
        stats.forks += len(scored)
        choice = keep
        for score, i, commit in sorted(scored, key=lambda t: t[:2])[: settings.completions]:
            if commit is keep:
                break  # the incumbent's own continuation scores best: nothing to challenge it
            if i in plays:
                fork, counts = plays[i]
                complete = _Track(instant, counts, fork)
            else:  # a base policy's own decision at the first choice: its own run
                complete = own[commit.base]
            if horizon is None:
                value = -score
            else:
                if i in plays:
                    _go_on(fork, counts, None)
                value = _throughput(complete.sim.run)
                stats.completions += 1
            if value > incumbent:
                choice, incumbent, track = commit, value, complete
                stats.switches += 1
                delay = None if commit.workpiece is None else commit.depart_at - state.time
                stats.committed.append((state.time, settings.bases[commit.base],
                                        commit.workpiece, delay))  # fmt: skip
                break
        planner.take(choice)
        run.decide(planner.plan(state))
    result = finish_shift(sim)
    stats.seconds = time.perf_counter() - started
    final = _throughput(run)
    if not math.isnan(incumbent) and final != incumbent:
        raise RuntimeError(
            f"clairvoyant on shift {seed}: the committed run gave {final!r} inspections/min, its "
            f"fork {incumbent!r}: the simulation did not replay deterministically"
        )
    if not stats.base_throughput:  # no choice at all: every base policy's run is this one
        stats.base_throughput = {spec: final for spec in settings.bases[:1]}
    result.planner = CLAIRVOYANT
    result.log.planner = CLAIRVOYANT
    return result, stats
