"""The collaboration loop: hands -> (forecast) -> planner -> robot, supervised, on interfaces.

:func:`run_loop` drives only interfaces: a :class:`~forehand.hrc.arm.robot.Robot` (observe /
send), a :class:`~forehand.hrc.perception.hands.HandSource` (hands as perception reports them),
a :class:`~forehand.hrc.runtime.clock.Clock`, a planner and an optional forecaster; the same code
drives the simulated arm in simulation time and a real one in wall-clock time.
:func:`run_episode` is the simulation's wiring: a simulated UR10e, a simulated tracker reporting
a :class:`~forehand.hrc.sim.people.HandEpisode`'s hands (with noise, latency, dropouts and
occlusion by the arm unless told otherwise) and the simulated clock; it also measures the run
against the episode's truth (true minimum distance, separation violations). Every
``planning_period`` seconds, and whenever the robot has finished a visit, the loop builds a
:class:`~forehand.hrc.planning.contract.PlanningState` and asks the planner for an order of the remaining
workpieces. The robot visits the first workpiece of the newest order (``MoveJ`` to its inspection
pose, then ``Dwell`` its service time), then asks again; when none remain it returns home.

Commitment: once the robot is on its way to a workpiece it keeps that target, except while the
supervisor holds it (the arm is at rest then), or when the newest decision says ``retarget``
(the planner found the target becomes busy before the robot could finish there): then a newer
order with another first workpiece re-targets it (the simulated arm stops at once and sets off
anew). A started service (dwell) is always finished. An idle robot sets off for the first
workpiece no earlier than the decision's ``depart_at`` (waiting where it is, not over a hand;
a later decision may shorten a wait under way but not extend it). The safety supervisor is consulted
every frame (and at every instant a visit ends) with the current target, and pauses or resumes
the robot whatever the planner said. ``robot_node`` in the planning state is the node the robot
last reached (0 = home, ``i`` = workpiece ``i - 1``); the current target stays in ``remaining``
until its service ends.

The oracle planner gets the truth through its constructor, never through the planning state:
:func:`dense_future` gives the episode's hands every ``ORACLE_STEP`` frames over the next
``ORACLE_HORIZON`` seconds (NaN for hands not present), the whole true future, not only the FHP
key times. It is a reference (what planning on the truth gives), not an upper bound: the
planner's rollouts and windows are heuristics. :func:`true_future` gives the key-time view (1,
16, 31, 46 frames ahead and the next contact) for perfect-forecast studies.
"""

from __future__ import annotations

import math
import time as _time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np

from forehand.forecasting.forecast import HandForecast
from forehand.hrc.arm.robot import (
    Dwell,
    MoveJ,
    Pause,
    Resume,
    Robot,
    RobotObservation,
    SetSpeed,
    Stop,
)
from forehand.hrc.arm.travel import robot_poses
from forehand.hrc.arm.ur10e import base_transform
from forehand.hrc.cell.workcell import Workcell
from forehand.hrc.perception.hands import HandReport, HandSource, HandSourceConfig
from forehand.hrc.planning.contract import PlanDecision, Planner, PlanningState
from forehand.hrc.runtime.clock import Clock
from forehand.hrc.runtime.jobs import Jobs, job_view
from forehand.hrc.safety.causes import CAUSES, PHASES, phase_code
from forehand.hrc.safety.modes import make_supervisor
from forehand.hrc.safety.separation import SeparationConfig
from forehand.hrc.safety.supervisor import MOVING_SPEED, SafetyConfig, SafetySupervisor

if TYPE_CHECKING:
    from forehand.hrc.sim.people import HandEpisode

KEY_OFFSETS_FRAMES = (1, 16, 31, 46)


@dataclass(frozen=True)
class Visit:
    """One inspection: arrival at the pose, service start and end (simulation seconds); a
    supervisor pause during the service makes ``end - service_start`` longer than its time."""

    workpiece: int
    arrival: float
    service_start: float
    end: float


