"""The live cell: the simulation's loop over a camera, a hand detector and a robot, on a clock.

:func:`run_live` wires the real interfaces around the same
:func:`~forehand.hrc.runtime.run.run_loop` the simulation runs:

* a capture thread (:class:`~forehand.hrc.live.capture.Capture`) stamps frames on the session
  clock into a ring buffer;
* perception, in its own thread at camera rate, turns the newest frame into a
  :class:`~forehand.hrc.perception.hands.HandReport` (``hands.process(image, t)``; the loop
  reads the newest with ``hands.read(now)``), skipping frames when it is slower than the camera;
* forecasts in their own worker at >= 1 Hz (:class:`~forehand.hrc.live.forecast_worker.ForecastWorker`),
  each one making the loop replan at once;
* the loop itself steps at the camera's frame period: observe the robot, plan when due,
  dispatch, and the safety supervisor every step.

Every stage's latency is measured (:class:`~forehand.hrc.live.latency.LatencyLog`) and, with a
recorder, every frame, report, forecast, plan, robot state, command, supervisor event and
latency is recorded. Ctrl-C or an error anywhere stops the arm first (the loop sends ``Stop``,
then the robot is disconnected, which for a real UR waits for the arm to stand still), and only
then is the recording closed, intact.

Faults in a run: a robot controller that stops answering is an error (the arm is stopped where
it still can be, :class:`~forehand.hrc.arm.robot.RobotConnectionLost` names it); a camera that
ends before the work does stops the arm and says so (``LiveRun.camera_ended``); hand reports
older than ``LiveConfig.stale_after`` (a camera or perception that stalls) hold the arm until
they come again (:mod:`~forehand.hrc.live.stall_guard`); a forecast worker that raises makes the
planner fall back to reactive (:mod:`~forehand.hrc.live.fallback`). At the end the measured
latencies go into the session, with a warning when perception is slower at p99 than the cell
assumes (:mod:`~forehand.hrc.live.latency_budget`). Each is said once on the console and
recorded as an event (``stall``, ``stall_end``, ``camera_end``, ``fallback``, ``latency``,
``warning``).

``realtime=False`` runs a file or recording as fast as it decodes, on the frames' own times,
with a simulated robot on simulation time and perception and forecasts in the loop's thread:
the same run every time, which is how a recorded session's plans are reproduced.
"""

from __future__ import annotations

import math
import threading
import time as _time
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from forehand.hrc.arm.robot import Command, Pause, Resume, Robot, RobotObservation, Stop
from forehand.hrc.arm.ur10e import base_transform
from forehand.hrc.cell.workcell import Workcell
from forehand.hrc.live.capture import Capture
from forehand.hrc.live.frames import Frame, FrameSource
from forehand.hrc.live.latency import LatencyLog
from forehand.hrc.live.latency_budget import (
    MEASURED_STAGE,
    assumed_perception_latency,
    latency_fields,
    perception_latency_warning,
)
from forehand.hrc.live.stall_guard import StaleReportGuard
from forehand.hrc.perception.hands import HandReport
from forehand.hrc.planning.contract import PlanDecision, PlanningState
from forehand.hrc.runtime.clock import WallClock
from forehand.hrc.runtime.run import EpisodeLog, run_loop
from forehand.hrc.runtime.specs import is_track_forecaster, parse_planner
from forehand.hrc.safety.modes import make_supervisor
from forehand.hrc.safety.separation import SeparationConfig
from forehand.hrc.tracks.features import tool_position

__all__ = ["LiveConfig", "LiveRun", "run_live", "live_planner", "LIVE_PLANNERS"]

LIVE_PLANNERS = "static, reactive, proactive:track or proactive:TRACK_CHECKPOINT.pt"


