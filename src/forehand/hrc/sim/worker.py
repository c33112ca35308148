"""A person with a routine, simulated frame by frame, who reacts to the robot.

A shift is a stream of units (:mod:`forehand.hrc.sim.routine`): the person takes a workpiece,
does the unit's steps on it (and at the bins and the tray) with both hands, and *releases* it for
the robot's inspection when the last step at it ends (:class:`JobBoard`). They do not go back to
a workpiece that waits for inspection: the robot's order changes the person's future. Who is at
the table (:class:`Person`, drawn per seed by :func:`draw_person`) differs in speed (Fitts's law
parameters and a manipulation-time factor), handedness and routine variant (the unit's steps and
the order in which the person goes through the workpieces).

What the person does, step by step (30 fps, the palm centres are the tracked points):

- **making room**: an idle hand whose resting place the arm has come close to backs off the
  table until the arm has gone (a person waiting for the robot does not block it);
- **the end**: when the shift's units are done the person leaves the table (out of view);
- **units**: the next workpiece is the next in the person's order (``Person.order``):
  ``adjacent``, the neighbour of the last one in a row-by-row, snake or nearest-first sequence;
  ``spread``, the farthest one left in the round, so consecutive units are far apart; or
  ``assigned``, the one the cell's job board hands out (:meth:`JobBoard.assign`: the free
  workpiece released longest ago, first in the board's order). If the next one still waits for
  the robot the person waits up to ``patience`` s, then takes the next free one in the sequence
  (none free: they wait);
- **steps**: each hand does its role's steps in the routine's order as their predecessors end:
  a minimum-jerk reach (Fitts's law time, a lift over the table) to the place, a manipulation for
  a lognormal time with a small jitter; with nothing to do it lingers briefly, then rests;
- **deviations** (``deviation``, per decision): another free workpiece than the routine's next,
  another ready step than the routine's, and an extra touch of some other workpiece in a unit;
- **the arm**: before a reach the person looks at the arm; where its surface is within
  ``arm_clearance`` of the place they hold off (with probability ``compliance`` per step) and
  resume when it has gone, or after ``arm_patience`` s (people do not wait for ever, and a
  supervisor holding the arm for a hand nearby would otherwise wait for them); a person who
  does not comply reaches at once and the supervisor must stop the arm.

All randomness of a unit comes from that unit's own stream (seed, unit index), drawn when the
unit starts, so the person does the same as long as the robot lets them: paired runs of two
planners see the same person, routine and units, and differ only where the robot made a
difference. :meth:`Worker.future` runs a copy on with the arm out of the way (the person's
intended future, what a perfect forecast shows); :meth:`Worker.committed` is the part of it
the person has already begun: the reach in flight and the current step.

Nothing here reads a signal computed from the future; the pick-to-light cue stays off.
"""

from __future__ import annotations

import copy
import math
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from forehand.hrc.cell.layouts import bin_positions
from forehand.hrc.cell.workcell import Workcell
from forehand.hrc.sim.people import (
    LEFT,
    PALM_HEIGHT,
    RIGHT,
    Contact,
    HandEpisode,
    PeopleConfig,
    _Regions,
    _smooth_noise,
    minimum_jerk,
    shoulders,
)
from forehand.hrc.sim.routine import DEFAULT_ROUTINES, PIECE, Routine, RoutineBook

Capsules = tuple[np.ndarray, np.ndarray, np.ndarray]  # starts (S, 3), ends (S, 3), radii (S,)
WORKING, WAITING, IDLE = 0, 1, 2  # the person's state per frame (see Worker.state)
BIN_WIDTH = 0.12  # m, the target width of a reach into a bin (Fitts's law)
ORDERS = ("adjacent", "spread", "assigned")  # how a person goes through the workpieces
ADJACENT = ("nearest", "rows", "rows_reversed", "snake")  # the sequences of "adjacent" people
SPREAD = ("spread", "spread_reversed")  # of "spread" people


