"""The collaboration loop in simulation time: hands -> (forecast) -> planner -> robot, supervised.

Every frame of a :class:`~forehand.hrc.sim.people.HandEpisode` the true palm centres of that frame
are the *observed* hands (NaN where a hand is not present, and after the episode's end). Every
``planning_period`` seconds, and whenever the robot has finished a visit, the loop builds a
:class:`~forehand.hrc.planning.contract.PlanningState` and asks the planner for an order of the remaining
workpieces. The robot visits the first workpiece of the newest order (``MoveJ`` to its inspection
pose, then ``Dwell`` its service time), then asks again; when none remain it returns home.

Commitment: once the robot is on its way to a workpiece it keeps that target, except while the
supervisor holds it (the arm is at rest then), or when the newest decision says ``retarget``
(the planner found the target becomes busy before the robot could finish there): then a newer
order with another first workpiece re-targets it (the simulated arm stops at once and sets off
anew). A started service (dwell) is always finished. An idle robot sets off for the first
workpiece no earlier than the decision's ``depart_at`` (waiting where it is, not over a hand). The safety supervisor is consulted
every frame (and at every instant a visit ends) with the current target, and pauses or resumes
the robot whatever the planner said. ``robot_node`` in the planning state is the node the robot
last reached (0 = home, ``i`` = workpiece ``i - 1``); the current target stays in ``remaining``
until its service ends.

The oracle's ``true_future_m`` are the episode's hands every ``ORACLE_STEP`` frames over the next
``ORACLE_HORIZON`` seconds (NaN for hands not present): the whole true future, not only the
FHP key times, so that it bounds what any forecast could give. :func:`true_future` gives the
key-time view (1, 16, 31, 46 frames ahead and the next contact) for perfect-forecast studies.
"""

from __future__ import annotations

import math
import time as _time
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from forehand.forecasting.forecast import HandForecast

from forehand.hrc.sim.people import HandEpisode
from forehand.hrc.planning.contract import PlanDecision, Planner, PlanningState
from forehand.hrc.arm.robot import Dwell, MoveJ, Pause, Resume, SimulatedUR10e, Stop
from forehand.hrc.safety.supervisor import SafetyConfig, SafetySupervisor
from forehand.hrc.arm.travel import robot_poses
from forehand.hrc.cell.workcell import Workcell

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
    times: np.ndarray  # (N,) s
    q: np.ndarray  # (N, 6) rad
    paused: np.ndarray  # (N,) bool: the robot held by the supervisor
    target: np.ndarray  # (N,) int: workpiece moved to or dwelt at, -1 for none (home/idle)
    hands: np.ndarray  # (N, 2, 3) observed palm centres, NaN = not seen
    distance: np.ndarray  # (N,) hand-to-arm surface distance (m), inf = no hand seen
    target_distance: np.ndarray  # (N,) hand to the target's footprint (m), inf = none
    visits: list[Visit] = field(default_factory=list)
    decisions: list[tuple[float, PlanDecision]] = field(default_factory=list)
    solve_seconds: list[float] = field(default_factory=list)  # wall clock of each plan() call
    safety_stops: int = 0
    paused_seconds: float = 0.0
    min_distance: float = math.inf
    makespan: float = math.nan  # back home after the last visit; NaN when not finished
    finished: bool = False
    home_q: np.ndarray | None = None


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


