"""Forecasts in their own worker: the track forecaster on the reports seen so far, >= 1 Hz.

Perception hands every report to :meth:`ForecastWorker.observe` (with the robot's tool
position), which keeps the forecaster's 10 Hz history. Every ``period`` seconds the worker
forecasts from that history and the work as the cell knows it
(:class:`~forehand.hrc.tracks.estimated_work.WorkEstimator`, fed the reports, the plans and the
robot's states: the rule the track data of a recording is made with), keeps the newest forecast, and raises a
flag the loop takes to replan at once (:meth:`take_new`). In real time it runs in a thread, so
a slow forecast never holds up the supervisor; in a replay as fast as possible
(:meth:`step`) it forecasts in the loop's own thread at the same instants, so a run is
reproducible.

A forecast that raises ends the worker, in either mode, and never the run: the error is kept
(:attr:`ForecastWorker.error`, ``on_error(now, error)`` once) and no forecast comes after it; the
planner above it falls back to planning without forecasts
(:class:`~forehand.hrc.live.fallback.FallbackPlanner`).
"""

from __future__ import annotations

import threading
import time as _time
from collections.abc import Callable

import numpy as np

from forehand.hrc.cell.workcell import Workcell
from forehand.hrc.perception.hands import HandReport
from forehand.hrc.tracks.estimated_work import WorkEstimator
from forehand.hrc.tracks.features import ObservationBuilder

__all__ = ["ForecastWorker"]


class ForecastWorker:
    """The newest :class:`~forehand.hrc.tracks.forecaster.PlannerForecast`, made every
    ``period`` s from the reports observed (module docstring)."""

    def __init__(self, forecaster, workcell: Workcell, clock: Callable[[], float],
                 period: float = 1.0, metadata: dict[str, str] | None = None,
                 on_forecast: Callable[[float, object], None] | None = None,
                 latency=None,
                 on_error: Callable[[float, BaseException], None] | None = None) -> None:  # fmt: skip
        if not 0 < period <= 1.0:
            raise ValueError(f"forecast period must be in (0, 1] s (at least 1 Hz), got {period}")
        self.forecaster, self.workcell, self.clock = forecaster, workcell, clock
        self.period = float(period)
        self.on_forecast, self.latency, self.on_error = on_forecast, latency, on_error
        self.builder = ObservationBuilder(workcell, forecaster.history_seconds)
        self.work = WorkEstimator(workcell, metadata)
        self._lock = threading.Lock()
        self._latest = None
        self._new = False
        self._report: HandReport | None = None  # the newest
        self._next = -np.inf
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self.error: BaseException | None = None
        self.count = 0

    def observe(self, report: HandReport, tool: np.ndarray) -> None:
        with self._lock:
            self.builder.observe(report, tool)
            self.work.observe_report(report)
            self._report = report

    def observe_plan(self, state) -> None:
        """A planning state the loop made (its remaining inspections)."""
        with self._lock:
            self.work.observe_plan(state)

    def observe_robot(self, obs) -> None:
        """A robot observation (its finished inspections)."""
        with self._lock:
            self.work.observe_robot(obs)

    def forecast_now(self, now: float):
        from forehand.hrc.tracks.forecaster import PlannerForecast

        with self._lock:
            newest = self._report
            report = newest if newest is not None else HandReport.unseen(now)
            observation = self.builder.observation(now, self.work.at(report, now))
        tic = _time.perf_counter()
        made = PlannerForecast.of(self.forecaster.predict(observation))
        if self.latency is not None:
            self.latency.add("forecast", _time.perf_counter() - tic)
            if newest is not None:
                self.latency.add("forecast_age", self.clock() - newest.time)
        with self._lock:
            self._latest, self._new = made, True
            self.count += 1
        if self.on_forecast is not None:
            self.on_forecast(now, made)
        return made

    def step(self, now: float) -> None:
        """Forecast in the caller's thread when one is due (replays as fast as possible)."""
        if self.error is None and now + 1e-9 >= self._next:
            self._next = now + self.period
            try:
                self.forecast_now(now)
            except Exception as error:  # (a KeyboardInterrupt still ends the run)
                self._failed(now, error)

    def _failed(self, now: float, error: BaseException) -> None:
        self.error = error
        if self.on_error is not None:
            self.on_error(now, error)

    def latest(self, now: float | None = None):
        """The newest forecast (the planner's ``predict``); None before the first."""
        with self._lock:
            return self._latest

    def take_new(self) -> bool:
        """Whether a forecast came since the last call (the loop replans on it)."""
        with self._lock:
            new, self._new = self._new, False
            return new

    # -- threaded ------------------------------------------------------------------------------

    def start(self) -> ForecastWorker:
        self._thread = threading.Thread(target=self._run, name="forehand-forecast", daemon=True)
        self._thread.start()
        return self

    def _run(self) -> None:
        begun = self.clock()
        try:
            while not self._stop.is_set():
                begun = self.clock()
                self.forecast_now(begun)
                self._stop.wait(max(0.0, begun + self.period - self.clock()))
        except BaseException as error:  # the planner falls back (module docstring)
            self._failed(begun, error)

    def stop(self, timeout: float = 5.0) -> None:
        self._stop.set()
        if self._thread is not None and self._thread.is_alive():
            self._thread.join(timeout)