@dataclass
class EpisodeLog:
    """Everything a run produced. Per-step arrays are sampled at the start of every frame."""

    planner: str
    dt: float
    times: np.ndarray  # (N,) s from the loop's start
    q: np.ndarray  # (N, 6) rad
    paused: np.ndarray  # (N,) bool: the robot held by the supervisor
    target: np.ndarray  # (N,) int: workpiece moved to or dwelt at, -1 for none (home/idle)
    hands: np.ndarray  # (N, 2, 3) palm centres as perception reported them, NaN = not seen
    distance: np.ndarray  # (N,) reported hand-to-arm surface distance (m), inf = no hand seen
    target_distance: np.ndarray  # (N,) hand to the target's footprint (m), inf = none
    qd: np.ndarray | None = None  # (N, 6) rad/s
    stopping: np.ndarray | None = None  # (N,) bool: decelerating after a pause or stop
    required: np.ndarray | None = None  # (N,) the separation the supervisor kept (m)
    # Where the time goes (forehand.hrc.safety.causes): per step the cause of the hold or
    # slow-down (an index into cause_names), the robot's phase (into phase_names) and the
    # speed slider the supervisor set (1 = full speed).
    cause: np.ndarray | None = None  # (N,) int8
    phase: np.ndarray | None = None  # (N,) int8
    speed: np.ndarray | None = None  # (N,) float
    cause_names: tuple[str, ...] = CAUSES
    phase_names: tuple[str, ...] = PHASES
    safety_mode: str = ""
    contacts: int = 0  # PFL protective stops after a (true) hand touched the moving arm
    visits: list[Visit] = field(default_factory=list)
    decisions: list[tuple[float, PlanDecision]] = field(default_factory=list)
    solve_seconds: list[float] = field(default_factory=list)  # wall clock of each plan() call
    safety_stops: int = 0
    paused_seconds: float = 0.0
    min_distance: float = math.inf  # reported hands (what the supervisor saw)
    # Against the truth (run_episode): the true minimum hand-arm distance, and separation
    # violations (onsets, seconds): the arm moving while closer than its remaining protective
    # separation distance (forehand.hrc.safety.audit).
    true_min_distance: float = math.nan
    separation_violations: int = 0
    violation_seconds: float = 0.0
    fast_hand_violations: int = 0  # violations while a hand outran the assumed 1.6 m/s
    makespan: float = math.nan  # back home after the last visit; NaN when not finished
    finished: bool = False
    home_q: np.ndarray | None = None
    skipped_steps: int = 0  # wall clock only: steps dropped because the loop fell behind


def observed_hands(episode: HandEpisode, frame: int) -> np.ndarray:
    """(2, 3) palm centres at ``frame``, NaN rows for absent hands and past the episode."""
    if not 0 <= frame < episode.num_frames:
        return np.full((2, 3), np.nan)
    hands = episode.positions[frame].astype(np.float64, copy=True)
    hands[~episode.present[frame]] = np.nan
    return hands


ORACLE_STEP = 3  # frames between oracle samples (0.1 s at 30 fps)
ORACLE_HORIZON = 8.0  # seconds of true future the oracle sees


def dense_future(episode: HandEpisode, frame: int) -> tuple[np.ndarray, np.ndarray]:
    """(K, 2, 3) true hands every ORACLE_STEP frames after ``frame`` up to ORACLE_HORIZON s,
    and their (K,) absolute times; hands absent (or past the episode's end) are NaN."""
    steps = range(frame + 1, frame + 1 + int(ORACLE_HORIZON * episode.fps), ORACLE_STEP)
    points = np.stack([observed_hands(episode, f) for f in steps])
    return points, np.array([f / episode.fps for f in steps])


def true_future(episode: HandEpisode, frame: int) -> tuple[np.ndarray, np.ndarray]:
    """(5, 2, 3) hands at the FHP key offsets after ``frame`` and at the next contact, and the
    (5,) absolute times (s); NaN where unknown."""
    fps = episode.fps
    frames = [frame + k for k in KEY_OFFSETS_FRAMES]
    contact = episode.next_contact(frame + 1)
    points = [observed_hands(episode, f) for f in frames]
    times = [f / fps for f in frames]
    if contact is None:
        points.append(np.full((2, 3), np.nan))
        times.append(math.nan)
    else:
        points.append(observed_hands(episode, contact.frame))
        times.append(contact.frame / fps)
    return np.stack(points), np.array(times)


def oracle_truth(episode: HandEpisode):
    """The oracle planner's view of the truth: ``now -> dense_future`` of the episode."""

    def truth(now: float) -> tuple[np.ndarray, np.ndarray]:
        return dense_future(episode, int(math.floor(now * episode.fps + 1e-9)))

    return truth


