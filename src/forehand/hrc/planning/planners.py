"""The planners behind :class:`forehand.hrc.planning.contract.Planner`: proactive, reactive, static, paper
and oracle. All of them only order the visits; the safety supervisor underneath keeps people
safe whatever the order.

* :class:`StaticPlanner`: the shortest tour of the empty table, computed once; every call
  returns it restricted to the remaining workpieces (the supervisor alone handles hands).
* :class:`ReactivePlanner`: a workpiece with a hand within the safety radius *now* is busy for
  ``hold_seconds``; the free ones are ordered first (shortest tour from the robot's pose), then
  the busy ones, each of which may start only after the hold.
* :class:`ProactivePlanner`: the forecast's busy intervals as time windows
  (:func:`forehand.hrc.planning.occupancy.dynamic_instance`, robot-aware: a hand makes a workpiece busy
  when the supervisor would stop the arm serving it, :mod:`forehand.hrc.safety.clearance`), solved by
  DynamicVNS warm-started from the previous replan's order (receding horizon). The solver's
  order is the **last** cycle's plan: cycle k knows key times 0..k, windows only shrink from
  cycle to cycle, so only the last one respects the whole forecast; the earlier cycles are the
  warm-start chain that leads to it. The sequencer minimises travel time, for which waiting is
  free; the planner re-picks the feasible order that finishes first (:func:`earliest_finish`).
  Windows keep the *services* off the hands but not the moves between them, nor what a pause
  does to everything after it; so the order executed is picked by **rollout**
  (:mod:`forehand.hrc.planning.rollout`): the sequencer's order and its 1-shift neighbours, and for an
  idle robot the best few of them after short departure delays, are simulated against the
  predicted hand tracks with the supervisor in the loop, and the one that gets home first wins
  (a predicted safety stop costs ``stop_cost`` s, turning a moving robot ``retarget_cost`` s).
  An idle robot also sets off only when its whole move is predicted clear of the hands.
* :class:`PaperPlanner`: the paper's mapping (:func:`forehand.hrc.planning.occupancy.paper_instance`,
  4 image regions, pixel distances) and its 5-keyframe warm-started chain; the order of the last
  keyframe's plan, region r mapped to the r-th workpiece from the left in the image.
* :class:`OraclePlanner`: the proactive planner fed with the simulator's true future hand
  positions instead of a forecast (an upper bound on what forecasting can give).

Node ids follow :mod:`forehand.hrc.arm.travel`: 0 is home, node ``i`` workpiece ``i - 1``; the
planners build matrices whose row 0 is the move from the robot's *current* pose (its service
there finished) and whose column 0 is the return home. Orders that no window allows degrade
gracefully: the workpieces that can be served in time come first, the late ones after them in
the solver's order, listed in ``PlanDecision.infeasible``. ``planned_starts`` are absolute
simulation seconds (the paper planner leaves them empty: its times are not seconds).
"""

from __future__ import annotations

import itertools
import math
import time
from collections.abc import Sequence
from dataclasses import replace

import numpy as np

from forehand.forecasting.forecast import HandForecast
from forehand.sequencing.dynamic import Cycle, DynamicInstance
from forehand.sequencing.dynamic_vns import DynamicVNSParams, solve_dynamic
from forehand.sequencing.exact import solve_exact
from forehand.sequencing.params import GVNSParams
from forehand.sequencing.plan import Plan, evaluate
from forehand.sequencing.problem import FEASIBILITY_TOLERANCE, ProblemData
from forehand.sequencing.solve import solve

from forehand.hrc.cell.camera import Camera
from forehand.hrc.safety.clearance import ArmClearance
from forehand.hrc.arm.motion import movej
from forehand.hrc.planning.occupancy import (
    PAPER_NUM_REGIONS,
    OccupancyConfig,
    _intervals,
    anchor_to_observed,
    dynamic_instance,
    free_windows,
    hand_tracks,
    paper_instance,
    track_at,
)
from forehand.hrc.planning.contract import PlanDecision, PlanningState
from forehand.hrc.planning.rollout import rollout
from forehand.hrc.safety.supervisor import SafetyConfig, footprint_distance
from forehand.hrc.arm.travel import robot_poses, service_times, travel_time_matrix
from forehand.hrc.cell.workcell import Workcell

OPEN = ((0.0, math.inf),)
FAST_GVNS = GVNSParams(num_starts=3, level_max=6, tries_per_level=5)


# --------------------------------------------------------------------------------------------
# Shared pieces