@dataclass(frozen=True)
class LiveConfig:
    """How a live run goes: its length, real time or as fast as possible, the planning and
    forecasting periods (s) and the capture ring's size (frames)."""

    seconds: float = 120.0
    realtime: bool = True
    planning_period: float = 1.0
    forecast_period: float = 1.0
    ring: int = 32
    # The longest a replan may hold the loop (and with it the supervisor) up, s: the speed and
    # separation distance assumes the supervisor runs every frame period + this. A loop step
    # that comes later is counted and recorded (a "late" event).
    plan_budget: float = 0.1
    perception_latency: float = 0.05  # capture to report, as the separation distance assumes
    # A hand report older than this (s) means the camera or perception stalled: the hands are
    # taken as lost and the arm is held until reports come again (live/stall_guard.py).
    stale_after: float = 0.5

    def __post_init__(self) -> None:
        if not (math.isfinite(self.seconds) and self.seconds > 0):
            raise ValueError(f"run.seconds must be positive, got {self.seconds}")
        if not self.planning_period > 0:
            raise ValueError(f"run.planning_period must be positive, got {self.planning_period}")
        if not 0 < self.forecast_period <= 1.0:
            raise ValueError(f"run.forecast_period must be in (0, 1] s, got {self.forecast_period}")
        if self.ring < 2:
            raise ValueError(f"run.ring must be at least 2 frames, got {self.ring}")
        for name in ("plan_budget", "perception_latency"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0):
                raise ValueError(f"run.{name} must be finite and >= 0, got {value}")
        if not (math.isfinite(self.stale_after) and self.stale_after > 0):
            raise ValueError(f"run.stale_after must be positive, got {self.stale_after}")

    def separation(self, fps: float) -> SeparationConfig:
        """The speed and separation settings of a run at ``fps``: the supervisor's period is
        the frame period plus the plan budget, not the simulation's one frame."""
        return SeparationConfig(perception_latency=self.perception_latency,
                                supervisor_period=1.0 / fps + self.plan_budget)  # fmt: skip


@dataclass
class LiveRun:
    """What a live run did. ``log`` is None when it was interrupted or failed."""

    log: EpisodeLog | None
    latency: LatencyLog
    frames: int = 0
    frames_skipped: int = 0
    forecasts: int = 0
    plans: int = 0
    late_steps: int = 0  # loop steps that came later than the separation distance assumes
    interrupted: bool = False
    error: str = ""
    warm_up_seconds: float = 0.0
    camera_ended: bool = False  # the camera stream ended before the run did (the arm stopped)
    stalls: int = 0  # times the hand reports went stale (the arm held; live/stall_guard.py)
    stalled_seconds: float = 0.0
    fallback: str = ""  # why the planner fell back to reactive (live/fallback.py); "" if not
    warnings: list[str] = field(default_factory=list)  # said at the end (the latency check)

    @property
    def visits(self) -> list:
        return [] if self.log is None else list(self.log.visits)


class _RecordingRobot:
    """The robot, with every command and observation handed to the recorder (and the newest
    observation kept for perception's tool position)."""

    def __init__(self, robot: Robot, recorder, clock: Callable[[], float],
                 listeners: tuple = ()) -> None:  # fmt: skip
        self.robot, self.recorder, self.clock = robot, recorder, clock
        self.listeners = list(listeners)  # called with every observation
        self.last: RobotObservation | None = None

    def connect(self) -> None:
        self.robot.connect()

    def observe(self) -> RobotObservation:
        obs = self.robot.observe()
        self.last = obs
        if self.recorder is not None:
            self.recorder.robot(obs)
        for listener in self.listeners:
            listener(obs)
        return obs

    def send(self, command: Command) -> None:
        if self.recorder is not None:
            t = self.clock()
            self.recorder.command(t, command)
            if isinstance(command, Pause):
                self.recorder.event(t, "hold", "the supervisor holds the arm")
            elif isinstance(command, Resume):
                self.recorder.event(t, "resume", "the supervisor releases the arm")
        self.robot.send(command)

    def disconnect(self) -> None:
        self.robot.disconnect()


class _RecordingPlanner:
    """The planner, with every (state, decision) recorded and its latency measured."""

    def __init__(self, planner, recorder, latency: LatencyLog, start: Callable[[], float],
                 listeners: tuple = ()) -> None:  # fmt: skip
        self.planner, self.recorder, self.latency, self.start = planner, recorder, latency, start
        self.listeners = list(listeners)  # called with every planning state
        self.name = str(getattr(planner, "name", type(planner).__name__))
        self.count = 0

    def plan(self, state: PlanningState) -> PlanDecision:
        tic = _time.perf_counter()
        decision = self.planner.plan(state)
        self.latency.add("plan", _time.perf_counter() - tic)
        self.count += 1
        for listener in self.listeners:
            listener(state)
        if self.recorder is not None:
            self.recorder.plan(state.time + self.start(), state, decision)
        return decision