class _Loop:
    """The state of one run (kept small: the run itself is :func:`run_loop`)."""

    def __init__(self, workcell, robot, planner, planning_period, supervisor, forecast_fn, start,
                 jobs=None):  # fmt: skip
        self.workcell, self.robot, self.planner = workcell, robot, planner
        self.planning_period, self.forecast_fn = planning_period, forecast_fn
        self.start = start
        self.poses = robot_poses(workcell)  # home, then each inspection pose
        self.supervisor = supervisor
        self.jobs = jobs
        self.remaining = list(range(len(workcell.workpieces))) if jobs is None else []
        self.node = 0
        self.order: tuple[int, ...] = ()
        self.depart_at: float | None = None
        self.waiting_until: float | None = None  # the wait an idle robot has begun
        self.retarget = False
        self.target: int | None = None
        self.phase = "idle"  # idle, moving, dwelling, parking (more work to come), homing, done
        self.arrival = math.nan
        self.service_start = math.nan
        self.next_plan = start
        self.visits: list[Visit] = []
        self.decisions: list[tuple[float, PlanDecision]] = []
        self.solve_seconds: list[float] = []
        self.makespan = math.nan
        self.paused = False
        self.replan_now: Callable[[], bool] | None = None
        self.true_hands: Callable[[float], np.ndarray] | None = None

    def plan(self, now: float, report: HandReport, obs: RobotObservation) -> None:
        state = self.planning_state(now, report, obs)
        tic = _time.perf_counter()
        decision = self.planner.plan(state)
        self.solve_seconds.append(_time.perf_counter() - tic)
        self.apply(now, state, decision)

    def planning_state(self, now: float, report: HandReport, obs: RobotObservation) -> PlanningState:
        released, gate = job_view(self.jobs, self.remaining)
        return PlanningState(
            time=now - self.start,
            robot_node=self.node,
            remaining=tuple(self.remaining),
            hands_now_m=report.positions_m.copy(),
            forecast=None if self.forecast_fn is None else self.forecast_fn(now - self.start),
            robot_q=obs.q.copy(),
            moving_to=self.target if self.phase == "moving" else None,
            released_at=released,
            gate=gate,
        )

    def apply(self, now: float, state: PlanningState, decision: PlanDecision) -> None:
        """Take up the planner's ``decision`` on ``state`` (made at ``now``)."""
        if sorted(decision.order) != sorted(self.remaining):
            raise ValueError(
                f"planner {getattr(self.planner, 'name', self.planner)!r} returned order "
                f"{decision.order}, not a permutation of the remaining workpieces {state.remaining}"
            )
        self.decisions.append((now - self.start, decision))
        self.order = tuple(decision.order)
        self.retarget = bool(decision.retarget)
        depart = None if decision.depart_at is None else decision.depart_at + self.start
        if self.phase == "idle" and depart is not None:
            # A wait under way is never extended by a later replan: a planner that, every
            # second, wants to wait one more second would otherwise keep the robot idle for ever.
            if self.waiting_until is not None:
                depart = min(depart, self.waiting_until)
            self.waiting_until = depart
        self.depart_at = depart
        self.next_plan = now + self.planning_period

    def collect_events(self, obs: RobotObservation) -> None:
        """Advance the phase on the robot's start / finish events since the last observation."""
        for event in obs.events:
            command, finish, at = event.command, event.kind == "finish", event.time - self.start
            if self.phase == "moving" and finish and isinstance(command, MoveJ):
                self.arrival, self.phase, self.node = at, "dwelling", self.target + 1
            elif self.phase == "dwelling" and isinstance(command, Dwell):
                if not finish:
                    self.service_start = at
                    continue
                self.visits.append(Visit(self.target, self.arrival, self.service_start, at))
                self.remaining.remove(self.target)
                if self.jobs is not None:
                    self.jobs.inspected(self.target, at)
                self.target, self.phase = None, "idle"
                self.next_plan = event.time  # plan again now
            elif self.phase == "homing" and finish and isinstance(command, MoveJ):
                self.node, self.phase, self.makespan = 0, "done", at
            elif self.phase == "parking" and finish and isinstance(command, MoveJ):
                self.node, self.phase = 0, "idle"

    def sync_jobs(self, now: float) -> None:
        """Take up the workpieces released since the last instant (and plan at once)."""
        if self.jobs is None:
            return
        new = [w for w in self.jobs.pending() if w not in self.remaining]
        if new:
            self.remaining.extend(new)
            self.next_plan = now

    def all_done(self) -> bool:
        return not self.remaining and (self.jobs is None or self.jobs.finished)

    def dispatch(self, now: float, obs: RobotObservation) -> None:
        if self.phase == "idle":
            if self.remaining:
                if self.depart_at is not None and now < self.depart_at - 1e-9:
                    return  # the planner wants it to wait here
                self.go(self.order[0] if self.order else self.remaining[0])
            elif self.all_done():
                self.target, self.phase = None, "homing"
                self.robot.send(MoveJ(self.poses[0]))
            elif self.node != 0:  # nothing to inspect yet: out of the person's way, home
                self.target, self.phase = None, "parking"
                self.robot.send(MoveJ(self.poses[0]))
        elif self.phase == "parking" and self.remaining and self.order:
            if self.depart_at is None or now >= self.depart_at - 1e-9:
                self.robot.send(Stop())  # a job came in on the way home: go there instead
                self.paused = False
                self.supervisor.motion_changed()
                self.go(self.order[0])
        elif self.phase == "moving" and self.order and (obs.paused or self.retarget):
            first = self.order[0]
            if first != self.target:
                self.robot.send(Stop())
                self.paused = False  # a stop leaves the robot unpaused
                self.supervisor.motion_changed()
                if self.depart_at is not None and now < self.depart_at - 1e-9:
                    self.target, self.phase = None, "idle"  # wait here for the new first
                else:
                    self.go(first)

    def go(self, workpiece: int) -> None:
        self.waiting_until = None
        self.target, self.phase = workpiece, "moving"
        self.service_start = math.nan
        self.robot.send(MoveJ(self.poses[workpiece + 1]))
        self.robot.send(Dwell(self.workcell.workpieces[workpiece].service_time))

    def pending_qd(self, obs: RobotObservation) -> np.ndarray | None:
        """(6,) joint velocities at full slider of the move a resting arm is about to make
        (or is held from), None when there is none: the supervisor judges a start by it."""
        if float(np.max(np.abs(obs.qd))) > MOVING_SPEED:
            return None
        if self.phase == "moving" and self.target is not None:
            goal = self.poses[self.target + 1]
        elif self.phase in ("homing", "parking"):
            goal = self.poses[0]
        else:
            return None
        delta = goal - obs.q
        lead = float(np.max(np.abs(delta)))
        if lead < 1e-6:
            return None
        return delta * (self.workcell.robot.speed / lead)  # movej: the leading joint at speed

    def supervise(self, now: float, report: HandReport, obs: RobotObservation) -> None:
        supervisor = self.supervisor
        truth = None if self.true_hands is None else self.true_hands(now - self.start)
        hold = supervisor.update(now, obs.q, self.target, report, obs.qd, obs.speed_fraction,
                                 move_qd=self.pending_qd(obs), true_hands=truth)  # fmt: skip
        if hold and not self.paused:
            self.robot.send(Pause())
            self.paused = True
        elif not hold:
            if abs(supervisor.speed_fraction - obs.speed_fraction) > 1e-9:
                self.robot.send(SetSpeed(supervisor.speed_fraction))
            if self.paused:
                self.robot.send(Resume())
                self.paused = False

    def instant(self, now: float, report: HandReport) -> RobotObservation:
        """Decide at one instant: events, planning, dispatch, supervision."""
        obs, due = self.begin_instant(now)
        if due:
            self.plan(now, report, obs)
        self.end_instant(now, report, obs)
        return obs

    def begin_instant(self, now: float) -> tuple[RobotObservation, bool]:
        """An instant up to planning: events and jobs; (the observation, whether to plan)."""
        obs = self.robot.observe()
        self.collect_events(obs)
        self.sync_jobs(now)
        if self.replan_now is not None and self.replan_now():
            self.next_plan = min(self.next_plan, now)  # a new forecast: plan on it at once
        due = (
            self.phase != "done"
            and bool(self.remaining)
            and (now >= self.next_plan - 1e-9 or not self.decisions)
        )
        return obs, due

    def end_instant(self, now: float, report: HandReport, obs: RobotObservation) -> None:
        """An instant after planning: dispatch, supervision."""
        if self.phase != "done":
            self.dispatch(now, obs)
        self.supervise(now, report, obs)


