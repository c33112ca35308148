"""A shift in simulation: a person with a routine, a job stream, the robot and a planner.

:func:`run_shift` wires the loop (:func:`~forehand.hrc.runtime.run.run_loop`) to the simulated
world: a :class:`~forehand.hrc.sim.worker.Worker` who works through ``units`` units and reacts
to the arm, its :class:`~forehand.hrc.sim.worker.JobBoard` as the loop's job stream, the
simulated tracker reporting the person's hands (noise, latency, dropouts, occlusion by the arm)
and the simulated arm and clock. The person starts ``warmup_seconds`` before the robot (so a
forecaster has history); loop time 0 is the robot's start. Every planner on a seed meets the
same person, routine, workcell and units (:mod:`forehand.hrc.sim.worker` draws a unit's
randomness from the unit alone).

Planner specs (:func:`~forehand.hrc.runtime.specs.parse_planner`, forecasters resolved
there): ``static``, ``reactive``, ``proactive:FORECAST`` (the
proactive planner on dense forecast tracks, :mod:`forehand.hrc.scenario.shift_forecasts`) and
``priority:RULE[+DELAYs]`` (the hindsight reference's candidate policies; ``fifo``, ``tour`` and
``gate`` run from the spec alone, ``gate-first`` = ``priority:gate``, the fixed baseline that
serves the inspection the person waits for first);
``proactive:track`` / ``proactive:TRACK_CKPT.pt``: the probabilistic planner
(:mod:`forehand.hrc.planning.probabilistic`) on the track forecaster
(:mod:`forehand.hrc.tracks`: the hand source's reports and the work as the cell knows it, no
rendering); ``proactive:video`` (or ``default``) / ``proactive:CKPT.pt``: the proactive planner
on the video forecaster, reading the shift's overhead frames
(:mod:`forehand.hrc.scenario.shift_frames`, rendered at 160 x 120 from what has happened: the
person's hands and the arm where it was).
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass, field, replace

import numpy as np

from forehand.hrc.arm.ur10e import base_transform
from forehand.hrc.cell.workcell import Workcell
from forehand.hrc.perception.hands import HandSourceConfig
from forehand.hrc.runtime.clock import SimulatedClock
from forehand.hrc.runtime.run import EpisodeLog, LoopRun, drive
from forehand.hrc.runtime.specs import (
    LEARNED_OCCUPANCY,
    STATE_RULES,
    VIDEO_FRAME,
    is_track_forecaster,
    is_video_forecaster,
    parse_planner,
    track_forecaster,
    video_forecaster,
)
from forehand.hrc.safety.separation import SeparationConfig
from forehand.hrc.safety.supervisor import SafetyConfig
from forehand.hrc.scenario.episode_frames import with_image_size
from forehand.hrc.scenario.shift_forecasts import make_forecast
from forehand.hrc.scenario.shift_frames import ShiftFrames, video_forecast
from forehand.hrc.sim.routine import RoutineBook
from forehand.hrc.sim.worker import JobBoard, Person, PersonConfig, Worker, draw_person


@dataclass(frozen=True)
class ShiftConfig:
    """One shift's settings (seconds)."""

    units: int = 12  # the fixed workload
    warmup_seconds: float = 3.0  # the person works alone this long before the robot starts
    max_seconds: float = 300.0  # the loop gives up after this (the shift counts as unfinished)
    planning_period: float = 1.0
    person: PersonConfig = field(default_factory=PersonConfig)
    hand_source: HandSourceConfig = field(default_factory=HandSourceConfig)

    def __post_init__(self) -> None:
        if isinstance(self.units, bool) or not isinstance(self.units, int) or self.units < 1:
            raise ValueError(f"shift.units must be a positive integer, got {self.units!r}")
        for name in ("warmup_seconds", "max_seconds", "planning_period"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0) or (
                name != "warmup_seconds" and value == 0
            ):
                raise ValueError(f"shift.{name} must be finite and positive, got {value}")