@dataclass(frozen=True)
class PersonConfig:
    """The population people are drawn from, and how they behave (seconds, metres)."""

    deviation: float = 0.1  # probability per decision of leaving the routine
    compliance: float = 0.9  # probability of holding off a place the arm is near
    arm_clearance: float = 0.15  # the arm's surface this close to a place keeps the person off
    patience: float = 2.0  # s waiting for the routine's next workpiece before taking another
    arm_patience: float = 4.0  # s holding off the arm before reaching anyway
    max_open: int = 2  # units under way at once (a unit waiting for an inspection lets the
    # person start the next)
    right_handed: float = 0.85  # share of right-handed people
    fitts_a: tuple[float, float] = (0.2, 0.35)  # s, drawn per person
    fitts_b: tuple[float, float] = (0.12, 0.24)  # s per bit, drawn per person
    speed: tuple[float, float] = (0.8, 1.25)  # factor on manipulation times, drawn per person
    fitts_noise: float = 0.05  # s, per reach
    reach_seconds: tuple[float, float] = (0.35, 1.5)
    lift: float = 0.06
    jitter: float = 0.004
    linger: float = 0.5  # s a hand stays where it worked before returning to rest
    # Hands rest this far in from the person's table edge (in front of the shoulders; negative:
    # over the edge, on the rim or at the hips), out of the workpieces' zone and far from the
    # arm. At the edge itself (0) a resting hand's palm sphere is within the functional rule's
    # 0.10 m of pieces 0.15 m in from the edge: the robot could never inspect them while the
    # person waits for it, in every safety mode.
    rest_inset: float = -0.05
    # An idle hand with the arm's surface this close to its rest backs off (``make_room``): a
    # person waiting for the robot does not block it. 0.5 m keeps a resting hand outside the
    # protective separation of ISO/TS 15066 at 2.0 m/s for the arm's slow approach (about
    # 0.3 m at the slowest slider setting); at 0.35 m (the strict cell's value) a waiting
    # person and an SSM-held arm waited for each other until the shift ran out.
    rest_clearance: float = 0.5
    # m it backs off by (off the table, towards the person: a half step back). 0.4 m puts it
    # beyond the protective separation of an SSM cell (about 0.36 m for an arm starting its
    # slowest move); at 0.2 m the hand parked on that boundary and the arm and the waiting
    # person held each other for most of a shift (ten of 30 held-out ssm shifts unfinished).
    make_room: float = 0.4
    touch_seconds: float = 0.6  # median of a deviation's extra touch
    # How people go through the workpieces (Person.order), drawn per person with these weights:
    # the adjacent orders put the person next to where the robot just was; spread and assigned
    # orders (a job board, a line's MES) do not.
    orders: tuple[str, ...] = ("adjacent", "spread", "assigned")
    order_weights: tuple[float, ...] = (1.0, 1.0, 1.0)

    def __post_init__(self) -> None:
        for name in ("deviation", "compliance", "right_handed"):
            value = getattr(self, name)
            if not 0.0 <= value <= 1.0:
                raise ValueError(f"person.{name} must be in [0, 1], got {value}")
        for name in ("fitts_a", "fitts_b", "speed", "reach_seconds"):
            value = tuple(float(v) for v in getattr(self, name))
            if len(value) != 2 or not 0.0 <= value[0] <= value[1] or not math.isfinite(value[1]):
                raise ValueError(f"person.{name} must be a range (low, high), got {value}")
            object.__setattr__(self, name, value)
        if self.reach_seconds[0] <= 0 or self.speed[0] <= 0:
            raise ValueError("person.reach_seconds and person.speed must be positive")
        if (
            isinstance(self.max_open, bool)
            or not isinstance(self.max_open, int)
            or self.max_open < 1
        ):
            raise ValueError(f"person.max_open must be a positive integer, got {self.max_open!r}")
        for name in ("arm_clearance", "patience", "fitts_noise", "lift", "jitter", "linger",
                     "touch_seconds", "arm_patience", "rest_clearance", "make_room"):  # fmt: skip
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0):
                raise ValueError(f"person.{name} must be finite and >= 0, got {value}")
        if not math.isfinite(self.rest_inset):
            raise ValueError(f"person.rest_inset must be finite, got {self.rest_inset}")
        orders = tuple(str(o) for o in self.orders)
        weights = tuple(float(w) for w in self.order_weights)
        if not orders or any(o not in ORDERS for o in orders) or len(set(orders)) < len(orders):
            raise ValueError(f"person.orders must be distinct names from {ORDERS}, got {orders}")
        if len(weights) != len(orders) or not all(math.isfinite(w) and w >= 0 for w in weights):
            raise ValueError(
                f"person.order_weights must be {len(orders)} non-negative numbers, got {weights}"
            )
        if not sum(weights) > 0:
            raise ValueError("person.order_weights must not all be zero")
        object.__setattr__(self, "orders", orders)
        object.__setattr__(self, "order_weights", weights)


@dataclass(frozen=True)
class Person:
    """Who is at the table for a shift."""

    right_handed: bool
    fitts_a: float
    fitts_b: float
    speed: float
    routine: Routine
    sequence: tuple[int, ...]  # the workpieces in the order the person's units go through them
    order: str = "adjacent"  # ORDERS: "assigned" takes the board's next (sequence: its order)

    @property
    def dominant(self) -> int:
        return RIGHT if self.right_handed else LEFT

    def hand(self, role: str) -> int:
        return self.dominant if role == "dominant" else 1 - self.dominant


def shared_pieces(workcell: Workcell) -> tuple[int, ...]:
    """The workpieces the person works at (all but the ``robot_only`` ones), board order."""
    return tuple(i for i, w in enumerate(workcell.workpieces) if not w.robot_only)