def live_planner(spec: str, workcell: Workcell, predict=None):
    """The planner of ``spec`` for a live run (``LIVE_PLANNERS``); ``predict``: the forecast
    worker's newest forecast, for ``proactive:track``."""
    from forehand.hrc.planning.registry import make_planner

    name, arg = parse_planner(spec)
    if name in ("static", "reactive"):
        return make_planner(name, workcell)
    if name == "proactive" and is_track_forecaster(arg):
        from forehand.hrc.planning.probabilistic import ProbabilisticPlanner

        return ProbabilisticPlanner(workcell, predict=predict)
    raise ValueError(f"planner {spec!r} cannot run live (it needs the simulated person's truth "
                     f"or the video forecaster's frame clips); live planners: {LIVE_PLANNERS}")  # fmt: skip


def warm_up(workcell: Workcell, planner: str, forecaster=None) -> float:
    """Plan once on a throwaway planner (and forecast once from an empty history) before the
    run starts, so the first plans of the run do not compile numba kernels while the loop, and
    with it the supervisor, waits (seconds on a fresh install). Returns the seconds it took."""
    from forehand.hrc.tracks.features import ObservationBuilder
    from forehand.hrc.tracks.forecaster import PlannerForecast
    from forehand.hrc.tracks.work_state import WorkState

    tic = _time.perf_counter()
    made = None
    if forecaster is not None:
        empty = ObservationBuilder(workcell, forecaster.history_seconds)
        observation = empty.observation(0.0, WorkState.idle(len(workcell.workpieces)))
        made = PlannerForecast.of(forecaster.predict(observation))
    throwaway = live_planner(planner, workcell, None if made is None else (lambda t: made))
    home = np.asarray(workcell.robot.home_joints, dtype=np.float64)
    throwaway.plan(PlanningState(0.0, 0, tuple(range(len(workcell.workpieces))),
                                 np.full((2, 3), np.nan), robot_q=home))  # fmt: skip
    # Kernels that a plan without a hand in sight never reaches: the clearance of hand points
    # (occupancy, the reactive planner) and a proactive planner's rollout steps.
    from forehand.hrc.planning.proactive import ProactivePlanner
    from forehand.hrc.safety.clearance import ArmClearance

    ArmClearance(workcell).serving_all(np.zeros((1, 2)))
    rolls_out = isinstance(throwaway, ProactivePlanner) and throwaway.settings.use_rollout
    if rolls_out and throwaway.clearance is not None:
        from forehand.hrc.planning.rollout import load_steps

        load_steps(workcell)
    return _time.perf_counter() - tic


def _camera_ended(run: LiveRun, frames: FrameSource, robot, recorder, clock, say) -> None:
    """The camera stream ended before the work did: stop the arm where it is (recorded) and
    say so."""
    run.camera_ended = True
    robot.send(Stop())
    seconds = 0.0 if not len(run.log.times) else float(run.log.times[-1])
    source = "the camera" if frames.live else "the file"
    text = (f"{source} {frames.name} ended after {run.frames} frames, {seconds:.1f} s into the "
            "run, before the work was done: the arm was stopped")  # fmt: skip
    say(text)
    if recorder is not None:
        recorder.event(clock.now(), "camera_end", text, frames=run.frames)


def _check_latency(run: LiveRun, workcell: Workcell, config: LiveConfig, recorder, clock,
                   say) -> None:  # fmt: skip
    """The pipeline's measured latencies into the session, and a warning when perception is
    slower than the cell assumes (live/latency_budget.py)."""
    assumed, setting = assumed_perception_latency(workcell, config.perception_latency)
    warning = perception_latency_warning(run.latency.samples(MEASURED_STAGE), assumed, setting)
    if warning:
        run.warnings.append(warning)
        if not run.error:  # (a failed run's one line is its error; the session keeps the warning)
            say(warning)
    if recorder is not None:
        rows = run.latency.summary()
        measured = next((r for r in rows if r["stage"] == MEASURED_STAGE), None)
        text = ("pipeline latency: no hand report measured" if measured is None else
                f"pipeline latency: capture to report median {measured['median_ms']:.0f} ms, "
                f"p99 {measured['p99_ms']:.0f} ms (assumed {assumed * 1000:.0f} ms)")  # fmt: skip
        recorder.event(clock.now(), "latency", text, **latency_fields(rows, assumed, setting))
        if warning:
            recorder.event(clock.now(), "warning", warning)


def needs_forecaster(spec: str) -> bool:
    return parse_planner(spec)[0] == "proactive"