class _Jobs:
    """The board in the loop's clock (the board keeps the shift's, warm-up included)."""

    def __init__(self, board: JobBoard, offset: float) -> None:
        self.board, self.offset = board, offset

    def pending(self) -> tuple[int, ...]:
        return self.board.pending()

    def inspected(self, workpiece: int, time: float) -> None:
        self.board.inspected(workpiece, time + self.offset)

    def released_at(self, workpiece: int) -> float:
        """When ``workpiece`` was released, in loop seconds (negative: during the warm-up)."""
        return self.board.released_at(workpiece) - self.offset

    def waiting_for(self) -> int | None:
        """The pending workpiece the person waits for now (the board's button)."""
        return self.board.waiting_for

    @property
    def finished(self) -> bool:
        return self.board.finished


@dataclass
class ShiftRun:
    """One planner on one shift: the loop's log, the person and the job board afterwards."""

    planner: str
    seed: int
    log: EpisodeLog
    worker: Worker
    board: JobBoard
    warmup: float


def run_shift(
    workcell: Workcell,
    seed: int,
    planner: str,
    config: ShiftConfig | None = None,
    *,
    person: Person | None = None,
    routines: RoutineBook | None = None,
    safety: SafetyConfig | None = None,
    separation: SeparationConfig | None = None,
    planner_factory=None,
    observer=None,
    safety_mode: str | None = None,
    ghost: bool = False,
    planner_seed: int | None = None,
) -> ShiftRun:
    """Run ``planner`` (a spec, :func:`~forehand.hrc.runtime.specs.parse_planner`) through shift ``seed``.

    ``person`` defaults to :func:`~forehand.hrc.sim.worker.draw_person` of ``seed``;
    ``planner_factory(workcell, worker, board, hands)``, when given, builds the planner
    instead (the fixed policies of the references); ``observer(workcell, worker, board, hands,
    robot)``, when given, is called once before the loop starts (a recorder registers its
    listeners on ``hands.listeners``). ``safety_mode`` overrides the workcell's ``[safety]
    mode`` (the planners see the workcell with it); ``safety`` and ``separation`` are the
    strict mode's settings (and ``safety``'s approach distance, hysteresis and hand radius in
    every mode). The PFL mode senses contacts on the person's true hands. ``ghost`` and
    ``planner_seed``: :func:`prepare_shift`."""
    shift = prepare_shift(
        workcell, seed, planner, config, person=person, routines=routines, safety=safety,
        separation=separation, planner_factory=planner_factory, observer=observer,
        safety_mode=safety_mode, ghost=ghost, planner_seed=planner_seed,
    )  # fmt: skip
    try:
        drive(shift.run)
    finally:
        if shift.frames is not None:
            shift.frames.close()
    return finish_shift(shift)


class _World:
    """The simulated world's callbacks as bound methods (so that a deep copy of a shift copies
    the world they act on, where closures would go on acting on the original)."""

    def __init__(self, worker: Worker, robot, base: np.ndarray, warm: int, sees_arm: bool) -> None:
        self.worker, self.robot, self.base, self.warm = worker, robot, base, warm
        self.fps = worker.fps
        self.sees_arm = sees_arm  # False: the person ignores the arm (the ghost reference)
        self.arm_path: list[np.ndarray] | None = []  # the arm at every step (video frames)

    def capsules(self):
        from forehand.hrc.safety.supervisor import arm_segments

        return arm_segments(self.robot.q, self.base)

    def person_arm(self):
        return self.capsules() if self.sees_arm else None

    def truth(self, frame: int) -> np.ndarray:
        return self.worker.positions(frame + self.warm)

    def on_step(self, t: float) -> None:
        if self.arm_path is not None:
            self.arm_path.append(self.robot.q.copy())
        arm = self.capsules if self.sees_arm else None
        self.worker.advance_to(self.warm + int(math.floor(t * self.fps + 1e-9)) + 1, arm)

    def true_hands(self, t: float) -> np.ndarray:  # the person's hands now (on_step advanced them)
        return self.worker.positions(self.warm + int(math.floor(t * self.fps + 1e-9)))