def run_loop(
    workcell: Workcell,
    robot: Robot,
    hands: HandSource,
    clock: Clock,
    planner: Planner,
    *,
    period: float = 1.0 / 30.0,
    planning_period: float = 1.0,
    supervisor: SafetySupervisor | None = None,
    forecast_fn: Callable[[float], HandForecast | None] | None = None,
    max_seconds: float = 120.0,
    jobs: Jobs | None = None,
    on_step: Callable[[float], None] | None = None,
    replan_now: Callable[[], bool] | None = None,
    keep_going: Callable[[], bool] | None = None,
    true_hands: Callable[[float], np.ndarray] | None = None,
) -> EpisodeLog:
    """Run the loop until the robot is home after its last visit or ``max_seconds``.

    ``jobs``: the job stream (:class:`~forehand.hrc.runtime.jobs.Jobs`); the robot inspects the
    workpieces it releases, each once per release, parks at home while none waits, and finishes
    when the stream is finished. Without it every workpiece is inspected once.
    ``on_step(t)`` is called at the start of every step (``t`` in seconds since the start),
    before the hands are read: a simulated world advances there. ``replan_now()`` is asked at
    every instant; true (a new forecast arrived) makes the loop plan at that instant.
    ``keep_going()`` is asked after every step; false ends the run (a camera stream that ended).
    ``true_hands(t)`` (simulation only): the (2, 3) true hands at ``t`` for the PFL mode's
    contact sensing (a real arm senses contact itself); the loop never reads the truth else.
    ``supervisor`` defaults to :func:`~forehand.hrc.safety.modes.make_supervisor` of the
    workcell's safety mode.

    Every ``period`` seconds (the camera's frame period): read the hands, observe the robot,
    plan when due (every ``planning_period`` s and whenever a visit ends), dispatch, supervise.
    Between steps the clock waits; when it wakes early (the robot went idle inside the step) the
    loop decides again at that instant with the same hands. ``forecast_fn(t)`` is asked at
    planning instants with ``t`` in seconds since the start. The robot must be connected.
    """
    run = LoopRun(
        workcell, robot, hands, clock, planner, period=period, planning_period=planning_period,
        supervisor=supervisor, forecast_fn=forecast_fn, max_seconds=max_seconds, jobs=jobs,
        on_step=on_step, replan_now=replan_now, keep_going=keep_going, true_hands=true_hands,
    )  # fmt: skip
    return drive(run)