def sequences(workcell: Workcell) -> dict[str, tuple[int, ...]]:
    """The ways a person goes through the (shared) workpieces: adjacent ones (by rows left to
    right, right to left, in a snake, nearest-first from the left) and spread ones (from the
    leftmost or the rightmost piece on, always the farthest piece not yet done in the round, so
    consecutive units are far apart)."""
    shared = np.array(shared_pieces(workcell))
    centres = np.array([workcell.workpieces[i].position for i in shared]).reshape(-1, 2)
    rows = np.round(centres[:, 1] / 0.08).astype(int)
    ltr = tuple(int(i) for i in np.lexsort((centres[:, 0], -rows)))
    rtl = tuple(int(i) for i in np.lexsort((-centres[:, 0], -rows)))
    snake: list[int] = []
    for k, row in enumerate(sorted(set(rows.tolist()), reverse=True)):
        members = [i for i in ltr if rows[i] == row]
        snake += members if k % 2 == 0 else members[::-1]

    def greedy(first: int, pick) -> tuple[int, ...]:
        order = [first]
        while len(order) < len(centres):
            left = [i for i in range(len(centres)) if i not in order]
            d = np.linalg.norm(centres[left] - centres[order[-1]], axis=1)
            order.append(left[int(pick(d))])  # argmin / argmax: the first of ties
        return tuple(order)

    local = {
        "rows": ltr, "rows_reversed": rtl, "snake": tuple(snake),
        "nearest": greedy(int(np.argmin(centres[:, 0])), np.argmin),
        "spread": greedy(int(np.argmin(centres[:, 0])), np.argmax),
        "spread_reversed": greedy(int(np.argmax(centres[:, 0])), np.argmax),
    }  # fmt: skip
    return {name: tuple(int(shared[i]) for i in order) for name, order in local.items()}


def draw_person(
    seed: int, workcell: Workcell, config: PersonConfig | None = None,
    routines: RoutineBook | None = None,
) -> Person:  # fmt: skip
    """The person of ``seed``: handedness, speed, routine variant, order and workpiece sequence.

    The order (``config.orders`` by ``config.order_weights``) comes from a stream of its own, so
    the weights change nothing else about the person of a seed."""
    config = config or PersonConfig()
    routines = routines or DEFAULT_ROUTINES
    routines.check_places(tuple(w.name for w in workcell.workpieces))
    rng = np.random.default_rng([seed, 0x9E75])
    orders = sequences(workcell)
    right_handed = bool(rng.random() < config.right_handed)
    fitts_a, fitts_b = float(rng.uniform(*config.fitts_a)), float(rng.uniform(*config.fitts_b))
    speed = float(rng.uniform(*config.speed))
    routine = routines.routines[int(rng.integers(len(routines.routines)))]
    variant = int(rng.integers(len(ADJACENT)))
    weights = np.array(config.order_weights) / sum(config.order_weights)
    order_rng = np.random.default_rng([seed, 0x0DE5])
    order = config.orders[int(order_rng.choice(len(weights), p=weights))]
    if order == "adjacent":
        sequence = orders[ADJACENT[variant]]
    elif order == "spread":
        sequence = orders[SPREAD[variant % len(SPREAD)]]
    else:  # the board hands out the pieces; the sequence is its fixed order
        sequence = shared_pieces(workcell)
    return Person(right_handed, fitts_a, fitts_b, speed, routine, sequence, order)


class JobBoard:
    """Which workpieces wait for the robot's inspection, in the order they were released.

    The person releases a workpiece when its unit's last step at it ends; the robot's finished
    inspection frees it for the person again. ``units``: the shift's workload; ``finished``
    when every unit is done and inspected. In a real cell this is the cell's job list (the
    person's button, the line's MES)."""

    def __init__(self, units: int) -> None:
        if units < 1:
            raise ValueError(f"units must be at least 1, got {units}")
        self.units = int(units)
        self._pending: dict[int, float] = {}
        # The pending workpieces the person waits for now, most urgent first (their "waiting
        # for inspection" button): set by the person from their present state (Worker._step).
        self._waiting: tuple[int, ...] = ()
        self.released: list[tuple[int, float]] = []
        self.inspections: list[tuple[int, float]] = []
        self.units_done = 0

    def release(self, workpiece: int, time: float) -> None:
        if workpiece in self._pending:
            raise ValueError(f"workpiece {workpiece} released twice without an inspection")
        self._pending[workpiece] = time
        self.released.append((workpiece, time))

    def inspected(self, workpiece: int, time: float) -> None:
        if workpiece not in self._pending:
            raise ValueError(f"workpiece {workpiece} inspected but not waiting for inspection")
        del self._pending[workpiece]
        self.inspections.append((workpiece, time))

    def pending(self) -> tuple[int, ...]:
        return tuple(self._pending)

    def is_pending(self, workpiece: int) -> bool:
        return workpiece in self._pending

    def released_at(self, workpiece: int) -> float:
        return self._pending[workpiece]

    def assign(self, order: tuple[int, ...], busy: frozenset[int] | set[int] = frozenset()
               ) -> int | None:  # fmt: skip
        """The workpiece the board hands out next: of those in ``order`` neither pending nor
        ``busy`` (under way), the one released longest ago (never released: first), ties by
        their place in ``order``; None when none is free."""
        last: dict[int, float] = {}
        for piece, time in self.released:
            last[piece] = time
        free = [w for w in order if w not in self._pending and w not in busy]
        if not free:
            return None
        return min(free, key=lambda w: (last.get(w, -math.inf), order.index(w)))

    def wait_for(self, workpieces: tuple[int, ...]) -> None:
        """The person presses "waiting for inspection" for ``workpieces`` (most urgent first;
        empty: clears it)."""
        self._waiting = tuple(int(w) for w in workpieces)

    @property
    def waiting_for(self) -> int | None:
        """The most urgent pending workpiece the person waits for (an inspection just done
        passes the button on to the next one), None if none."""
        return next((w for w in self._waiting if w in self._pending), None)

    @property
    def finished(self) -> bool:
        return self.units_done >= self.units and not self._pending


