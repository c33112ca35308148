"""A seeded scenario suite: every planner meets the same hand episodes, under the same supervisor.

:func:`run_suite` generates episode ``seed`` for ``seed`` in ``range(first_seed, first_seed +
episodes)`` (:func:`forehand.hrc.sim.people.generate_episode`), runs each planner on it
(:func:`forehand.hrc.runtime.run.run_episode`) and measures it (:mod:`forehand.hrc.runtime.metrics`).
The forecast-driven planners (proactive, paper) get their forecasts from a *forecast source*:

* ``"perfect"``: the true hands at the FHP key times (:func:`perfect_forecast_fn`), which
  measures the planning side alone;
* a :class:`~forehand.forecasting.predictor.Forecaster`: the learned forecaster on frames
  rendered from the overhead camera in simulation time (:mod:`forehand.hrc.scenario.forecast_sources`).

With perfect forecasts the proactive planner's occupancy has no uncertainty growth (the future
is known, as for the oracle); with a learned forecaster the growth matches the default
forecaster's error (:data:`~forehand.hrc.runtime.specs.LEARNED_OCCUPANCY`: its test M.Disp of about 12 px at 160 x 120 is
about 0.1 m on the table).
"""

from __future__ import annotations

import math
import statistics
import time
from collections.abc import Callable, Iterable
from concurrent.futures import Executor, ProcessPoolExecutor
from dataclasses import dataclass, field

import numpy as np

from forehand.forecasting.forecast import HandForecast
from forehand.hrc.cell.camera import Camera
from forehand.hrc.cell.workcell import Workcell
from forehand.hrc.perception.hands import HandSourceConfig
from forehand.hrc.planning.occupancy import OccupancyConfig
from forehand.hrc.planning.planners import make_planner
from forehand.hrc.runtime.metrics import EpisodeMetrics, interferences, person_wait_seconds
from forehand.hrc.runtime.run import EpisodeLog, oracle_truth, run_episode, true_future
from forehand.hrc.runtime.specs import LEARNED_OCCUPANCY
from forehand.hrc.runtime.timing import TimeLedger
from forehand.hrc.safety.supervisor import SafetyConfig
from forehand.hrc.scenario.episode_frames import EpisodeFrames
from forehand.hrc.scenario.forecast_sources import learned_forecast_fn
from forehand.hrc.sim.people import HandEpisode, PeopleConfig, generate_episode

PLANNER_NAMES = ("static", "reactive", "paper", "proactive", "oracle")
PERFECT_OCCUPANCY = OccupancyConfig(uncertainty_growth=0.0)
FORECAST_PLANNERS = ("proactive", "paper")


def perfect_forecast_fn(episode: HandEpisode, camera: Camera) -> Callable[[float], HandForecast]:
    """``forecast_fn`` giving the true future at the key times (existence = hand present)."""

    def forecast(now: float) -> HandForecast:
        frame = min(int(round(now * episode.fps)), episode.num_frames - 1)
        points, times = true_future(episode, frame)  # (5, 2, 3), (5,)
        present = np.isfinite(points[..., 0])  # (5, 2)
        times = np.where(np.isfinite(times), times, times[3] + 1.0)
        if times[4] < times[3]:  # a contact before p: the FHP layout has c last, keep p there
            times[4], points[4] = times[3], points[3]
        pixels = camera.project(np.nan_to_num(points))  # (5, 2, 2)
        return HandForecast(
            t0=now,
            key_offsets=times - now,
            positions_px=np.where(present[..., None], pixels, 0.0).transpose(1, 0, 2),
            existence=present.T.astype(float),
            contact_probability=float(present[4].any()),
            frame_size=camera.size,
            positions_m=np.nan_to_num(points[..., :2]).transpose(1, 0, 2),
        )

    return forecast


class RecordingForecast:
    """Wraps a ``forecast_fn``; remembers every (time, forecast) it handed out, for the report,
    and what each cost (wall seconds; a :class:`CachedForecast` reports the cost of computing
    the answer even when it comes from the cache, so loop-step timings stay honest). The
    time it really takes counts as ``forecast`` in ``ledger`` (its frames' rendering apart)."""

    def __init__(
        self,
        forecast_fn: Callable[[float], HandForecast | None],
        ledger: TimeLedger | None = None,
    ) -> None:
        self.forecast_fn = forecast_fn
        self.ledger = ledger if ledger is not None else TimeLedger()
        self.history: list[tuple[float, HandForecast | None]] = []
        self.seconds: list[float] = []

    def __call__(self, now: float) -> HandForecast | None:
        tic = time.perf_counter()
        with self.ledger.part("forecast"):
            forecast = self.forecast_fn(now)
        cost = getattr(self.forecast_fn, "cost", None)
        self.seconds.append(cost(now) if cost is not None else time.perf_counter() - tic)
        self.history.append((now, forecast))
        return forecast


