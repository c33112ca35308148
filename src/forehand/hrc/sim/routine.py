"""A unit of work as the person's routine does it: steps with a partial order, per hand.

A :class:`Routine` is a small task graph (the work instruction of one unit: assemble a part on a
workpiece, kit it, fasten it). Each :class:`Step` is done by one hand role (``dominant`` or
``support``: which of the person's hands that is follows their handedness) at one place:

- ``"piece"``: the unit's workpiece (the one the person works on for this unit; after the last
  step at it the workpiece is *released* for the robot's inspection);
- a parts bin, ``"bin_dominant"`` / ``"bin_support"`` (the bin on that hand's side of the
  person's edge of the table) or ``"tray"`` (the tool tray in the middle);
- a workpiece by name (a fixed station, e.g. a jig every unit visits).

A step is a reach (Fitts's law, minimum jerk) to its place and a manipulation there lasting a
lognormal time (median ``seconds``, log-spread ``spread``); ``after`` names the steps it waits
for. The order in which the steps are listed is the routine's nominal order (a valid
topological order is required of it, so that the file reads as the person works); the person
deviates from it (:mod:`forehand.hrc.sim.worker`).

Routines load from TOML (``[[routines]]`` tables, each with ``[[routines.steps]]``); a routine
that cannot be done (a step at a workpiece the workcell lacks, an ``after`` naming no step, a
cycle in the partial order) is refused with the field named (``routines[1].steps[3].after``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

from forehand.settings import SettingsError, load_toml

HAND_ROLES = ("dominant", "support")
PIECE = "piece"
BINS = ("bin_dominant", "bin_support", "tray")


@dataclass(frozen=True)
class Step:
    """One step of a unit: ``hand`` role does it at ``place`` for a lognormal time."""

    name: str
    hand: str
    place: str
    seconds: float  # median manipulation time
    spread: float = 0.3  # sigma of log(time)
    after: tuple[str, ...] = ()
    inspect: bool = False  # the robot inspects the workpiece after this step (see Routine)

    def __post_init__(self) -> None:
        if not self.name or not isinstance(self.name, str):
            raise ValueError(f"name must be a non-empty string, got {self.name!r}")
        if self.hand not in HAND_ROLES:
            raise ValueError(f"hand must be one of {HAND_ROLES}, got {self.hand!r}")
        if not isinstance(self.place, str) or not self.place:
            raise ValueError(f"place must be a non-empty string, got {self.place!r}")
        for field in ("seconds", "spread"):
            value = getattr(self, field)
            if isinstance(value, bool) or not isinstance(value, int | float):
                raise ValueError(f"{field} must be a number, got {value!r}")
            if not math.isfinite(value) or value < 0 or (field == "seconds" and value == 0):
                raise ValueError(
                    f"{field} must be finite and {'positive' if field == 'seconds' else 'non-negative'}, got {value}"
                )
        object.__setattr__(self, "after", tuple(self.after))
        if not isinstance(self.inspect, bool):
            raise ValueError(f"inspect must be true or false, got {self.inspect!r}")
        if self.inspect and self.place != PIECE:
            raise ValueError(
                'inspect: only a step at the unit\'s workpiece (place = "piece") '
                "can ask for an inspection"
            )


@dataclass(frozen=True)
class Routine:
    """A unit's steps; listed in the nominal order, which must respect every ``after``.

    Inspections: the end of the unit's last step at its workpiece releases the workpiece for
    the robot's final inspection; a step with ``inspect = true`` releases an inspection in the
    middle of the unit (e.g. the placement is checked before fastening), and every later step
    at the workpiece waits until the robot has done it (the person meanwhile works on another
    unit)."""

    name: str
    steps: tuple[Step, ...]

    def __post_init__(self) -> None:
        object.__setattr__(self, "steps", tuple(self.steps))
        if not self.steps:
            raise ValueError("steps: a routine needs at least one step")
        names = [s.name for s in self.steps]
        for i, step in enumerate(self.steps):
            if names.index(step.name) != i:
                raise ValueError(
                    f"steps[{i}].name: {step.name!r} already names steps[{names.index(step.name)}]"
                )
            for k, before in enumerate(step.after):
                if before not in names:
                    raise ValueError(f"steps[{i}].after[{k}]: no step is named {before!r}")
                if before == step.name:
                    raise ValueError(f"steps[{i}].after[{k}]: {step.name!r} cannot wait for itself")
        cycle = _cycle(self.steps)
        if cycle:
            raise ValueError(f"steps: the partial order has a cycle: {' -> '.join(cycle)}")
        for i, step in enumerate(self.steps):
            for k, before in enumerate(step.after):
                if names.index(before) > i:
                    raise ValueError(
                        f"steps[{i}].after[{k}]: {before!r} is listed after {step.name!r}; list "
                        "the steps in the routine's nominal order"
                    )
        if not any(s.place == PIECE for s in self.steps):
            raise ValueError('steps: no step is at the unit\'s workpiece (place = "piece")')

    def predecessors(self) -> tuple[frozenset[int], ...]:
        """Per step, the indices of the steps it waits for."""
        index = {s.name: i for i, s in enumerate(self.steps)}
        return tuple(frozenset(index[b] for b in s.after) for s in self.steps)

    def last_piece_step(self) -> int:
        """Index of the unit's last step at its workpiece (its end releases the workpiece)."""
        return max(i for i, s in enumerate(self.steps) if s.place == PIECE)

    def gates(self) -> tuple[int | None, ...]:
        """Per step, the mid-unit inspection step it waits for (the latest ``inspect`` step
        listed before it, for steps at the workpiece), or None."""
        gates, latest = [], None
        for i, step in enumerate(self.steps):
            gates.append(latest if step.place == PIECE else None)
            if step.inspect and i != self.last_piece_step():
                latest = i
        return tuple(gates)

    def check_places(self, workpiece_names: tuple[str, ...], where: str = "") -> None:
        """ValueError naming ``steps[i].place`` for a place that is neither the unit's workpiece,
        a bin, nor one of ``workpiece_names``."""
        for i, step in enumerate(self.steps):
            if step.place not in (PIECE, *BINS, *workpiece_names):
                raise ValueError(
                    f"{where}steps[{i}].place: {step.place!r} is not 'piece', a bin "
                    f"({', '.join(BINS)}) or a workpiece of the workcell ({', '.join(workpiece_names)})"
                )