@dataclass
class ShiftSim:
    """A shift set up and not yet run: the loop's :class:`~forehand.hrc.runtime.run.LoopRun` and
    what :func:`finish_shift` measures afterwards. Everything in it is plain data, so
    ``copy.deepcopy`` forks the whole simulation (person, robot, tracker, supervisor, planner,
    random states)."""

    planner: str
    seed: int
    run: object  # LoopRun
    world: _World
    board: JobBoard
    workcell: Workcell
    supervisor: object
    warmup: float
    frames: object = None  # the video forecaster's frames, closed after the run


def prepare_shift(
    workcell: Workcell,
    seed: int,
    planner: str,
    config: ShiftConfig | None = None,
    *,
    person: Person | None = None,
    routines: RoutineBook | None = None,
    safety: SafetyConfig | None = None,
    separation: SeparationConfig | None = None,
    planner_factory=None,
    observer=None,
    safety_mode: str | None = None,
    ghost: bool = False,
    planner_seed: int | None = None,
) -> ShiftSim:
    """:func:`run_shift`'s shift, set up to run (``forehand.hrc.runtime.run.drive(sim.run)``).

    ``ghost``: the arm never slows or stops for hands
    (:class:`~forehand.hrc.safety.ghost.GhostSupervisor`) and the person neither holds off
    the arm nor makes room for it: the ghost reference. ``planner_seed`` replaces the seed in
    the planner's settings (its sequencer's random starts; the noise-floor reference)."""
    from forehand.hrc.arm.robot import SimulatedUR10e
    from forehand.hrc.perception.hands import SimulatedHandSource
    from forehand.hrc.safety.modes import make_supervisor, with_safety_mode

    workcell = with_safety_mode(workcell, safety_mode)
    config = config or ShiftConfig()
    person = person or draw_person(seed, workcell, config.person, routines)
    board = JobBoard(config.units)
    worker = Worker(workcell, person, board, config.person, seed=seed)
    fps = worker.fps
    warm = int(round(config.warmup_seconds * fps))
    robot = SimulatedUR10e(workcell)
    robot.connect()
    world = _World(worker, robot, base_transform(workcell.robot), warm, sees_arm=not ghost)
    worker.advance_to(warm, world.person_arm)  # the person starts alone; the arm waits at home
    total = warm + int(math.ceil((config.max_seconds + 1.0) * fps))
    hand_config = config.hand_source
    if hand_config.seed == 0:  # the tracker's dropouts differ per shift, same for every planner
        hand_config = replace(hand_config, seed=int(seed) + 1)
    source = SimulatedHandSource(world.truth, total - warm, fps, hand_config,
                                 np.asarray(workcell.camera.position), world.capsules)  # fmt: skip
    history = _ReportHistory(source)
    forecast_fn, frames = None, None
    if planner_factory is not None:
        made = planner_factory(workcell, worker, board, history)
        name = str(getattr(made, "name", planner))
    else:
        made, forecast_fn, frames, observe = _build(planner, workcell, worker, board, history,
                                                    warm, safety, world.arm_path)  # fmt: skip
        name = planner
        if observe is not None:
            observe(workcell, worker, board, history, robot)
    if frames is None:
        world.arm_path = None  # nobody reads it: a fork need not copy it
    if planner_seed is not None:
        made.settings = replace(made.settings, seed=int(planner_seed))
    if observer is not None:
        observer(workcell, worker, board, history, robot)
    if ghost:
        from forehand.hrc.safety.ghost import GhostSupervisor

        supervisor = GhostSupervisor(workcell, safety, check_period=1.0 / fps)
    else:
        supervisor = make_supervisor(workcell, config=safety, separation=separation,
                                     check_period=1.0 / fps)  # fmt: skip
    run = LoopRun(
        workcell, robot, history, SimulatedClock(robot), made, period=1.0 / fps,
        planning_period=config.planning_period, supervisor=supervisor,
        max_seconds=config.max_seconds, jobs=_Jobs(board, config.warmup_seconds),
        on_step=world.on_step, forecast_fn=forecast_fn, true_hands=world.true_hands,
    )  # fmt: skip
    return ShiftSim(name, int(seed), run, world, board, workcell, supervisor,
                    config.warmup_seconds, frames)  # fmt: skip