@dataclass
class StepRecord:
    """One step as done: frames of the reach's start, the arrival and the end."""

    unit: int
    step: int  # index in the unit's steps (extra touches: -1)
    name: str
    hand: int
    workpiece: int  # -1 at a bin or the tray
    start: int
    arrive: int
    end: int


@dataclass
class _Unit:
    index: int
    workpiece: int
    steps: list  # of [name, hand, place point (3,), workpiece or -1, seconds, releases]
    predecessors: list[frozenset[int]]
    gates: list  # per step: the mid-unit inspection step it waits for, or None
    draws: dict
    start: int  # frame
    done: set = field(default_factory=set)
    started: set = field(default_factory=set)

    def ready(self, h: int, board: JobBoard) -> list[int]:
        """Steps of hand ``h`` whose predecessors have ended and whose gate (if any) is
        passed: its inspection step ended and the robot has inspected since."""
        found = []
        for i, step in enumerate(self.steps):
            if step[1] != h or i in self.started or not self.predecessors[i] <= self.done:
                continue
            gate = self.gates[i]
            if gate is not None and (gate not in self.done or board.is_pending(self.workpiece)):
                continue
            found.append(i)
        return found

    def gated(self, board: JobBoard) -> bool:
        """Some step waits for the robot's mid-unit inspection."""
        return any(g is not None and i not in self.started and g in self.done
                   and board.is_pending(self.workpiece) for i, g in enumerate(self.gates))  # fmt: skip


@dataclass
class _Hand:
    position: np.ndarray
    rest: np.ndarray
    queue: list = field(default_factory=list)  # upcoming positions of the segment under way
    unit: _Unit | None = None  # the unit and step of the segment (None: a return to rest)
    step: int | None = None
    arrive_in: int = 0  # frames until the segment's manipulation starts
    record: StepRecord | None = None
    linger: int = 0
    held_since: int | None = None  # frame the hand began holding off the arm for its step
    away: bool = False  # left the table (out of view) after the shift's last unit