def _cycle(steps: tuple[Step, ...]) -> list[str]:
    """A cycle of step names in the ``after`` graph ([] when acyclic)."""
    graph = {s.name: s.after for s in steps}
    state: dict[str, int] = {}  # 1 on the stack, 2 done
    path: list[str] = []

    def visit(name: str) -> list[str]:
        state[name] = 1
        path.append(name)
        for before in graph.get(name, ()):
            if state.get(before) == 1:
                return path[path.index(before) :] + [before]
            if before in graph and state.get(before) is None:
                found = visit(before)
                if found:
                    return found
        path.pop()
        state[name] = 2
        return []

    for name in graph:
        if state.get(name) is None:
            found = visit(name)
            if found:
                return found
    return []


@dataclass(frozen=True)
class RoutineBook:
    """The routines a workcell's people follow (each person follows one variant)."""

    routines: tuple[Routine, ...]

    def __post_init__(self) -> None:
        object.__setattr__(self, "routines", tuple(self.routines))
        if not self.routines:
            raise ValueError("routines: at least one routine is needed")
        names = [r.name for r in self.routines]
        for i, routine in enumerate(self.routines):
            if names.index(routine.name) != i:
                raise ValueError(f"routines[{i}].name: {routine.name!r} is used twice")

    def check_places(self, workpiece_names: tuple[str, ...]) -> None:
        for i, routine in enumerate(self.routines):
            routine.check_places(workpiece_names, f"routines[{i}].")

    @classmethod
    def from_toml(
        cls, path: str | Path, workpiece_names: tuple[str, ...] | None = None
    ) -> RoutineBook:
        """Load ``[[routines]]`` from ``path``; with ``workpiece_names``, check every place."""
        book = load_toml(cls, path, what="routine")
        if workpiece_names is not None:
            try:
                book.check_places(workpiece_names)
            except ValueError as error:
                raise SettingsError(f"{path}: {error}") from None
        return book


def _s(name, hand, place, seconds, after=(), spread=0.3, inspect=False) -> Step:
    return Step(name, hand, place, seconds, spread, tuple(after), inspect)


# The built-in variants: the same kind of unit (put a part on the workpiece, have the robot
# check it, fix it) done three ways. Seconds are medians of the manipulation only; each step
# adds its reach.
ASSEMBLE = Routine(
    "assemble",
    (
        _s("pick_base", "support", "bin_support", 0.25),
        _s("pick_part", "dominant", "bin_dominant", 0.25),
        _s("place_base", "support", "piece", 0.4, ["pick_base"]),
        _s("place_part", "dominant", "piece", 0.5, ["pick_part", "place_base"], inspect=True),
        _s("hold", "support", "piece", 1.1, ["place_part"]),
        _s("pick_tool", "dominant", "tray", 0.2, ["place_part"]),
        _s("fasten", "dominant", "piece", 0.8, ["pick_tool"]),
        _s("return_tool", "dominant", "tray", 0.15, ["fasten"]),
    ),
)
KIT = Routine(
    "kit",
    (
        _s("pick_a", "dominant", "bin_dominant", 0.2),
        _s("place_a", "dominant", "piece", 0.35, ["pick_a"]),
        _s("pick_b", "support", "bin_support", 0.2),
        _s("place_b", "support", "piece", 0.35, ["pick_b", "place_a"], inspect=True),
        _s("pick_c", "dominant", "bin_dominant", 0.2, ["place_a"]),
        _s("place_c", "dominant", "piece", 0.45, ["pick_c", "place_b"]),
        _s("check", "dominant", "piece", 0.4, ["place_c"]),
    ),
)
FASTEN = Routine(
    "fasten",
    (
        _s("pick_cover", "dominant", "bin_dominant", 0.25),
        _s("steady", "support", "piece", 0.3),
        _s("place_cover", "dominant", "piece", 0.5, ["pick_cover", "steady"], inspect=True),
        _s("pick_screw_1", "support", "bin_support", 0.2, ["place_cover"]),
        _s("screw_1", "dominant", "piece", 0.6, ["pick_screw_1"]),
        _s("pick_screw_2", "support", "bin_support", 0.2, ["screw_1"]),
        _s("screw_2", "dominant", "piece", 0.6, ["pick_screw_2"]),
        _s("tighten", "dominant", "tray", 0.25, ["screw_2"]),
        _s("finish", "dominant", "piece", 0.4, ["tighten"]),
    ),
)
DEFAULT_ROUTINES = RoutineBook((ASSEMBLE, KIT, FASTEN))