def build_planner(shift: ShiftSim, spec: str, safety: SafetyConfig | None = None):
    """Another planner of ``spec`` in the world of ``shift`` (reading its person, board and
    hands): the clairvoyant reference's other base policies. Specs whose planner needs its
    own frames, forecast function or observer (the learned forecasters) are refused."""
    made, forecast_fn, frames, observe = _build(spec, shift.workcell, shift.world.worker,
                                                shift.board, shift.run.hands, shift.world.warm,
                                                safety, None)  # fmt: skip
    if forecast_fn is not None or frames is not None or observe is not None:
        raise ValueError(f"planner {spec!r} cannot run beside another in one shift")
    return made


def finish_shift(shift: ShiftSim) -> ShiftRun:
    """The :class:`ShiftRun` of a shift whose loop has ended: the log measured against the
    person's true hands."""
    from forehand.hrc.safety.audit import separation_audit

    world, log = shift.world, shift.run.log()
    log.planner = shift.planner
    world.robot.disconnect()
    worker, warm, fps = world.worker, world.warm, world.fps
    worker.advance_to(warm + int(math.floor(log.times[-1] * fps + 1e-9)) + 1)
    true = np.stack([worker.positions(warm + int(math.floor(t * fps + 1e-9))) for t in log.times])
    audit = separation_audit(shift.workcell, log, true, shift.supervisor)
    log.true_min_distance = audit.min_distance
    log.separation_violations = audit.violations
    log.violation_seconds = audit.violation_seconds
    log.fast_hand_violations = audit.fast_hand_violations
    return ShiftRun(shift.planner, shift.seed, log, worker, shift.board, shift.warmup)


def _build(spec, workcell, worker, board, history, warm, safety, arm_path):
    """(planner, forecast_fn for the loop or None, the frames to close or None, an observer to
    register or None) of ``spec``."""
    from forehand.hrc.planning.oracle import OraclePlanner
    from forehand.hrc.planning.registry import make_planner

    name, arg = parse_planner(spec)
    if name == "static":
        return make_planner("static", workcell), None, None, None
    if name == "reactive":
        return make_planner("reactive", workcell, safety=safety), None, None, None
    if name == "proactive" and is_track_forecaster(arg):
        from forehand.hrc.planning.probabilistic import ProbabilisticPlanner
        from forehand.hrc.scenario.track_observer import ShiftObserver  # torch
        from forehand.hrc.tracks.forecaster import LiveTrackForecast  # torch

        forecaster = track_forecaster(arg, workcell)
        observer = ShiftObserver(forecaster.history_seconds)
        live = LiveTrackForecast(forecaster, observer)
        planner = ProbabilisticPlanner(workcell, predict=live, safety=safety)
        return planner, None, None, observer
    if name == "proactive" and is_video_forecaster(arg):
        cell = with_image_size(workcell, VIDEO_FRAME)
        frames = ShiftFrames(cell, worker, arm_path, warm)
        forecast_fn = video_forecast(cell, frames, video_forecaster(arg), warm / worker.fps)
        planner = make_planner("proactive", cell, config=LEARNED_OCCUPANCY, safety=safety)
        return planner, forecast_fn, frames, None
    if name == "proactive":
        forecast = make_forecast(arg, workcell, worker, board, history, warm / worker.fps)
        return OraclePlanner(workcell, truth=forecast, safety=safety), None, None, None
    rule, _, delay = (arg or "").partition("+")
    if name == "priority" and rule in STATE_RULES:  # e.g. gate-first, priority:gate+1s
        from forehand.hrc.planning.priority import PriorityPlanner

        seconds = float(delay.removesuffix("s")) if delay else 0.0
        return PriorityPlanner(workcell, rule, delay=seconds), None, None, None
    raise ValueError(f"planner {spec!r} needs a planner_factory")


class _ReportHistory:
    """A HandSource that remembers its last reports (for forecasts made from them)."""

    def __init__(self, source, keep: int = 30) -> None:
        self.source = source
        self.reports: deque = deque(maxlen=keep)
        self.listeners: list = []  # called with (now, report) after every read

    def read(self, now: float):
        report = self.source.read(now)
        self.reports.append(report)
        for listener in self.listeners:
            listener(now, report)
        return report