def drive(run: LoopRun, choose: Callable[[PlanningState], PlanDecision] | None = None) -> EpisodeLog:
    """Run ``run`` to its end, each decision by ``choose`` (default the run's planner); the
    arm stops first whatever goes wrong."""
    choose = choose or run.loop.planner.plan
    try:
        while (state := run.advance()) is not None:
            tic = _time.perf_counter()
            decision = choose(state)
            run.decide(decision, _time.perf_counter() - tic)
    except BaseException as error:
        try:
            run.robot.send(Stop())  # whatever went wrong, the arm stops first
        except Exception as stop_error:  # a robot that is gone: its loss is the error to raise
            error.add_note(f"and stopping the arm failed: {type(stop_error).__name__}: "
                           f"{stop_error}")  # fmt: skip
        raise
    return run.log()


class LoopRun:
    """:func:`run_loop` as a state that stops at every planning instant: :meth:`advance` runs
    to the next one and returns its planning state (None at the end), :meth:`decide` takes the
    decision and goes on. Between the two the whole run is plain data (the simulation's
    callbacks are bound methods), so ``copy.deepcopy`` forks it: the clairvoyant reference
    tries decisions on copies (:mod:`forehand.hrc.bench.clairvoyant`)."""

    COLUMNS = ("times", "q", "qd", "paused", "stopping", "target", "hands", "distance",
               "target_distance", "required", "cause", "phase", "speed")  # fmt: skip

    def __init__(
        self,
        workcell: Workcell,
        robot: Robot,
        hands: HandSource,
        clock: Clock,
        planner: Planner,
        *,
        period: float = 1.0 / 30.0,
        planning_period: float = 1.0,
        supervisor: SafetySupervisor | None = None,
        forecast_fn: Callable[[float], HandForecast | None] | None = None,
        max_seconds: float = 120.0,
        jobs: Jobs | None = None,
        on_step: Callable[[float], None] | None = None,
        replan_now: Callable[[], bool] | None = None,
        keep_going: Callable[[], bool] | None = None,
        true_hands: Callable[[float], np.ndarray] | None = None,
    ) -> None:
        if not period > 0 or not planning_period > 0 or not max_seconds > 0:
            raise ValueError(
                f"period, planning_period and max_seconds must be positive, got {period}, "
                f"{planning_period}, {max_seconds}"
            )
        self.robot, self.hands, self.clock = robot, hands, clock
        self.period, self.max_seconds = period, max_seconds
        self.on_step, self.keep_going = on_step, keep_going
        self.supervisor = supervisor or make_supervisor(workcell, check_period=period)
        self.start = clock.now()
        self.loop = _Loop(workcell, robot, planner, planning_period, self.supervisor,
                          forecast_fn, self.start, jobs)  # fmt: skip
        self.loop.replan_now = replan_now
        self.loop.true_hands = true_hands
        self.columns: dict[str, list] = {k: [] for k in self.COLUMNS}
        self.step = self.skipped = 0
        self.ended = False
        self._report: HandReport | None = None  # the hands of the step under way
        self._wake: float | None = None  # an instant inside the step (the robot went idle)
        self._pending: tuple[float, RobotObservation, PlanningState] | None = None

    @property
    def pending(self) -> PlanningState | None:
        """The planning state waiting for :meth:`decide` (None between instants)."""
        return None if self._pending is None else self._pending[2]

    def advance(self) -> PlanningState | None:
        """Run to the next planning instant and return its state, or None when the run ended."""
        if self._pending is not None:
            raise RuntimeError("advance() before decide(): the planning instant waits for a decision")
        while not self.ended:
            if self._wake is None:  # a step begins: the world moves, the hands are read
                now = self.start + self.step * self.period
                if self.on_step is not None:
                    self.on_step(now - self.start)
                self._report = self.hands.read(now)
            else:
                now = self._wake
            obs, due = self.loop.begin_instant(now)
            if due:
                state = self.loop.planning_state(now, self._report, obs)
                self._pending = (now, obs, state)
                return state
            self._end_instant(now, obs)
        return None

    def decide(self, decision: PlanDecision, solve_seconds: float = 0.0) -> None:
        """The decision for the planning state :meth:`advance` returned; the instant goes on."""
        if self._pending is None:
            raise RuntimeError("decide() without a planning instant: call advance() first")
        now, obs, state = self._pending
        self._pending = None
        self.loop.solve_seconds.append(solve_seconds)
        self.loop.apply(now, state, decision)
        self._end_instant(now, obs)

    def _end_instant(self, now: float, obs: RobotObservation) -> None:
        loop, start = self.loop, self.start
        loop.end_instant(now, self._report, obs)
        if self._wake is None:  # the step's own instant: the record, and the end of the run
            self._record(now, obs)
            if loop.phase == "done" or now - start >= self.max_seconds:
                self.ended = True
                return
            if self.keep_going is not None and not self.keep_going():
                self.ended = True
                return
        end = start + (self.step + 1) * self.period
        woke = self.clock.wait_until(end)
        if woke < end - 1e-12:  # the robot went idle inside the step: decide at that instant
            self._wake = woke
            return
        self._wake = None
        self.step += 1
        behind = int((woke - start) / self.period + 1e-9) - self.step
        if behind > 0:  # a slow step on a wall clock: go on from now, never replay the past
            self.step += behind
            self.skipped += behind

    def _record(self, now: float, obs: RobotObservation) -> None:
        loop, supervisor, report = self.loop, self.supervisor, self._report
        for key, value in (
            ("times", now - self.start), ("q", obs.q), ("qd", obs.qd), ("paused", loop.paused),
            ("stopping", obs.stopping), ("target", -1 if loop.target is None else loop.target),
            ("hands", report.positions_m), ("distance", supervisor.last_distance),
            ("target_distance", supervisor.last_target_distance),
            ("required", supervisor.last_required),
            ("cause", getattr(supervisor, "last_cause", 0)),
            ("phase", phase_code(loop.phase)), ("speed", supervisor.speed_fraction),
        ):  # fmt: skip
            self.columns[key].append(value)

    def log(self) -> EpisodeLog:
        """What the run produced so far (the whole run once :meth:`advance` returned None)."""
        loop, supervisor, columns = self.loop, self.supervisor, self.columns
        return EpisodeLog(
            planner=str(getattr(loop.planner, "name", type(loop.planner).__name__)),
            dt=self.period,
            times=np.array(columns["times"]),
            q=np.array(columns["q"]),
            qd=np.array(columns["qd"]),
            paused=np.array(columns["paused"], dtype=bool),
            stopping=np.array(columns["stopping"], dtype=bool),
            target=np.array(columns["target"], dtype=int),
            hands=np.array(columns["hands"]),
            distance=np.array(columns["distance"]),
            target_distance=np.array(columns["target_distance"]),
            required=np.array(columns["required"]),
            cause=np.array(columns["cause"], dtype=np.int8),
            phase=np.array(columns["phase"], dtype=np.int8),
            speed=np.array(columns["speed"], dtype=np.float64),
            safety_mode=str(getattr(supervisor, "mode", "")),
            contacts=int(getattr(supervisor, "contacts", 0)),
            visits=loop.visits,
            decisions=loop.decisions,
            solve_seconds=loop.solve_seconds,
            safety_stops=supervisor.safety_stops,
            paused_seconds=supervisor.paused_seconds,
            min_distance=supervisor.min_distance,
            makespan=loop.makespan,
            finished=loop.phase == "done",
            home_q=loop.poses[0].copy(),
            skipped_steps=self.skipped,
        )