def run_live(
    workcell: Workcell,
    frames: FrameSource,
    hands,
    robot: Robot,
    planner: str = "proactive:track",
    config: LiveConfig | None = None,
    *,
    recorder=None,
    clock=None,
    say: Callable[[str], None] = lambda text: None,
) -> LiveRun:
    """Run the loop live (module docstring) until every workpiece is inspected and the robot is
    home, ``config.seconds`` pass or the camera ends. ``hands``: ``process(image, t) ->
    HandReport`` and ``read(now) -> HandReport``; ``robot`` not yet connected; ``clock``: the
    session clock (``now()``, ``wait_until(t)``; default ``WallClock.from_now()``; a replay as
    fast as possible passes the simulated robot's clock)."""
    config = config or LiveConfig()
    clock = clock or WallClock.from_now()
    latency = LatencyLog(
        None if recorder is None else lambda stage, s: recorder.latency(clock.now(), stage, s)
    )
    run = LiveRun(None, latency)
    base = base_transform(workcell.robot)
    home = np.asarray(workcell.robot.home_joints, dtype=np.float64)
    start_holder = [0.0]

    worker = None
    if needs_forecaster(planner):
        from forehand.hrc.runtime.specs import parse_planner, track_checkpoint
        from forehand.hrc.tracks.forecaster import TrackForecaster

        # Another camera than the one the network was trained with is accepted live: its
        # inputs are table-frame tracks (fine-tune on the cell's recordings to match its view).
        forecaster = TrackForecaster(track_checkpoint(parse_planner(planner)[1]), workcell,
                                     camera_must_match=False)  # fmt: skip
        if not forecaster.same_camera:
            say(
                f"note: {forecaster.path.name} was trained for another camera than this cell's; "
                "it forecasts from table-frame tracks, fine-tune it on this cell's recordings"
            )

        def on_forecast(t: float, made) -> None:
            if recorder is not None:
                recorder.forecast(t, made.prediction.forecast)

        from forehand.hrc.live.forecast_worker import ForecastWorker

        def on_forecast_error(t: float, error: BaseException) -> None:
            # said once, when it happens; the planner switches at its next plan
            run.fallback = (f"the forecast worker failed ({type(error).__name__}: {error}): "
                            "the planner falls back to reactive for the rest of the run")  # fmt: skip
            say(run.fallback)
            if recorder is not None:
                recorder.event(clock.now(), "fallback", run.fallback, planner="reactive",
                               error=f"{type(error).__name__}: {error}")  # fmt: skip

        worker = ForecastWorker(
            forecaster, workcell, clock.now, config.forecast_period, on_forecast=on_forecast,
            latency=latency, on_error=on_forecast_error,
        )  # fmt: skip
    proxy = _RecordingRobot(robot, recorder, clock.now,
                            () if worker is None else (worker.observe_robot,))  # fmt: skip
    chosen = live_planner(planner, workcell, None if worker is None else worker.latest)
    if worker is not None:  # no forecasts after a worker failure: plan reactively then
        from forehand.hrc.live.fallback import FallbackPlanner
        from forehand.hrc.planning.registry import make_planner

        chosen = FallbackPlanner(chosen, make_planner("reactive", workcell), lambda: worker.error)
    recording_planner = _RecordingPlanner(
        chosen,
        recorder, latency, lambda: start_holder[0],
        () if worker is None else (worker.observe_plan,),
    )  # fmt: skip

    def perceive(frame: Frame) -> HandReport:
        tic = _time.perf_counter()
        report = hands.process(frame.image, frame.time)
        latency.add("perception", _time.perf_counter() - tic)
        latency.add("capture_to_report", clock.now() - frame.time)
        if recorder is not None:
            recorder.frame(frame.time, frame.image)
            recorder.hands(report)
        if worker is not None:
            q = proxy.last.q if proxy.last is not None else home
            worker.observe(report, tool_position(q, base))
        run.frames += 1
        return report

    perception: threading.Thread | None = None
    capture: Capture | None = None
    stop = threading.Event()
    failures: list[BaseException] = []
    ended = threading.Event()

    if config.realtime:
        capture = Capture(frames, clock.now, config.ring, realtime=True)

        def perception_loop() -> None:
            index = -1
            try:
                while not stop.is_set():
                    frame = capture.next_after(index, timeout=0.25)
                    if frame is None:
                        if capture.ended:
                            break
                        continue
                    index = frame.index
                    perceive(frame)
            except BaseException as error:
                failures.append(error)
            finally:
                ended.set()

        perception = threading.Thread(target=perception_loop, name="forehand-perception",
                                      daemon=True)  # fmt: skip

        def on_step(t: float) -> None:
            if failures:
                raise failures[0]

    else:

        def on_step(t: float) -> None:
            frame = frames.read()
            if frame is None:
                ended.set()
                return
            perceive(Frame(frame.index, clock.now(), frame.image))
            if worker is not None:
                worker.step(clock.now())

    def keep_going() -> bool:
        return not ended.is_set()

    step_tic = [None]
    separation = config.separation(frames.fps)
    stall_began = [0.0]

    def on_stall(t: float, stalled: bool, age: float) -> None:
        if stalled:
            stall_began[0] = t
            text = (f"no new hand report for {age:.1f} s (the camera stalled or perception fell "
                    "behind): the hands are taken as lost, the arm is held")  # fmt: skip
        else:
            text = (f"hand reports again after {t - stall_began[0]:.1f} s: the hold for the "
                    "stall ends")  # fmt: skip
        say(text)
        if recorder is not None:
            recorder.event(clock.now(), "stall" if stalled else "stall_end", text,
                           report_age=float(age))  # fmt: skip

    def timed_step(t: float) -> None:
        now = _time.perf_counter()
        if step_tic[0] is not None:
            interval = now - step_tic[0]
            latency.add("loop_interval", interval)
            if config.realtime and interval > separation.supervisor_period:
                run.late_steps += 1
                if recorder is not None:
                    recorder.event(clock.now(), "late", f"loop step {interval * 1000:.0f} ms "
                                   f"after the last (the separation distance assumes "
                                   f"{separation.supervisor_period * 1000:.0f} ms)")  # fmt: skip
        step_tic[0] = now
        on_step(t)

    connected = False
    guard: StaleReportGuard | None = None
    try:
        run.warm_up_seconds = warm_up(workcell, planner,
                                      None if worker is None else worker.forecaster)  # fmt: skip
        if run.warm_up_seconds > 1.0:
            say(f"compiled the planner's kernels in {run.warm_up_seconds:.1f} s (once; cached)")
        proxy.connect()
        connected = True
        if recorder is not None:
            recorder.event(clock.now(), "start", f"planner {planner}, camera {frames.name}")
        if capture is not None:
            capture.start()
            perception.start()
        if worker is not None and config.realtime:
            worker.start()
        start_holder[0] = clock.now()
        guard = StaleReportGuard(make_supervisor(workcell, separation=separation,
                                                 check_period=separation.supervisor_period),
                                 config.stale_after, on_stall)  # fmt: skip
        run.log = run_loop(
            workcell, proxy, hands, clock, recording_planner, period=1.0 / frames.fps,
            planning_period=config.planning_period,
            supervisor=guard,
            max_seconds=config.seconds, on_step=timed_step,
            replan_now=None if worker is None else worker.take_new, keep_going=keep_going,
        )  # fmt: skip
        if ended.is_set() and not run.log.finished:
            _camera_ended(run, frames, proxy, recorder, clock, say)
    except KeyboardInterrupt:
        run.interrupted = True  # run_loop has stopped the arm already
        say("interrupted: the arm was stopped")
    except BaseException as error:
        run.error = f"{type(error).__name__}: {error}"
        if recorder is not None:
            recorder.event(clock.now(), "error", run.error)
        raise
    finally:
        stop.set()
        if worker is not None:
            worker.stop()
        if capture is not None:
            capture.stop()
            run.frames_skipped = capture.frames_skipped
        if perception is not None and perception.is_alive():
            perception.join(2.0)
        try:
            if connected:
                robot.disconnect()  # a real UR: stopJ, waits for rest, then the script stops
        except Exception:
            if not run.error:
                raise
            # an error is on its way up already (a lost controller fails to stop too): it says why
        finally:
            run.forecasts = 0 if worker is None else worker.count
            run.plans = recording_planner.count
            if guard is not None:
                run.stalls, run.stalled_seconds = guard.stalls, guard.stalled_seconds
            _check_latency(run, workcell, config, recorder, clock, say)
            if recorder is not None:
                ending = "camera ended" if run.camera_ended else "finished"
                recorder.event(clock.now(), "end",
                               "interrupted" if run.interrupted else (run.error or ending))  # fmt: skip
                recorder.close()
            frames.close()
    return run
