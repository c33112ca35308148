"""Forecasts of the person's hands for a shift, as dense tracks the proactive planner plans on.

Each forecast is a callable ``forecast(now) -> (points (K, 2, 3), times (K,))``: both palm
centres (metres; NaN rows for a hand not expected in view) every ``STEP`` s over the next
``HORIZON`` s, in loop seconds. What each may know:

- ``perfect``: the person's intended future with the robot absent and the job board frozen
  (:meth:`Worker.future`: what they would do if the arm stayed out of their way and no
  inspection finished in the next ``HORIZON`` s), a reference for the planning side alone. It
  is not simulated with the candidate plan, so it is not a bound: the person the robot meets
  reacts to the arm and gets workpieces back as the robot inspects them, which this future
  does not show (a plan that frees a gate early makes the person move where this says they
  wait);
- ``knowable``: what could be known now from observation and the work instruction
  (:meth:`Worker.observable_committed`): a reach in flight goes on from where the hand is, at
  its speed now, to the step's nominal place, and stays there for the step's median time
  (scaled by the person's speed estimated from the steps they finished, as ``routine`` does); a
  manipulation under way lasts the rest of that time; then each hand stays where that leaves
  it. Not the drawn manipulation time or the reach's true end point;
- ``routine``: a next-step model of the routine, from what a cell knows: the work instruction
  (the routine's steps and medians), which steps of the current unit have started and ended and
  where the unit is, the job board, the person's handedness, and estimates from the shift so far
  (their speed from the steps they finished, their order through the workpieces from the units
  they did); it plays the routine forward as written (:meth:`Worker.expected_future`), the
  reaches in flight as ``knowable`` extrapolates them and no open unit's drawn reach noise;
- ``constant-velocity``: each hand seen goes on at its tracked velocity (over the last 0.2 s)
  for up to ``CV_SECONDS`` s, then stays; a hand unseen for over 0.5 s is not expected.

None of them sees a random draw of the future: ``perfect`` is the only one that reads the
simulated person's plan (their intended future, robot absent, board frozen), and it is labelled
as the reference it is.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np

from forehand.hrc.cell.workcell import Workcell
from forehand.hrc.sim.worker import JobBoard, Person, Worker, sequences
from forehand.hrc.tracks.work_state import estimated_order

FORECASTS = ("routine", "knowable", "perfect", "constant-velocity")
HORIZON = 8.0  # s
STEP = 3  # frames between samples (0.1 s at 30 fps)
CV_SECONDS = 1.0
Forecast = Callable[[float], tuple[np.ndarray, np.ndarray]]


def make_forecast(
    name: str, workcell: Workcell, worker: Worker, board: JobBoard, hands, warmup: float
) -> Forecast:
    """The forecast ``name`` (``FORECASTS``) for a shift; ``hands`` is the loop's hand source
    with its recent ``reports``; ``warmup``: loop time 0 is shift time ``warmup``."""
    # Every forecast is an object holding what it reads (no closure), so that a deep copy of a
    # shift copies the forecast with the person it reads (the clairvoyant reference forks).
    if name == "perfect":
        return PerfectForecast(worker, warmup)
    if name == "knowable":
        return KnowableForecast(RoutineForecast(workcell, worker, warmup))
    if name == "routine":
        return RoutineForecast(workcell, worker, warmup)
    if name == "constant-velocity":
        return ConstantVelocity(workcell, hands)
    raise ValueError(f"unknown forecast {name!r}; known: {', '.join(FORECASTS)}")


class PerfectForecast:
    """The person's intended future, robot absent, board frozen (module docstring)."""

    def __init__(self, worker: Worker, warmup: float) -> None:
        self.worker, self.warmup = worker, warmup

    def __call__(self, now: float):
        points, frames = self.worker.future(HORIZON)
        return points[STEP - 1 :: STEP], frames[STEP - 1 :: STEP] / self.worker.fps - self.warmup