class _Loop:
    """The state of one run (kept small: the run itself is :func:`run_episode`)."""

    def __init__(self, workcell, episode, planner, planning_period, supervisor_config, forecast_fn):
        self.workcell, self.episode, self.planner = workcell, episode, planner
        self.planning_period, self.forecast_fn = planning_period, forecast_fn
        self.poses = robot_poses(workcell)  # home, then each inspection pose
        self.robot = SimulatedUR10e(workcell)
        self.robot.connect()
        self.supervisor = SafetySupervisor(workcell, supervisor_config)
        self.remaining = list(range(len(workcell.workpieces)))
        self.node = 0
        self.order: tuple[int, ...] = ()
        self.depart_at: float | None = None
        self.retarget = False
        self.target: int | None = None
        self.phase = "idle"  # idle, moving, dwelling, homing, done
        self.arrival = math.nan
        self.service_start = math.nan
        self.next_plan = 0.0
        self.events_seen = 0
        self.visits: list[Visit] = []
        self.decisions: list[tuple[float, PlanDecision]] = []
        self.solve_seconds: list[float] = []
        self.makespan = math.nan

    def plan(self, now: float, hands: np.ndarray) -> None:
        frame = int(math.floor(now * self.episode.fps + 1e-9))
        future, future_times = dense_future(self.episode, frame)
        state = PlanningState(
            time=now,
            robot_node=self.node,
            remaining=tuple(self.remaining),
            hands_now_m=hands,
            forecast=None if self.forecast_fn is None else self.forecast_fn(now),
            true_future_m=future,
            true_future_times=future_times,
            robot_q=self.robot.q.copy(),
            moving_to=self.target if self.phase == "moving" else None,
        )
        tic = _time.perf_counter()
        decision = self.planner.plan(state)
        self.solve_seconds.append(_time.perf_counter() - tic)
        if sorted(decision.order) != sorted(self.remaining):
            raise ValueError(
                f"planner {getattr(self.planner, 'name', self.planner)!r} returned order "
                f"{decision.order}, not a permutation of the remaining workpieces {state.remaining}"
            )
        self.decisions.append((now, decision))
        self.order = tuple(decision.order)
        self.depart_at, self.retarget = decision.depart_at, bool(decision.retarget)
        self.next_plan = now + self.planning_period

    def collect_events(self) -> None:
        """Advance the phase on the robot's exact start / finish events, in order."""
        for event in self.robot.events[self.events_seen :]:
            command, finish = event.command, event.kind == "finish"
            if self.phase == "moving" and finish and isinstance(command, MoveJ):
                self.arrival, self.phase, self.node = event.time, "dwelling", self.target + 1
            elif self.phase == "dwelling" and isinstance(command, Dwell):
                if not finish:
                    self.service_start = event.time
                    continue
                self.visits.append(Visit(self.target, self.arrival, self.service_start, event.time))
                self.remaining.remove(self.target)
                self.target, self.phase = None, "idle"
                self.next_plan = event.time  # plan again now
            elif self.phase == "homing" and finish and isinstance(command, MoveJ):
                self.node, self.phase, self.makespan = 0, "done", event.time
        self.events_seen = len(self.robot.events)

    def dispatch(self, now: float) -> None:
        if self.phase == "idle":
            if self.remaining:
                if self.depart_at is not None and now < self.depart_at - 1e-9:
                    return  # the planner wants it to wait here
                self.go(self.order[0] if self.order else self.remaining[0])
            else:
                self.target, self.phase = None, "homing"
                self.robot.send(MoveJ(self.poses[0]))
        elif self.phase == "moving" and self.order and (self.robot.paused or self.retarget):
            first = self.order[0]
            if first != self.target:
                self.robot.send(Stop())
                if self.depart_at is not None and now < self.depart_at - 1e-9:
                    self.target, self.phase = None, "idle"  # wait here for the new first
                else:
                    self.go(first)

    def go(self, workpiece: int) -> None:
        self.target, self.phase = workpiece, "moving"
        self.service_start = math.nan
        self.robot.send(MoveJ(self.poses[workpiece + 1]))
        self.robot.send(Dwell(self.workcell.workpieces[workpiece].service_time))

    def supervise(self, now: float, hands: np.ndarray) -> None:
        hold = self.supervisor.update(now, self.robot.q, self.target, hands)
        if hold and not self.robot.paused:
            self.robot.send(Pause())
        elif not hold and self.robot.paused:
            self.robot.send(Resume())

    def instant(self, now: float, hands: np.ndarray) -> None:
        """Decide at one instant: events, planning, dispatch, supervision."""
        self.collect_events()
        if (
            self.phase != "done"
            and self.remaining
            and (now >= self.next_plan - 1e-9 or not self.decisions)
        ):
            self.plan(now, hands)
        if self.phase != "done":
            self.dispatch(now)
        self.supervise(now, hands)


def run_episode(
    workcell: Workcell,
    episode: HandEpisode,
    planner: Planner,
    planning_period: float = 1.0,
    dt: float | None = None,
    supervisor_config: SafetyConfig | None = None,
    forecast_fn: Callable[[float], HandForecast | None] | None = None,
    max_seconds: float = 120.0,
) -> EpisodeLog:
    """Run the loop from t = 0 until the robot is home after its last visit or ``max_seconds``.

    ``dt`` is the step (default one frame of the episode, ``1 / episode.fps``); the hands of
    frame ``floor(t * fps)`` are observed during a step. Within a step the robot is advanced to
    the exact instant a visit ends, so the next command starts without losing time.
    """
    dt = 1.0 / episode.fps if dt is None else float(dt)
    if not dt > 0 or not planning_period > 0 or not max_seconds > 0:
        raise ValueError(
            f"dt, planning_period and max_seconds must be positive, got {dt}, "
            f"{planning_period}, {max_seconds}"
        )
    loop = _Loop(workcell, episode, planner, planning_period, supervisor_config, forecast_fn)
    robot = loop.robot
    times, qs, paused, targets, hands_log, distance, target_distance = ([] for _ in range(7))
    step = 0
    while True:
        now = step * dt
        hands = observed_hands(episode, int(math.floor(now * episode.fps + 1e-9)))
        loop.instant(now, hands)
        times.append(now)
        qs.append(robot.q.copy())
        paused.append(robot.paused)
        targets.append(-1 if loop.target is None else loop.target)
        hands_log.append(hands)
        distance.append(loop.supervisor.last_distance)
        target_distance.append(loop.supervisor.last_target_distance)
        if loop.phase == "done" or now >= max_seconds:
            break
        end = (step + 1) * dt
        while robot.time < end - 1e-12:
            robot.step(end - robot.time, until_idle=True)
            if robot.time < end - 1e-12:  # the robot went idle inside the step
                loop.instant(robot.time, hands)
        robot.time = end  # no drift: steps are k * dt
        step += 1
    sup = loop.supervisor
    return EpisodeLog(
        planner=str(getattr(planner, "name", type(planner).__name__)),
        dt=dt,
        times=np.array(times),
        q=np.array(qs),
        paused=np.array(paused, dtype=bool),
        target=np.array(targets, dtype=int),
        hands=np.array(hands_log),
        distance=np.array(distance),
        target_distance=np.array(target_distance),
        visits=loop.visits,
        decisions=loop.decisions,
        solve_seconds=loop.solve_seconds,
        safety_stops=sup.safety_stops,
        paused_seconds=sup.paused_seconds,
        min_distance=sup.min_distance,
        makespan=loop.makespan,
        finished=loop.phase == "done",
        home_q=loop.poses[0].copy(),
    )