class Worker:
    """The person of ``person`` working ``board``'s shift at ``workcell`` (module docstring).

    ``advance_to(frame, arm)`` simulates up to (not including) ``frame``; ``arm()`` gives the
    arm's capsules now (None: no arm). ``positions(frame)`` is the (2, 3) truth of a simulated
    frame (NaN rows once a hand has left). ``seed`` fixes the units' random streams.
    """

    def __init__(
        self,
        workcell: Workcell,
        person: Person,
        board: JobBoard,
        config: PersonConfig | None = None,
        seed: int = 0,
        fps: float = 30.0,
    ) -> None:
        self.workcell, self.person, self.board = workcell, person, board
        self.config = config or PersonConfig()
        self.seed, self.fps = int(seed), float(fps)
        self.max_open = self.config.max_open
        self.regions = _Regions(workcell, PeopleConfig())
        bins = bin_positions(workcell)
        dominant_side = "bin_right" if person.right_handed else "bin_left"
        support_side = "bin_left" if person.right_handed else "bin_right"
        self.places = {
            "bin_dominant": np.array([*bins[dominant_side], PALM_HEIGHT + 0.02]),
            "bin_support": np.array([*bins[support_side], PALM_HEIGHT + 0.02]),
            "tray": np.array([*bins["tray"], PALM_HEIGHT + 0.01]),
        }
        self.names = {w.name: i for i, w in enumerate(workcell.workpieces)}
        rng = np.random.default_rng([seed, 0x4E57])
        rests = []
        edge = -workcell.table.width / 2
        for hand in (LEFT, RIGHT):  # in front of each shoulder, at the edge
            side = -1.0 if hand == LEFT else 1.0
            x = workcell.shoulders[hand, 0] + side * float(rng.uniform(0.0, 0.1))
            y = edge + self.config.rest_inset + rng.normal(0, 0.005)
            rests.append(np.array([x, y, PALM_HEIGHT]))
        self.hands = [_Hand(r.copy(), r) for r in rests]
        self.frame = 0
        self.units: list[_Unit] = []  # open units, oldest first
        self.units_started = 0
        self.previous_piece: int | None = None
        self.waiting_since: int | None = None  # frame the person began waiting for a workpiece
        self._wanted: int | None = None  # the workpiece the unit not yet started waits for
        self.held_off = False  # this frame: some hand held off because of the arm
        self.nominal = False  # True in a forecaster's model: units done exactly as written
        self.history: list[np.ndarray] = []  # (2, 3) per frame
        self.states: list[int] = []
        self.steps: list[StepRecord] = []
        self.units_log: list[tuple[int, int, int, int]] = []  # unit, workpiece, start, end frame
        self._drift = _smooth_noise(np.random.default_rng([seed, 0xD1F7]), 30 * 600, 6, 0.002, 25)
        # Frames on which the arm changed what the person did (a hand held off, or made room):
        # while none comes and the robot inspects nothing, the person does exactly what
        # :meth:`future`'s copy did, so its last copy can go on instead of a new one.
        self.arm_effects = 0
        self._future: _Future | None = None

    # -- what the loop and the forecasters read -------------------------------------------------

    def positions(self, frame: int) -> np.ndarray:
        if not 0 <= frame < len(self.history):
            raise IndexError(f"frame {frame} not simulated (0..{len(self.history) - 1})")
        return self.history[frame]

    def advance_to(self, frame: int, arm: Callable[[], Capsules | None] | None = None) -> None:
        while self.frame < frame:
            self._step(arm)

    @property
    def current_piece(self) -> int | None:
        """The workpiece of the newest open unit (None between units)."""
        return self.units[-1].workpiece if self.units else None

    def _clone(self) -> Worker:
        clone = copy.copy(self)
        clone._future = None
        clone.units, clone.hands = copy.deepcopy((self.units, self.hands))  # shared unit refs
        clone.board = copy.deepcopy(self.board)
        clone.history, clone.states, clone.steps, clone.units_log = [], [], [], []
        return clone

    def _run_on(self, seconds: float) -> tuple[np.ndarray, np.ndarray]:
        frames = np.arange(self.frame, self.frame + int(round(seconds * self.fps)))
        for _ in frames:
            self._step(None)
        return np.array(self.history).reshape(-1, 2, 3), frames

    def future(self, seconds: float) -> tuple[np.ndarray, np.ndarray]:
        """(K, 2, 3) palm centres for the next ``seconds`` (every frame) as the person intends
        them with the arm out of the way and the job board as it is, and their (K,) frames.

        The copy of the last call goes on from where it stopped when nothing since then made
        the person's present depart from it (no arm effect, no inspection, within its
        frames): the same palm centres as a new copy's, frame for frame, without simulating
        again the frames the two share."""
        count = int(round(seconds * self.fps))
        last = self._future
        inspections = len(self.board.inspections)
        if (
            last is not None
            and count > 0
            and last.count == count
            and last.arm_effects == self.arm_effects
            and last.inspections == inspections
            and 0 <= self.frame - last.frame <= count
        ):
            clone, shift = last.clone, self.frame - last.frame
            for _ in range(shift):
                clone._step(None)
            del clone.history[:shift]
            last.frame = self.frame
            frames = np.arange(self.frame, self.frame + count)
            return np.array(clone.history).reshape(-1, 2, 3), frames
        clone = self._clone()
        points, frames = clone._run_on(seconds)
        self._future = _Future(self.frame, count, self.arm_effects, inspections, clone)
        return points, frames

    def expected_future(
        self, seconds: float, person: Person, manipulation_seconds: Callable[[int, int], float]
    ) -> tuple[np.ndarray, np.ndarray]:
        """What a model of the routine expects (``RoutineForecast``): ``person`` (the model's
        estimate of who works here) doing the routine exactly as written from the observable
        state: reaches in flight go on to their places, a manipulation under way lasts
        ``manipulation_seconds(hand, step)`` in all, later steps and units take their nominal
        times, with no deviations and the arm out of the way."""
        clone = self._clone()
        clone.person, clone.nominal = person, True
        medians = person.routine.steps
        for unit in clone.units:
            keep = [i for i, st in enumerate(unit.steps) if st[0] != "touch" or i in unit.started]
            if len(keep) < len(unit.steps):  # an extra touch not begun: the model cannot know
                unit.steps = [unit.steps[i] for i in keep]
                unit.predecessors = [unit.predecessors[i] for i in keep]
                unit.gates = [unit.gates[i] for i in keep]
            for i, step in enumerate(unit.steps[: len(medians)]):
                if i not in unit.started:  # the model knows the routine's medians only
                    step[4] = person.speed * medians[i].seconds
            unit.draws["deviate"][:] = False
            unit.draws["comply"][:] = True
            # the open units' drawn reach times and aims are the person's, not the model's
            unit.draws["reach_noise"][:] = 0.0
            unit.draws["aim"][:] = 0.0
        for h, (queue, arrive_in) in enumerate(clone._observable_steps(manipulation_seconds)):
            if clone.hands[h].step is not None and len(queue):
                clone.hands[h].queue = list(queue)
                clone.hands[h].arrive_in = arrive_in
        return clone._run_on(seconds)

    def observable_committed(
        self, manipulation_seconds: Callable[[int, int], float], min_speed: float = 0.3
    ) -> list[np.ndarray]:
        """Per hand the (k, 3) positions of the step under way as a cell could know them: a
        reach in flight goes on from where the hand is, at its speed now (over the last 0.1 s;
        at least ``min_speed`` m/s), straight to the step's nominal place (the work
        instruction's, without the person's aim), then stays there for the rest of
        ``manipulation_seconds(hand, step)`` (a model's, e.g. the median); a manipulation
        under way stays where the hand is for the rest of that time. Empty for a hand on no
        step. Never the drawn reach time, aim or manipulation time (:meth:`committed` is)."""
        return [queue for queue, _ in self._observable_steps(manipulation_seconds, min_speed)]

    def _observable_steps(self, manipulation_seconds, min_speed: float = 0.3):
        """:meth:`observable_committed` with each queue's frames of reach left."""
        out = []
        for h, hand in enumerate(self.hands):
            if hand.step is None or not hand.queue or hand.unit is None:
                out.append((np.empty((0, 3)), 0))
                continue
            here = np.asarray(hand.position, dtype=np.float64)
            total = int(round(manipulation_seconds(h, hand.step) * self.fps))
            if hand.arrive_in > 0:  # in flight
                goal = np.asarray(hand.unit.steps[hand.step][2], dtype=np.float64)
                back = min(3, len(self.history) - 1)
                speed = min_speed
                if back > 0:
                    moved = np.linalg.norm(self.history[-1][h] - self.history[-1 - back][h])
                    speed = max(min_speed, float(moved) * self.fps / back)
                frames = max(1, int(math.ceil(np.linalg.norm(goal - here) / speed * self.fps)))
                s = np.arange(1, frames + 1)[:, None] / frames
                reach = here + s * (goal - here)
                stay = np.repeat(goal[None], max(1, total), axis=0)
            else:  # manipulating: the rest of the model's time where the hand is
                done = self.frame - hand.record.arrive
                reach = np.empty((0, 3))
                stay = np.repeat(here[None], max(1, total - max(done, 0)), axis=0)
            out.append((np.concatenate([reach, stay]),
                        len(reach) if hand.arrive_in > 0 else hand.arrive_in))  # fmt: skip
        return out

    def committed(self) -> list[np.ndarray]:
        """Per hand the (k, 3) positions it has already begun: the rest of the reach in flight
        and of the current step's manipulation (empty at rest and while waiting)."""
        return [np.array(h.queue).reshape(-1, 3) for h in self.hands]

    def episode(self) -> HandEpisode:
        """The shift so far as a :class:`HandEpisode` (ground truth for metrics and replays)."""
        positions = np.array(self.history).reshape(-1, 2, 3)
        present = np.isfinite(positions).all(axis=-1)
        positions = np.where(present[..., None], positions, self._off_points())
        d = positions - shoulders(self.workcell)
        yaw = np.arctan2(d[..., 1], d[..., 0])
        occupied = np.stack([self.regions.occupied(positions[:, h]) for h in (0, 1)], axis=1)
        occupied &= present[..., None]
        touching = self.regions.touching(positions)
        contacts = []
        for hand in (0, 1):
            for piece in range(occupied.shape[2]):
                run = occupied[:, hand, piece]
                starts = np.flatnonzero(run & ~np.concatenate([[False], run[:-1]]))
                for start in starts:
                    end = start
                    while end < len(run) and run[end]:
                        if touching[end, hand, piece]:
                            contacts.append(Contact(int(end), hand, piece))
                            break
                        end += 1
        contacts.sort(key=lambda c: (c.frame, c.hand))
        return HandEpisode(positions, present, yaw, tuple(contacts), occupied.any(axis=1),
                           self.fps, occupied)  # fmt: skip

    def _off_points(self) -> np.ndarray:
        y = -self.workcell.table.width / 2 - 0.45
        return np.array([[h.rest[0], y, PALM_HEIGHT] for h in self.hands])

    def state_array(self) -> np.ndarray:
        """(T,) per frame: WORKING (a hand on a step), WAITING (held off by the arm, or waiting
        for the robot: for a workpiece to be inspected, or a mid-unit inspection), IDLE."""
        return np.array(self.states, dtype=np.int8)

    # -- one frame ------------------------------------------------------------------------------

    def _step(self, arm: Callable[[], Capsules | None] | None) -> None:
        board = self.board
        waiting_for_piece = False
        blocked = not any(u.ready(h, board) for u in self.units for h in (0, 1))
        if (blocked and len(self.units) < self.max_open and self.units_started < board.units
                and not any(h.queue and h.step is not None for h in self.hands)):  # fmt: skip
            waiting_for_piece = not self._start_unit()
        self.held_off = False
        capsules = None if arm is None else arm()
        working = False
        for h, hand in enumerate(self.hands):
            if not hand.queue:
                self._next_segment(h, capsules)
            if hand.queue:
                hand.position = hand.queue.pop(0)
                if hand.step is not None:
                    working = True
                    if hand.arrive_in == 0 and hand.record is not None:
                        hand.record.arrive = self.frame
                    hand.arrive_in -= 1
                    if not hand.queue:
                        self._finish_step(h)
        for unit in [u for u in self.units if len(u.done) == len(u.steps)]:
            self.units_log.append((unit.index, unit.workpiece, unit.start, self.frame))
            board.units_done += 1
            self.units.remove(unit)
        drift = self._drift[self.frame % len(self._drift)].reshape(2, 3).copy()
        drift[:, 2] = 0.0
        point = np.array([hand.position + (0 if hand.step is not None or hand.queue else drift[h])
                          for h, hand in enumerate(self.hands)])  # fmt: skip
        point[[hand.away for hand in self.hands]] = np.nan
        self.history.append(point)
        gated_units = [u for u in self.units if u.gated(board)]
        gated = bool(gated_units)
        # The button: the gated units' workpieces, oldest first, then the piece the next unit
        # needs while the person waits for it (the present state, not the future).
        waits = [u.workpiece for u in gated_units]
        if waiting_for_piece and self._wanted is not None:
            waits.append(self._wanted)
        board.wait_for(tuple(waits))
        if working:
            state = WORKING
        elif waiting_for_piece or self.held_off or gated:
            state = WAITING
        else:
            state = IDLE
        self.states.append(state)
        self.frame += 1

    # -- units ----------------------------------------------------------------------------------

    def _start_unit(self) -> bool:
        """Open the next unit if a workpiece is free for it (False: the person waits)."""
        person, config, board = self.person, self.config, self.board
        rng = np.random.default_rng([self.seed, 0x5417, self.units_started])
        sequence = person.sequence
        busy = {u.workpiece for u in self.units}
        if person.order == "assigned":
            assigned = board.assign(sequence, busy)
            nominal = sequence[0] if assigned is None else assigned
        else:
            after = -1 if self.previous_piece is None else sequence.index(self.previous_piece)
            nominal = sequence[(after + 1) % len(sequence)]

        def free(w: int) -> bool:
            return not board.is_pending(w) and w not in busy

        candidates = [w for w in sequence if free(w)]
        # The piece the person would start next, for the board's button: the nominal one, or
        # (none free) the next pending one in their sequence.
        self._wanted = nominal
        if not candidates:
            pending = [sequence[(sequence.index(nominal) + k) % len(sequence)]
                       for k in range(len(sequence))]  # fmt: skip
            self._wanted = next((w for w in pending if board.is_pending(w)), None)
            self.waiting_since = self.waiting_since or self.frame
            return False
        u_piece, pick = rng.random(), rng.random()
        if u_piece < config.deviation and not self.nominal:
            piece = candidates[int(pick * len(candidates))]
        elif free(nominal):
            piece = nominal
        else:
            if self.waiting_since is None:
                self.waiting_since = self.frame
            if (self.frame - self.waiting_since) / self.fps < config.patience:
                return False
            start = sequence.index(nominal)
            piece = next(sequence[(start + k) % len(sequence)] for k in range(1, len(sequence) + 1)
                         if free(sequence[(start + k) % len(sequence)]))  # fmt: skip
        self.waiting_since = None
        self.units.append(self._make_unit(piece, rng))
        self.previous_piece = piece
        self.units_started += 1
        return True

    def _make_unit(self, piece: int, rng: np.random.Generator) -> _Unit:
        person, config = self.person, self.config
        routine = person.routine
        steps, predecessors = [], list(routine.predecessors())
        gates = list(routine.gates())
        last = routine.last_piece_step()
        for i, step in enumerate(routine.steps):
            point, where = self._place(step.place, piece)
            spread = 0.0 if self.nominal else step.spread
            seconds = person.speed * step.seconds * math.exp(rng.normal(0.0, 1.0) * spread)
            releases = i == last or step.inspect
            steps.append([step.name, person.hand(step.hand), point, where, seconds, releases])
        deviates = rng.random() < config.deviation and not self.nominal
        if deviates and len(self.person.sequence) > 1:
            others = [w for w in self.person.sequence if w != piece]
            other = others[int(rng.integers(len(others)))]
            point, _ = self._place(self.workcell.workpieces[other].name, piece)
            hand = int(rng.integers(2))
            seconds = config.touch_seconds * math.exp(rng.normal(0.0, 0.3))
            steps.append(["touch", hand, point, other, seconds, False])
            predecessors.append(frozenset())
            gates.append(None)
        n = len(steps)
        draws = {
            "reach_noise": rng.normal(0.0, config.fitts_noise, n),
            "comply": rng.random(n) < config.compliance,
            "deviate": rng.random(n) < config.deviation,
            "pick": rng.random(n),
            "aim": rng.normal(0.0, 0.006, (n, 2)),
            "jitter_seed": int(rng.integers(2**31)),
        }
        if self.nominal:  # the routine as written: no noise, no deviation
            draws["reach_noise"][:] = 0.0
            draws["deviate"][:] = False
            draws["comply"][:] = True
            draws["aim"][:] = 0.0
        return _Unit(self.units_started, piece, steps, predecessors, gates, draws, self.frame)

    def _place(self, place: str, piece: int) -> tuple[np.ndarray, int]:
        if place == PIECE:
            return self.regions.hold_point(piece), piece
        if place in self.places:
            return self.places[place].copy(), -1
        index = self.names[place]
        return self.regions.hold_point(index), index

    # -- hands ----------------------------------------------------------------------------------

    def _next_segment(self, h: int, capsules: Capsules | None) -> None:
        hand, ready = self.hands[h], []
        for unit in self.units:  # the oldest unit's steps first
            ready = unit.ready(h, self.board)
            if ready:
                break
        if ready:
            first = ready[0]
            i = ready[int(unit.draws["pick"][first] * len(ready))] if (
                unit.draws["deviate"][first] and len(ready) > 1) else first  # fmt: skip
            goal = unit.steps[i][2].copy()
            goal[:2] += unit.draws["aim"][i]
            if capsules is not None and unit.draws["comply"][i]:
                near = _surface_distance(goal, capsules) < self.config.arm_clearance
                if hand.held_since is None:
                    hand.held_since = self.frame
                waited = (self.frame - hand.held_since) / self.fps
                if near and waited < self.config.arm_patience:
                    self.held_off = True
                    self.arm_effects += 1
                    return  # hold off this frame; look again at the next
            hand.held_since = None
            self._plan_step(h, unit, i, goal)
            return
        if not self.units and self.units_started >= self.board.units:
            if not hand.away:  # the shift's work is done: the person leaves the table
                off = np.array([hand.rest[0], -self.workcell.table.width / 2 - 0.45, PALM_HEIGHT])
                if np.linalg.norm(hand.position - off) < 1e-6:
                    hand.away = True
                else:
                    n = self._reach_frames(hand.position, off, BIN_WIDTH, 0.0)
                    hand.queue = list(_reach(hand.position, off, n, 0.0))
                    hand.unit, hand.step, hand.record = None, None, None
            return
        if hand.step is not None or hand.linger > 0:  # just finished: stay a moment
            hand.unit, hand.step = None, None
            if hand.linger > 0:
                hand.linger -= 1
            return
        # With nothing to do the hand rests, or, with the arm close to its resting place (a
        # robot held by the supervisor for this very hand), it makes room: back off the table.
        back = hand.rest + np.array([0.0, -self.config.make_room, 0.0])
        crowded = (
            capsules is not None
            and _surface_distance(hand.rest, capsules) < self.config.rest_clearance
        )
        if crowded:
            self.arm_effects += 1
        goal = back if crowded else hand.rest
        if np.linalg.norm(hand.position - goal) > 0.01:
            n = self._reach_frames(hand.position, goal, BIN_WIDTH, 0.0)
            hand.queue = list(_reach(hand.position, goal, n, 0.0 if crowded else self.config.lift))
            hand.unit, hand.step, hand.record = None, None, None

    def _plan_step(self, h: int, unit: _Unit, i: int, goal: np.ndarray) -> None:
        hand, config = self.hands[h], self.config
        name, _, _, where, seconds, _ = unit.steps[i]
        width = 0.08 if where >= 0 else BIN_WIDTH
        n = self._reach_frames(hand.position, goal, width, unit.draws["reach_noise"][i])
        hold = max(1, int(round(seconds * self.fps)))
        rng = np.random.default_rng([unit.draws["jitter_seed"], i])
        jitter = _smooth_noise(rng, hold, 3, config.jitter, 8)
        jitter[:, 2] *= 0.5
        jitter *= np.sin(np.pi * np.arange(hold) / hold)[:, None]
        lift = config.lift if np.linalg.norm(goal[:2] - hand.position[:2]) > 0.05 else 0.0
        frames = list(_reach(hand.position, goal, n, lift)) + list(goal + jitter)
        hand.queue, hand.unit, hand.step, hand.arrive_in = frames, unit, i, n
        hand.record = StepRecord(unit.index, i if name != "touch" else -1, name, h, where,
                                 self.frame, self.frame + n, -1)  # fmt: skip
        unit.started.add(i)

    def _finish_step(self, h: int) -> None:
        hand = self.hands[h]
        unit, i = hand.unit, hand.step
        unit.done.add(i)
        hand.record.end = self.frame
        self.steps.append(hand.record)
        hand.record = None
        hand.linger = int(round(self.config.linger * self.fps))
        if unit.steps[i][5]:  # a mid-unit or the final inspection: release the workpiece
            self.board.release(unit.workpiece, self.frame / self.fps)

    def _reach_frames(self, start: np.ndarray, goal: np.ndarray, width: float, noise: float) -> int:
        person, config = self.person, self.config
        distance = float(np.linalg.norm(goal[:2] - start[:2]))
        if distance < 1e-3:
            return 1
        seconds = person.fitts_a + person.fitts_b * math.log2(1 + distance / width) + noise
        return max(1, int(round(np.clip(seconds, *config.reach_seconds) * self.fps)))