def run_episode(
    workcell: Workcell,
    episode: HandEpisode,
    planner: Planner,
    planning_period: float = 1.0,
    dt: float | None = None,
    supervisor_config: SafetyConfig | None = None,
    forecast_fn: Callable[[float], HandForecast | None] | None = None,
    max_seconds: float = 120.0,
    hand_source: HandSourceConfig | None = None,
    separation: SeparationConfig | None = None,
    safety_mode: str | None = None,
) -> EpisodeLog:
    """Run the loop in simulation on ``episode``: a simulated UR10e at home, a simulated tracker
    (``hand_source``, default :class:`HandSourceConfig`: noise, latency, dropouts, occlusion),
    the simulated clock; then measure the run against the episode's truth.

    ``dt`` is the loop period (default one frame of the episode, ``1 / episode.fps``).
    ``safety_mode`` overrides the workcell's ``[safety] mode``; ``supervisor_config`` and
    ``separation`` are the strict mode's settings (:func:`~forehand.hrc.safety.modes.
    make_supervisor`). The PFL mode senses contacts on the episode's true hands.
    """
    from forehand.hrc.arm.robot import SimulatedUR10e
    from forehand.hrc.perception.hands import SimulatedHandSource
    from forehand.hrc.safety.audit import separation_audit
    from forehand.hrc.safety.supervisor import arm_segments

    from .clock import SimulatedClock

    dt = 1.0 / episode.fps if dt is None else float(dt)
    robot = SimulatedUR10e(workcell)
    robot.connect()
    base = base_transform(workcell.robot)

    def capsules():
        starts, ends, radii = arm_segments(robot.q, base)
        return starts, ends, radii

    source = SimulatedHandSource(
        lambda frame: observed_hands(episode, frame), episode.num_frames, episode.fps,
        hand_source, np.asarray(workcell.camera.position), capsules,
    )  # fmt: skip
    supervisor = make_supervisor(workcell, safety_mode, config=supervisor_config,
                                 separation=separation, check_period=dt)  # fmt: skip
    log = run_loop(
        workcell, robot, source, SimulatedClock(robot), planner, period=dt,
        planning_period=planning_period, supervisor=supervisor, forecast_fn=forecast_fn,
        max_seconds=max_seconds,
        true_hands=lambda t: observed_hands(episode, int(math.floor(t * episode.fps + 1e-9))),
    )  # fmt: skip
    robot.disconnect()
    truth = np.stack([observed_hands(episode, int(math.floor(t * episode.fps + 1e-9)))
                      for t in log.times])  # fmt: skip
    audit = separation_audit(workcell, log, truth, supervisor)
    log.true_min_distance = audit.min_distance
    log.separation_violations = audit.violations
    log.violation_seconds = audit.violation_seconds
    log.fast_hand_violations = audit.fast_hand_violations
    return log