class CachedForecast:
    """One forecast per distinct instant, shared by the planners (same frames, same answer).
    Its cost is the forecast's ``last_seconds`` where it has one (a learned forecast without
    rendering its frames, which a camera delivers), else the wall time of the call."""

    def __init__(self, forecast_fn: Callable[[float], HandForecast | None]) -> None:
        self.forecast_fn = forecast_fn
        self._cache: dict[float, tuple[HandForecast | None, float]] = {}

    def __call__(self, now: float) -> HandForecast | None:
        key = round(float(now), 6)
        if key not in self._cache:
            tic = time.perf_counter()
            forecast = self.forecast_fn(now)
            cost = getattr(self.forecast_fn, "last_seconds", None)
            self._cache[key] = (forecast, time.perf_counter() - tic if cost is None else cost)
        return self._cache[key][0]

    def cost(self, now: float) -> float:
        """Wall seconds the forecast for ``now`` took to compute."""
        return self._cache[round(float(now), 6)][1]


def episode_metrics(log: EpisodeLog, episode: HandEpisode, workcell: Workcell) -> EpisodeMetrics:
    """The per-episode metrics of one run."""
    solve = [1e3 * s for s in log.solve_seconds]
    return EpisodeMetrics(
        makespan=log.makespan,
        paused_seconds=log.paused_seconds,
        safety_stops=log.safety_stops,
        min_hand_robot_distance=log.true_min_distance,
        separation_violations=log.separation_violations,
        fast_hand_violations=log.fast_hand_violations,
        interferences=interferences(log.visits, episode),
        person_wait_seconds=person_wait_seconds(log.visits, episode, workcell),
        replans=len(log.solve_seconds),
        median_replan_ms=statistics.median(solve) if solve else math.nan,
    )


@dataclass
class SuiteRun:
    """Everything a suite produced: metrics per planner (episode order), the episodes, and the
    full logs and forecasts of the episodes listed in ``keep``."""

    planners: tuple[str, ...]
    seeds: tuple[int, ...]
    metrics: dict[str, list[EpisodeMetrics]]
    episodes: dict[int, HandEpisode] = field(default_factory=dict)
    logs: dict[tuple[str, int], EpisodeLog] = field(default_factory=dict)
    forecasts: dict[tuple[str, int], list[tuple[float, HandForecast | None]]] = field(
        default_factory=dict
    )
    forecast_source: str = "perfect"
    loop_step_ms: list[float] = field(default_factory=list)  # proactive: forecast + replan
    # Seconds per part in worker processes (empty when run here); with an executor of the
    # caller's, the caller shares them out on its ledger (the workers ran its other jobs too).
    worker_seconds: dict[str, float] = field(default_factory=dict)


def run_suite(
    workcell: Workcell,
    *,
    episodes: int = 20,
    seconds: float = 40.0,
    first_seed: int = 0,
    planners: Iterable[str] = PLANNER_NAMES,
    forecaster=None,
    people: PeopleConfig | None = None,
    safety: SafetyConfig | None = None,
    hand_source: HandSourceConfig | None = None,
    keep: Iterable[int] = (),
    progress: Callable[[str], None] | None = None,
    ledger: TimeLedger | None = None,
    workers: int = 1,
    executor: Executor | None = None,
) -> SuiteRun:
    """Run every planner on the same seeded episodes; ``forecaster`` None = perfect forecasts.

    With a forecaster, ``workcell``'s camera must be the forecaster's (its image size); every
    episode's frames are rendered once, only those the forecaster samples, and shared by the
    forecast-driven planners. ``keep``: seeds whose logs and forecasts are kept (the demo's
    plots); ``progress`` is called after each run. ``ledger``: where the time went
    (``render``, ``forecast``, and ``plan``: making the planners and the rest of the runs).
    ``hand_source``: the simulated tracker every planner and the supervisor see the hands
    through (default :class:`HandSourceConfig`: noise, latency, dropouts, occlusion).
    ``workers`` > 1 runs the episodes in that many spawned processes (one episode, all its
    planners, per job; the results are the same as in one process, in seed order; the ledger
    then shares the suite's wall time out in proportion to the workers' seconds per part).
    ``executor``: a spawned process pool of the caller's to run the episodes in instead (the
    demo runs its other jobs beside them); the workers' seconds are then left in
    ``SuiteRun.worker_seconds`` for the caller's ledger.
    """
    planners = tuple(planners)
    unknown = [p for p in planners if p not in PLANNER_NAMES]
    if unknown:
        raise ValueError(f"unknown planners {unknown}; known: {', '.join(PLANNER_NAMES)}")
    if not episodes >= 1 or not seconds > 0:
        raise ValueError(f"episodes must be >= 1 and seconds > 0, got {episodes}, {seconds}")
    if not isinstance(workers, int) or workers < 1:
        raise ValueError(f"workers must be a positive integer, got {workers!r}")
    keep = set(keep)
    ledger = ledger if ledger is not None else TimeLedger()
    seeds = tuple(range(first_seed, first_seed + episodes))
    run = SuiteRun(planners, seeds, {name: [] for name in planners})
    run.forecast_source = "perfect" if forecaster is None else "learned"
    jobs = [
        _SeedJob(
            workcell,
            seed,
            seconds,
            planners,
            forecaster,
            people,
            safety,
            hand_source,
            seed in keep,
            workers > 1 or executor is not None,
        )  # fmt: skip
        for seed in seeds
    ]
    started = time.perf_counter()
    worker_seconds: dict[str, float] = {}
    for result in _map(_run_seed, jobs, min(workers, len(jobs)), ledger, executor):
        for name in planners:
            run.metrics[name].append(result.metrics[name])
            if progress is not None:
                progress(f"{name} seed {result.seed}")
        run.loop_step_ms.extend(result.loop_step_ms)
        run.logs.update(result.logs)
        run.forecasts.update(result.forecasts)
        if result.episode is not None:
            run.episodes[result.seed] = result.episode
        for part, value in result.seconds.items():
            worker_seconds[part] = worker_seconds.get(part, 0.0) + value
    run.worker_seconds = worker_seconds
    if executor is None and workers > 1 and worker_seconds:
        share = (time.perf_counter() - started) / max(sum(worker_seconds.values()), 1e-9)
        for part, value in worker_seconds.items():
            ledger.add(part, value * min(share, 1.0))
    return run