def _checked_state(state: PlanningState, num_workpieces: int) -> tuple[int, ...]:
    """The remaining workpieces as ints; ValueError naming the bad field otherwise."""
    remaining = tuple(int(w) for w in state.remaining)
    bad = [w for w in remaining if not 0 <= w < num_workpieces]
    if bad:
        raise ValueError(f"state.remaining has workpieces {bad} outside 0..{num_workpieces - 1}")
    if len(set(remaining)) != len(remaining):
        raise ValueError(f"state.remaining lists a workpiece twice: {sorted(remaining)}")
    if not 0 <= int(state.robot_node) <= num_workpieces:
        raise ValueError(
            f"state.robot_node must be in 0..{num_workpieces} (0 home, i workpiece i-1), "
            f"got {state.robot_node}"
        )
    if not math.isfinite(state.time):
        raise ValueError(f"state.time must be finite, got {state.time}")
    return remaining


def start_matrix(full: np.ndarray, service: np.ndarray, robot_node: int) -> np.ndarray:
    """``full`` with row 0 the bare move from the robot's pose (``robot_node``, service done)."""
    matrix = np.array(full, dtype=np.float64)
    if robot_node != 0:
        matrix[0, 1:] = full[robot_node, 1:] - service[robot_node]
        matrix[0, robot_node] = 0.0  # already there
    return matrix


def _feasible_first(
    data: ProblemData, nodes: Sequence[int], plan: Plan
) -> tuple[tuple[int, ...], tuple[float, ...], tuple[int, ...]]:
    """(order, starts, infeasible) in global node ids; late customers moved to the end.

    ``nodes[c]`` is the global id of the plan's local node ``c`` (the depot is ``nodes[0]``).
    Dropping late customers from the front never makes the others later (a service starts no
    later when the robot arrives earlier), so the rest keep their windows.
    """
    late = {c for c in plan.late_nodes if c != 0}
    if late:
        tour = [c for c in plan.tour if c not in late] + [c for c in plan.tour if c in late]
        plan = evaluate(data, tour)
    order = tuple(int(nodes[c]) for c in plan.tour)
    starts = tuple(float(s) for s in plan.start[1:-1])
    infeasible = tuple(int(nodes[c]) for c in plan.tour if c in late)
    return order, starts, infeasible


_PERMUTATIONS: dict[int, np.ndarray] = {}