@dataclass
class _Future:
    """:meth:`Worker.future`'s last copy: begun at ``frame`` (its ``history`` holds the
    ``count`` frames from there), with the person's arm effects and the board's inspections
    then."""

    frame: int
    count: int
    arm_effects: int
    inspections: int
    clone: Worker


def _reach(start: np.ndarray, goal: np.ndarray, n: int, lift: float) -> np.ndarray:
    """Frames 1..n of a minimum-jerk move (the last one at ``goal``)."""
    s = np.arange(1, n + 1) / n
    p = minimum_jerk(s)[:, None]
    points = (1 - p) * np.asarray(start, float) + p * np.asarray(goal, float)
    points[:, 2] += lift * 4 * p[:, 0] * (1 - p[:, 0])
    return points


def _surface_distance(point: np.ndarray, capsules: Capsules) -> float:
    """Distance (m) from ``point`` to the nearest capsule surface."""
    starts, ends, radii = capsules
    d = ends - starts
    length2 = np.maximum(np.einsum("ij,ij->i", d, d), 1e-18)
    t = np.clip(np.einsum("ij,ij->i", point - starts, d) / length2, 0.0, 1.0)
    nearest = starts + t[:, None] * d
    return float(np.min(np.linalg.norm(point - nearest, axis=1) - radii))