@dataclass(frozen=True)
class _SeedJob:
    workcell: Workcell
    seed: int
    seconds: float
    planners: tuple[str, ...]
    forecaster: object
    people: PeopleConfig | None
    safety: SafetyConfig | None
    hand_source: HandSourceConfig | None
    keep: bool
    in_worker: bool


@dataclass
class _SeedResult:
    seed: int
    metrics: dict[str, EpisodeMetrics]
    loop_step_ms: list[float]
    logs: dict
    forecasts: dict
    episode: HandEpisode | None
    seconds: dict[str, float]  # the worker's ledger (empty when run in the caller's process)


def _map(fn, jobs, workers: int, ledger: TimeLedger, executor: Executor | None = None):
    """Results of ``fn(job, ledger)`` in job order: here (with the caller's ledger), or in
    ``workers`` spawned processes (each with its own, :func:`spawn_pool`), or on ``executor``."""
    if executor is not None:
        yield from executor.map(fn, jobs, [None] * len(jobs))
        return
    if workers == 1:
        for job in jobs:
            yield fn(job, ledger)
        return
    with spawn_pool(workers) as pool:
        yield from pool.map(fn, jobs, [None] * len(jobs))


def spawn_pool(workers: int) -> ProcessPoolExecutor:
    """A pool of ``workers`` spawned processes (not forked: a forked child would inherit any
    GL context the parent holds)."""
    import multiprocessing

    return ProcessPoolExecutor(workers, mp_context=multiprocessing.get_context("spawn"))


def _run_seed(job: _SeedJob, ledger: TimeLedger | None) -> _SeedResult:
    """One episode, every planner on it."""
    own = ledger is None
    if own:
        ledger = TimeLedger()
        if job.forecaster is not None:  # two workers share the 2 cores: one torch thread each
            import torch

            torch.set_num_threads(1)
    workcell, forecaster = job.workcell, job.forecaster
    camera = workcell.make_camera()
    episode = generate_episode(workcell, job.people, duration_s=job.seconds, rng=job.seed)
    result = _SeedResult(job.seed, {}, [], {}, {}, episode if job.keep else None, {})
    learned = None
    if forecaster is not None and any(p in FORECAST_PLANNERS for p in job.planners):
        frames = EpisodeFrames(workcell, episode, ledger=ledger)  # rendered when sampled
        learned = CachedForecast(learned_forecast_fn(workcell, frames, forecaster))
    for name in job.planners:
        kwargs = {} if name in ("static", "paper") else {"safety": job.safety}
        if name == "proactive":
            kwargs["config"] = PERFECT_OCCUPANCY if forecaster is None else LEARNED_OCCUPANCY
        if name == "oracle":
            kwargs["truth"] = oracle_truth(episode)
        # "plan": making the planner and the episode run, less its forecasts and frames.
        started = ledger.start("plan")
        planner = make_planner(name, workcell, **kwargs)
        forecast_fn = None
        if name in FORECAST_PLANNERS:
            source = learned if learned is not None else perfect_forecast_fn(episode, camera)
            forecast_fn = RecordingForecast(source, ledger)
        log = run_episode(
            workcell,
            episode,
            planner,
            forecast_fn=forecast_fn,
            supervisor_config=job.safety,
            hand_source=job.hand_source,
        )
        ledger.stop(started)
        result.metrics[name] = episode_metrics(log, episode, workcell)
        if name == "proactive":  # one loop step: the forecast, then occupancy + replan
            costs = forecast_fn.seconds
            result.loop_step_ms.extend(
                1e3 * (f + s) for f, s in zip(costs, log.solve_seconds, strict=True)
            )
        if job.keep:
            result.logs[(name, job.seed)] = log
            if forecast_fn is not None:
                result.forecasts[(name, job.seed)] = forecast_fn.history
    if learned is not None:
        frames.close()
    if own:
        result.seconds = ledger.totals()
    return result