def _timings(data: ProblemData, tours: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(makespan, travel cost, worst lateness) of many tours at once; ``tours`` (m, n) local ids.

    The same timing as :func:`forehand.sequencing.plan.evaluate` (wait for the next open window,
    serve late after the last one), vectorised over the tours."""
    m, n = tours.shape
    ptr, tw_start, tw_end = data.tw_ptr, data.tw_start, data.tw_end
    counts = np.diff(ptr)
    due = data.due
    t = np.full(m, float(tw_start[0]))
    cost = np.zeros(m)
    worst = np.zeros(m)
    previous = np.zeros(m, dtype=np.int64)
    for k in range(n + 1):
        node = tours[:, k] if k < n else np.zeros(m, dtype=np.int64)
        step = data.durations[previous, node]
        cost += step
        arrival = t + step
        worst = np.maximum(worst, arrival - due[node])
        start = arrival.copy()
        assigned = np.zeros(m, dtype=bool)
        for j in range(int(counts[node].max())):
            idx = np.minimum(ptr[node] + j, len(tw_start) - 1)
            hit = (j < counts[node]) & ~assigned & (arrival <= tw_end[idx])
            start = np.where(hit, np.maximum(arrival, tw_start[idx]), start)
            assigned |= hit
        t = start if k < n else arrival
        previous = node
    return t, cost, worst


def _pick(data: ProblemData, tours: np.ndarray) -> tuple[int, float] | None:
    """Index and makespan of the feasible tour that ends first (then the cheapest), or None."""
    makespan, cost, worst = _timings(data, tours)
    feasible = np.flatnonzero(worst <= FEASIBILITY_TOLERANCE)
    if feasible.size == 0:
        return None
    best = feasible[np.lexsort((cost[feasible], np.round(makespan[feasible], 9)))[0]]
    return int(best), float(makespan[best])


def earliest_finish(
    data: ProblemData,
    tour: Sequence[int],
    exhaustive_up_to: int = 7,
    max_rounds: int = 50,
    first: int | None = None,
) -> tuple[int, ...]:
    """The feasible order that brings the robot home first, starting from ``tour``.

    The sequencer minimises travel time, for which waiting is free: it happily plans to wait at
    a workpiece until its hand leaves (hovering over the hand) instead of serving the others
    first. Planners care about the makespan, so this picks, among feasible orders, the one with
    the earliest return (ties: less travel): all orders for up to ``exhaustive_up_to``
    customers, else 1-shift moves from ``tour`` while they finish earlier. An infeasible
    ``tour`` with no feasible neighbour is returned unchanged. ``first`` (a local customer id)
    keeps that customer first (the robot is committed to it); ``tour`` is reordered to start
    with it.
    """
    n = data.num_customers
    tour = tuple(int(c) for c in tour)
    if first is not None:
        first = int(first)
        if first not in tour:
            raise ValueError(f"first customer {first} is not in the tour {tour}")
        tour = (first, *(c for c in tour if c != first))
    if n <= 1:
        return tour
    if n <= exhaustive_up_to:
        if n not in _PERMUTATIONS:
            _PERMUTATIONS[n] = np.array(list(itertools.permutations(range(1, n + 1))))
        tours = _PERMUTATIONS[n]
        if first is not None:
            tours = tours[tours[:, 0] == first]
        picked = _pick(data, tours)
        return tour if picked is None else tuple(int(c) for c in tours[picked[0]])
    current = _pick(data, np.array([tour]))
    for _ in range(max_rounds):
        moves = [
            (*rest[:j], c, *rest[j:])
            for i, c in enumerate(tour)
            for rest in [tour[:i] + tour[i + 1 :]]
            for j in range(n)
            if j != i and (first is None or (i != 0 and j != 0))
        ]
        if not moves:
            break
        tours = np.array(moves)
        picked = _pick(data, tours)
        if picked is None or (current is not None and picked[1] >= current[1] - 1e-9):
            break
        tour, current = tuple(int(c) for c in tours[picked[0]]), (0, picked[1])
    return tour


def _solve_tsptw(
    matrix: np.ndarray,
    nodes: Sequence[int],
    windows: Sequence[tuple[tuple[float, float], ...]],
    *,
    exact_up_to: int,
    gvns: GVNSParams,
    seed: int,
) -> tuple[tuple[int, ...], tuple[float, ...], tuple[int, ...]]:
    """Order ``nodes`` (global ids) from node 0 of ``matrix``; exact DP for few, else GVNS."""
    if not nodes:
        return (), (), ()
    index = [0, *nodes]
    data = ProblemData(matrix[np.ix_(index, index)], (OPEN, *windows))
    if len(nodes) <= exact_up_to:
        result = solve_exact(data)
    else:
        result = solve(data, params=gvns, seed=seed)
    return _feasible_first(data, index, result.plan)


def _decision(
    order_nodes: Sequence[int],
    starts: Sequence[float],
    infeasible_nodes: Sequence[int],
    now: float,
    started: float,
    note: str = "",
    extras: dict | None = None,
) -> PlanDecision:
    return PlanDecision(
        order=tuple(v - 1 for v in order_nodes),
        planned_starts=tuple(now + s for s in starts),
        infeasible=tuple(v - 1 for v in infeasible_nodes),
        note=note,
        solve_seconds=time.perf_counter() - started,
        extras=extras or {},
    )


def forecast_issue(forecast: HandForecast | None, probability_threshold: float) -> str | None:
    """Why ``forecast`` cannot be used (None: it can).

    Unusable: no forecast; a non-finite t0, key offset or existence probability; or a NaN
    position (metres if filled, else pixels) at a key point whose existence passes the
    threshold (a hand believed there, but nobody knows where). NaN positions of unlikely points
    are fine: the occupancy mapping ignores those points anyway.
    """
    if forecast is None:
        return "no forecast"
    times = np.concatenate([[float(forecast.t0)], np.ravel(forecast.key_offsets)])
    if not np.isfinite(times).all():
        return "forecast t0 or key offsets are not finite"
    existence = np.asarray(forecast.existence, dtype=np.float64)
    if existence.shape != (2, 5):
        raise ValueError(f"forecast existence must have shape (2, 5), got {existence.shape}")
    if not np.isfinite(existence).all():
        return "forecast existence probabilities contain NaN"
    points = forecast.positions_m if forecast.positions_m is not None else forecast.positions_px
    points = np.asarray(points, dtype=np.float64)
    if points.shape != (2, 5, 2):
        raise ValueError(f"forecast positions must have shape (2, 5, 2), got {points.shape}")
    likely = existence >= probability_threshold
    if not np.isfinite(points).all(axis=-1)[likely].all():
        return "forecast has NaN positions for likely hand points"
    return None


def _fallback(planner: ReactivePlanner, state: PlanningState, started: float, why: str):
    decision = planner.plan(state)
    return replace(
        decision,
        note=f"{why}: planned reactively (hands seen now only)",
        solve_seconds=time.perf_counter() - started,
        extras={**decision.extras, "fallback": "reactive"},
    )


# --------------------------------------------------------------------------------------------
# Static and reactive


class StaticPlanner:
    """The shortest tour of the empty table from home, computed once, restricted each call."""

    name = "static"

    def __init__(
        self,
        workcell: Workcell,
        *,
        exact_up_to: int = 12,
        gvns: GVNSParams | None = None,
        seed: int = 0,
    ) -> None:
        self.workcell = workcell
        self._full = travel_time_matrix(workcell)
        self._service = service_times(workcell)
        nodes = list(range(1, len(workcell.workpieces) + 1))
        gvns = gvns or GVNSParams()  # once per run: the full default search
        order, _, _ = _solve_tsptw(
            self._full, nodes, [OPEN] * len(nodes), exact_up_to=exact_up_to, gvns=gvns, seed=seed
        )
        self.order: tuple[int, ...] = tuple(v - 1 for v in order)

    def plan(self, state: PlanningState) -> PlanDecision:
        started = time.perf_counter()
        remaining = set(_checked_state(state, len(self.workcell.workpieces)))
        nodes = [w + 1 for w in self.order if w in remaining]
        if not nodes:
            return _decision((), (), (), state.time, started)
        matrix = start_matrix(self._full, self._service, int(state.robot_node))
        index = [0, *nodes]
        data = ProblemData(matrix[np.ix_(index, index)], (OPEN,) * len(index))
        plan = evaluate(data, range(1, len(index)))
        return _decision(nodes, plan.start[1:-1].tolist(), (), state.time, started)


class ReactivePlanner:
    """Free workpieces first, then those with a hand on them now (each after ``hold_seconds``).

    A workpiece is busy when a hand seen now (a finite row of ``state.hands_now_m``) is within
    ``config.safety_radius`` of its footprint on the table plane. Both groups are ordered by
    the sequencer: the free ones as the shortest tour from the robot's pose, the busy ones from
    the last free one (or the robot), with windows that open ``hold_seconds`` from now.
    """

    name = "reactive"

    def __init__(
        self,
        workcell: Workcell,
        *,
        config: OccupancyConfig | None = None,
        hold_seconds: float = 2.0,
        exact_up_to: int = 8,
        gvns: GVNSParams | None = None,
        seed: int = 0,
        safety: SafetyConfig | None = None,
        robot_aware: bool = True,
    ) -> None:
        if not (math.isfinite(hold_seconds) and hold_seconds >= 0):
            raise ValueError(f"hold_seconds must be finite and non-negative, got {hold_seconds}")
        self.workcell = workcell
        self.config = config or OccupancyConfig()
        self.clearance = ArmClearance(workcell, safety) if robot_aware else None
        self.hold_seconds = float(hold_seconds)
        self.exact_up_to = exact_up_to
        self.gvns = gvns or FAST_GVNS
        self.seed = seed
        self._full = travel_time_matrix(workcell)
        self._service = service_times(workcell)

    def busy_now(self, hands_now_m: np.ndarray) -> np.ndarray:
        """(n,) bool: a hand seen now would stop the robot serving the workpiece (robot-aware,
        :class:`~forehand.hrc.safety.clearance.ArmClearance`), or is within the safety radius of its
        footprint (``robot_aware=False``)."""
        hands = np.asarray(hands_now_m, dtype=np.float64).reshape(-1, 3)[:, :2]
        hands = hands[np.isfinite(hands).all(axis=1)]
        busy = np.zeros(len(self.workcell.workpieces), dtype=bool)
        if len(hands):
            for w, piece in enumerate(self.workcell.workpieces):
                if self.clearance is None:
                    distance = footprint_distance(hands, piece.footprint())
                    busy[w] = bool((distance <= self.config.safety_radius).any())
                else:
                    margin = self.clearance.serving(w, hands)
                    busy[w] = bool((margin <= self.config.clearance_margin).any())
        return busy

    def plan(self, state: PlanningState) -> PlanDecision:
        started = time.perf_counter()
        remaining = _checked_state(state, len(self.workcell.workpieces))
        busy = self.busy_now(state.hands_now_m)
        free_nodes = [w + 1 for w in remaining if not busy[w]]
        busy_nodes = [w + 1 for w in remaining if busy[w]]
        matrix = start_matrix(self._full, self._service, int(state.robot_node))
        solve_args = dict(exact_up_to=self.exact_up_to, gvns=self.gvns, seed=self.seed)
        order, starts, late = _solve_tsptw(
            matrix, free_nodes, [OPEN] * len(free_nodes), **solve_args
        )
        if busy_nodes:
            offset = 0.0
            if order:  # continue from the last free workpiece, once its service has started
                last, offset = order[-1], starts[-1]
                matrix = matrix.copy()
                matrix[0] = self._full[last]
                matrix[0, 0] = matrix[0, last] = 0.0
            opens = max(0.0, self.hold_seconds - offset)
            windows = [((opens, math.inf),)] * len(busy_nodes)
            more, more_starts, more_late = _solve_tsptw(matrix, busy_nodes, windows, **solve_args)
            order, late = order + more, late + more_late
            starts = starts + tuple(offset + s for s in more_starts)
        note = f"hands on workpieces {[v - 1 for v in busy_nodes]}" if busy_nodes else ""
        return _decision(order, starts, late, state.time, started, note)


# --------------------------------------------------------------------------------------------
# Proactive and oracle


class ProactivePlanner:
    """Forecast -> time windows -> DynamicVNS, warm-started from its previous order.

    Executes the last cycle's plan (the one that knows every key time; see the module
    docstring), re-ordered by :func:`earliest_finish` (do other work while a hand is busy rather
    than wait at its workpiece). Without a usable forecast (:func:`forecast_issue`) it plans as
    the reactive planner does and says why in ``note``. ``extras``: ``cycle_orders``
    (workpieces, per cycle, the solver's own orders) and ``after_horizon`` (workpieces busy
    until the forecast's horizon: no window opens before it, so they are served after it).
    """

    name = "proactive"

    def __init__(
        self,
        workcell: Workcell,
        camera: Camera | None = None,
        *,
        config: OccupancyConfig | None = None,
        params: DynamicVNSParams | None = None,
        seed: int = 0,
        hold_seconds: float = 2.0,
        delay_departure: bool = False,
        allow_retarget: bool = True,
        safety: SafetyConfig | None = None,
        robot_aware: bool = True,
        use_rollout: bool = True,
        stop_cost: float = 1.0,
        anchor: bool = True,
    ) -> None:
        if not (math.isfinite(stop_cost) and stop_cost >= 0):
            raise ValueError(f"stop_cost must be finite and non-negative, got {stop_cost}")
        self.workcell = workcell
        self.clearance = ArmClearance(workcell, safety) if robot_aware else None
        self.max_departure_delay = 3.0  # s, see _clear_departure
        self.departure_step = 0.2
        # Rollouts (see _rollout_choice): the plan is picked by simulating the candidates.
        self.use_rollout = bool(use_rollout)
        # Shift each forecast hand onto the hand seen now (occupancy.anchor_to_observed).
        self.anchor = bool(anchor)
        self.stop_cost = float(stop_cost)  # s a predicted safety stop is worth
        # s added to turning a moving robot to another workpiece (a rollout restarts every
        # move from rest, so it would not see what braking and setting off again costs)
        self.retarget_cost = 1.0
        self.departure_delays = (0.5, 1.0, 1.5, 2.0)
        self.delay_departure = bool(delay_departure)
        self.allow_retarget = bool(allow_retarget)
        self.camera = camera or workcell.make_camera()
        self.config = config or OccupancyConfig()
        self.params = params or DynamicVNSParams()
        self.seed = seed
        self._full = travel_time_matrix(workcell)
        self._service = service_times(workcell)
        self._poses = robot_poses(workcell)
        self._previous: tuple[int, ...] | None = None
        self._reactive = ReactivePlanner(
            workcell, config=self.config, hold_seconds=hold_seconds, safety=safety,
            robot_aware=robot_aware,
        )  # fmt: skip

    def _start_matrix(self, state: PlanningState) -> np.ndarray:
        """The travel matrix with row 0 the move from where the robot is (``state.robot_q``,
        which may be part-way along a move), else from ``state.robot_node``."""
        matrix = start_matrix(self._full, self._service, int(state.robot_node))
        if state.robot_q is not None:
            q = np.asarray(state.robot_q, dtype=np.float64)
            robot = self.workcell.robot
            matrix[0, 1:] = [
                movej(q, pose, robot.speed, robot.acceleration).duration for pose in self._poses[1:]
            ]
        return matrix

    def reset(self) -> None:
        """Forget the previous order (a new episode)."""
        self._previous = None

    def _issue(self, state: PlanningState) -> str | None:
        return forecast_issue(state.forecast, self.config.probability_threshold)

    def _instance(self, state: PlanningState, matrix: np.ndarray, visited: list[int]):
        return dynamic_instance(
            state.forecast, self.workcell, self.camera, state.time, self.config,
            visited=visited, robot_node=0, durations=matrix, clearance=self.clearance,
        )  # fmt: skip

    def _horizon_end(self, state: PlanningState) -> float:
        """Seconds from now after which the forecast says nothing."""
        return max(0.0, float(state.forecast.t0) + self.config.horizon - state.time)

    def plan(self, state: PlanningState) -> PlanDecision:
        started = time.perf_counter()
        remaining = _checked_state(state, len(self.workcell.workpieces))
        issue = self._issue(state)
        if issue is not None:
            return _fallback(self._reactive, state, started, issue)
        if not remaining:
            return _decision((), (), (), state.time, started)
        if self.anchor and state.forecast is not None:
            anchored = anchor_to_observed(
                state.forecast, state.hands_now_m, self.camera, self.config.probability_threshold
            )
            state = replace(state, forecast=anchored)
        n = len(self.workcell.workpieces)
        visited = [i for i in range(1, n + 1) if i - 1 not in set(remaining)]
        matrix = self._start_matrix(state)
        instance = self._instance(state, matrix, visited)
        result = solve_dynamic(
            instance, params=self.params, seed=self.seed, initial_tour=self._previous
        )
        last = result.cycles[-1]
        data = instance.cycle_problem(instance.num_cycles - 1)
        local = {v: c for c, v in enumerate(last.nodes)}
        moving = state.moving_to
        keep = moving is not None and moving in remaining and self._fits(data, local[moving + 1])
        first = local[moving + 1] if keep else None
        plan = evaluate(data, earliest_finish(data, last.plan.tour, first=first))
        order, starts, late = _feasible_first(data, last.nodes, plan)
        self._previous = order
        # Set off so as to arrive when the first window opens, not to wait over its hand; a
        # moving robot whose target becomes busy before it could finish there may turn away.
        depart = state.time + starts[0] - data.durations[0, local[order[0]]] if order else None
        retarget = moving is not None and not keep
        horizon_end = self._horizon_end(state)
        blocked = [v for v in order if data.windows[local[v]][0][0] >= horizon_end - 1e-9]
        extras = {
            "cycle_orders": tuple(tuple(v - 1 for v in tour) for tour in result.tours),
            "after_horizon": tuple(v - 1 for v in blocked),
        }
        waiting = extras["after_horizon"]
        note = f"workpieces {list(waiting)} start after the forecast horizon" if waiting else ""
        decision = _decision(order, starts, late, state.time, started, note, extras)
        if depart is None or depart <= state.time + 1e-9 or not self.delay_departure:
            depart = None
        if order and moving is None and self.clearance is not None:
            depart = self._clear_departure(state, order[0] - 1, depart)
        if order and self.use_rollout and self.clearance is not None and state.robot_q is not None:
            chosen, delay = self._rollout_choice(state, order, moving)
            if chosen != order:
                order = chosen
                plan = evaluate(data, [local[v] for v in order])
                starts = tuple(float(x) for x in plan.start[1:-1])
                late = tuple(v for v in order if local[v] in set(plan.late_nodes))
                decision = _decision(order, starts, late, state.time, started, note, extras)
            depart = None if delay <= 0 else state.time + delay
            retarget = moving is not None and order[0] != moving + 1
        return replace(decision, depart_at=depart, retarget=retarget and self.allow_retarget)

    @staticmethod
    def _candidates(order: tuple[int, ...]) -> list[tuple[int, ...]]:
        """Orders (node ids) to roll out: the sequencer's order first, then its 1-shift
        neighbours (one workpiece moved elsewhere), which include every choice of first
        workpiece; ties go to the sequencer's order."""
        moves = {order}
        for i, c in enumerate(order):
            rest = order[:i] + order[i + 1 :]
            for j in range(len(order)):
                moves.add((*rest[:j], c, *rest[j:]))
        moves.discard(order)
        return [order, *sorted(moves)]

    def _rollout_choice(
        self, state: PlanningState, order: tuple[int, ...], moving: int | None
    ) -> tuple[tuple[int, ...], float]:
        """The candidate order (and, for an idle robot, departure delay) whose rollout against
        the predicted hands (:mod:`forehand.hrc.planning.rollout`) finishes first, each predicted
        supervisor stop counted as ``stop_cost`` s."""
        tracks = self._tracks(state)
        gap = 2 * self.config.sample_interval + 0.1

        def hands_at(times: np.ndarray) -> np.ndarray:
            return np.stack([track_at(track, times, gap) for track in tracks], axis=1)

        robot = self.workcell.robot
        service = np.asarray(self._service, dtype=np.float64)
        candidates = self._candidates(order)

        def run(orders, delays=None):
            return rollout(
                self.clearance, self._poses, service, state.robot_q, state.time,
                [[v - 1 for v in o] for o in orders], hands_at, delays,
                speed=robot.speed, acceleration=robot.acceleration,
            )  # fmt: skip

        result = run(candidates)
        score = result.finish + self.stop_cost * result.stops
        if moving is not None:  # turning away stops the arm and restarts it: not free
            score = score + self.retarget_cost * np.array([o[0] != moving + 1 for o in candidates])
        best = [candidates[i] for i in np.argsort(score, kind="stable")[:3]]
        chosen, chosen_score, delay = candidates[int(np.argmin(score))], float(score.min()), 0.0
        if moving is None and self.departure_delays:
            tries = [(o, d) for o in best for d in self.departure_delays]
            delayed = run([o for o, _ in tries], [d for _, d in tries])
            delayed_score = delayed.finish + self.stop_cost * delayed.stops
            k = int(np.argmin(delayed_score))
            if delayed_score[k] < chosen_score - 1e-6:
                chosen, delay = tries[k]
        return tuple(chosen), float(delay)

    def _tracks(self, state: PlanningState) -> list:
        return hand_tracks(state.forecast, self.camera, self.config)

    def _clear_departure(
        self, state: PlanningState, workpiece: int, depart: float | None
    ) -> float | None:
        """The earliest departure (from ``depart``, else now) at which the move to
        ``workpiece`` keeps the whole arm clear of the predicted hands (by the occupancy's
        ``clearance_margin``), trying ``departure_step`` s steps for up to ``max_departure_delay``
        s; None (go now) or ``depart`` when the move is clear at once or never in that time.

        The windows keep the *service* off the hands; this keeps the *move* there off them: an
        arm crossing the table above a hand on its way is stopped by the supervisor as surely."""
        if state.robot_q is None:
            return depart
        q0 = np.asarray(state.robot_q, dtype=np.float64)
        robot = self.workcell.robot
        move = movej(q0, self._poses[workpiece + 1], robot.speed, robot.acceleration)
        offsets = np.arange(0.0, move.duration + 1e-9, 0.1)
        qs = move.position(offsets)  # (m, 6)
        final = self.clearance.approaching(workpiece, qs)  # the target check applies there
        tracks = self._tracks(state)
        earliest = state.time if depart is None else depart
        for delay in np.arange(0.0, self.max_departure_delay + 1e-9, self.departure_step):
            times = earliest + delay + offsets
            clear = True
            for track in tracks:
                points = track_at(track, times, max_gap=2 * self.config.sample_interval + 0.1)
                known = np.isfinite(points).all(axis=1)
                if known.any():
                    margin = self.clearance.at_joints(qs[known], points[known])
                    target = self.clearance.target(workpiece, points[known])
                    margin = np.where(final[known], np.minimum(margin, target), margin)
                    if (margin < self.config.clearance_margin).any():
                        clear = False
                        break
            if clear:
                chosen = earliest + delay
                return None if chosen <= state.time + 1e-9 else float(chosen)
        return depart

    @staticmethod
    def _fits(data: ProblemData, customer: int) -> bool:
        """Whether ``customer``'s service can start the moment the robot gets there from where
        it is now (no busy interval before it would finish)."""
        arrival = float(data.durations[0, customer])
        windows = data.windows[customer]
        return any(a - 1e-9 <= arrival <= b + 1e-9 for a, b in windows)


class OraclePlanner(ProactivePlanner):
    """The proactive planner on the simulator's true future hands (``state.true_future_m``).

    The true palm tracks (K samples, any K, both hands; NaN = hand absent) go through the same
    busy-interval rule as a forecast (:mod:`forehand.hrc.planning.occupancy`, without the contact hold and,
    by default, without uncertainty growth: the future is known), as one planning cycle. The
    hands seen now are prepended when the true future starts later than now.
    """

    name = "oracle"

    def __init__(self, workcell: Workcell, camera: Camera | None = None, **kwargs) -> None:
        config = kwargs.pop("config", None) or OccupancyConfig(uncertainty_growth=0.0)
        super().__init__(workcell, camera, config=config, **kwargs)

    def _issue(self, state: PlanningState) -> str | None:
        if state.true_future_m is None or state.true_future_times is None:
            return "no true future hands"
        future = np.asarray(state.true_future_m, dtype=np.float64)
        times = np.asarray(state.true_future_times, dtype=np.float64)
        if future.ndim != 3 or future.shape[1:] != (2, 3) or times.shape != future.shape[:1]:
            raise ValueError(
                f"true_future_m must be (K, 2, 3) and true_future_times (K,), got "
                f"{future.shape} and {times.shape}"
            )
        if not np.isfinite(times).all() or (np.diff(times) < 0).any():
            raise ValueError("true_future_times must be finite and non-decreasing")
        return None

    def _true_tracks(self, state: PlanningState) -> tuple[np.ndarray, np.ndarray]:
        """(2, K, 2) table-plane points and (K,) times, the hands now first if earlier."""
        future = np.asarray(state.true_future_m, dtype=np.float64)[..., :2]
        times = np.asarray(state.true_future_times, dtype=np.float64)
        if len(times) == 0 or times[0] > state.time:
            now = np.asarray(state.hands_now_m, dtype=np.float64).reshape(1, 2, 3)[..., :2]
            future = np.concatenate([now, future])
            times = np.concatenate([[state.time], times])
        return future.transpose(1, 0, 2), times

    def _tracks(self, state: PlanningState) -> list:
        points, times = self._true_tracks(state)
        return [(times, points[h]) for h in range(2)]

    def _instance(self, state: PlanningState, matrix: np.ndarray, visited: list[int]):
        points, times = self._true_tracks(state)
        usable = np.isfinite(points).all(axis=-1)
        busy = _intervals(
            points, times, usable, state.time, self.workcell, self.config, hold=False,
            clearance=self.clearance,
        )  # fmt: skip
        n = len(self.workcell.workpieces)
        present = [i for i in range(1, n + 1) if i not in set(visited)]
        windows = [OPEN]
        for i in present:
            relative = [(a - state.time, b - state.time) for a, b in busy[i - 1]]
            relative = [(a, b) for a, b in relative if b >= 0]
            windows.append(
                tuple(free_windows(relative, 0.0, self.config.horizon, self._service[i]))
            )
        cycle = Cycle((0, *present), tuple(windows))
        return DynamicInstance(matrix, (cycle,), name=f"oracle@{state.time:.3f}")

    def _horizon_end(self, state: PlanningState) -> float:
        return self.config.horizon


# --------------------------------------------------------------------------------------------
# The paper's mapping


class PaperPlanner:
    """The paper's mapping and 5-keyframe chain; region r is the r-th workpiece from the left.

    Needs a 4-workpiece cell (the paper's 4 fixed regions). The regions are fixed image strips
    whatever the workcell looks like, as in the paper; only their left-to-right rank is matched
    to the workpieces' image x. The robot's position is ignored (the paper's depot is fixed).
    ``extras["plan"]``: the 5 keyframes' region tours (the paper's 5 x 5 plan, region ids 1..4).
    """

    name = "paper"

    def __init__(
        self,
        workcell: Workcell,
        *,
        params: DynamicVNSParams | None = None,
        seed: int = 0,
        hold_seconds: float = 2.0,
        config: OccupancyConfig | None = None,
    ) -> None:
        n = len(workcell.workpieces)
        if n != PAPER_NUM_REGIONS:
            raise ValueError(
                f"the paper's mapping has {PAPER_NUM_REGIONS} regions; the workcell has {n} "
                "workpieces"
            )
        self.workcell = workcell
        self.params = params or DynamicVNSParams()
        self.seed = seed
        xs = workcell.workpiece_pixels()[:, 0]
        self.region_workpiece: tuple[int, ...] = tuple(
            int(w) for w in np.argsort(xs, kind="stable")
        )
        self._previous: tuple[int, ...] | None = None
        self._reactive = ReactivePlanner(workcell, config=config, hold_seconds=hold_seconds)

    def reset(self) -> None:
        self._previous = None

    def plan(self, state: PlanningState) -> PlanDecision:
        started = time.perf_counter()
        remaining = set(_checked_state(state, len(self.workcell.workpieces)))
        forecast = state.forecast
        if forecast is None:
            return _fallback(self._reactive, state, started, "no forecast")
        times = np.concatenate([[float(forecast.t0)], np.ravel(forecast.key_offsets)])
        if not np.isfinite(times).all() or not np.isfinite(forecast.positions_px).all():
            return _fallback(self._reactive, state, started, "forecast pixels or times are NaN")
        if not remaining:
            return _decision((), (), (), state.time, started)
        visited = [r + 1 for r, w in enumerate(self.region_workpiece) if w not in remaining]
        instance = paper_instance(forecast, int(forecast.frame_size[1]), visited)
        result = solve_dynamic(
            instance, params=self.params, seed=self.seed, initial_tour=self._previous
        )
        last = result.cycles[-1]
        data = instance.cycle_problem(instance.num_cycles - 1)
        regions, _, late = _feasible_first(data, last.nodes, last.plan)
        self._previous = regions
        to_piece = self.region_workpiece
        return PlanDecision(
            order=tuple(to_piece[r - 1] for r in regions),
            infeasible=tuple(to_piece[r - 1] for r in late),
            solve_seconds=time.perf_counter() - started,
            extras={"plan": result.tours},
        )


# --------------------------------------------------------------------------------------------
# Factory

PLANNERS = {
    "proactive": ProactivePlanner,
    "reactive": ReactivePlanner,
    "static": StaticPlanner,
    "paper": PaperPlanner,
    "oracle": OraclePlanner,
}


def make_planner(name: str, workcell: Workcell, **kwargs):
    """A planner by name (``PLANNERS``), constructed with the workcell and ``kwargs``."""
    try:
        cls = PLANNERS[name]
    except KeyError:
        raise ValueError(f"unknown planner {name!r}; known: {', '.join(PLANNERS)}") from None
    return cls(workcell, **kwargs)