class KnowableForecast:
    """What could be known now: the reach in flight and the step under way (module
    docstring); ``model``'s speed estimate is observable."""

    def __init__(self, model: RoutineForecast) -> None:
        self.model = model

    def __call__(self, now: float):
        worker = self.model.worker
        k = int(round(HORIZON * worker.fps))
        points = np.empty((k, 2, 3))
        for h, queue in enumerate(worker.observable_committed(self.model.manipulation_model())):
            last = worker.hands[h].position if len(queue) == 0 else queue[-1]
            m = min(len(queue), k)
            points[:m, h] = queue[:m]
            points[m:, h] = last
        frames = worker.frame + np.arange(k)
        times = frames[STEP - 1 :: STEP] / worker.fps - self.model.warmup
        return points[STEP - 1 :: STEP], times


class RoutineForecast:
    """The next-step model of the routine (module docstring)."""

    def __init__(self, workcell: Workcell, worker: Worker, warmup: float) -> None:
        self.workcell, self.worker, self.warmup = workcell, worker, warmup
        self.orders = sequences(workcell)
        config = worker.config
        self.fitts = (sum(config.fitts_a) / 2, sum(config.fitts_b) / 2)  # the population's

    def speed(self) -> float:
        """The person's manipulation-time factor, from the steps they finished (1 before)."""
        routine = self.worker.person.routine
        ratios = [
            (r.end - r.arrive + 1) / self.worker.fps / routine.steps[r.step].seconds
            for r in self.worker.steps[-24:]
            if r.step >= 0 and r.end >= r.arrive
        ]
        if not ratios:
            return 1.0
        return float(np.clip(math.exp(float(np.mean(np.log(ratios)))), 0.5, 2.0))

    def sequence(self) -> tuple[int, ...]:
        """The person's order through the workpieces that explains the most of the transitions
        between the units they did (ties, and no units yet: the first by name, ``nearest``)."""
        started = [(u, w) for u, w, _, _ in self.worker.units_log]
        started += [(u.index, u.workpiece) for u in self.worker.units]
        return estimated_order(self.orders, [w for _, w in sorted(started)])

    def manipulation_model(self) -> Callable[[int, int], float]:
        """(hand, step) -> the model's manipulation seconds: the routine's median times the
        speed estimated from the steps finished (an extra touch: the configured touch)."""
        speed = self.speed()
        steps = self.worker.person.routine.steps
        touch = self.worker.config.touch_seconds

        def manipulation(hand: int, step: int) -> float:
            return speed * steps[step].seconds if step < len(steps) else touch

        return manipulation

    def __call__(self, now: float):
        worker = self.worker
        speed = self.speed()
        true = worker.person
        estimate = Person(true.right_handed, self.fitts[0], self.fitts[1], speed, true.routine,
                          self.sequence())  # fmt: skip
        points, frames = worker.expected_future(HORIZON, estimate, self.manipulation_model())
        times = frames[STEP - 1 :: STEP] / worker.fps - self.warmup
        return points[STEP - 1 :: STEP], times


class ConstantVelocity:
    """Each hand seen goes on at its tracked velocity (module docstring)."""

    def __init__(self, workcell: Workcell, hands, window: float = 0.2) -> None:
        self.table, self.hands, self.window = workcell.table, hands, window

    def __call__(self, now: float):
        reports = self.hands.reports
        k = int(round(HORIZON * 30 / STEP))
        taus = STEP / 30 * np.arange(1, k + 1)
        points = np.full((k, 2, 3), np.nan)
        for h in range(2):
            seen = [r for r in reports if r.visible[h] and now - r.time <= 0.5 + 1e-9]
            if not seen:
                continue
            last = seen[-1]
            earlier = [r for r in seen if last.time - r.time >= self.window - 1e-9]
            velocity = np.zeros(3)
            if earlier:
                first = earlier[-1]
                velocity = (last.positions_m[h] - first.positions_m[h]) / (last.time - first.time)
            velocity[2] = 0.0
            ahead = np.minimum(taus + (now - last.time), CV_SECONDS)[:, None]
            track = last.positions_m[h] + ahead * velocity
            half = np.array([self.table.length / 2, self.table.width / 2])
            track[:, :2] = np.clip(track[:, :2], -half, half)
            points[:, h] = track
        return points, now + taus
