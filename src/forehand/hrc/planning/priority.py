"""Fixed-rule planners: the gate-first baseline and the ``priority:RULE`` planners of a shift.

A :class:`PriorityPlanner` visits the pending workpieces by a fixed rule and, when idle, sets
off ``delay`` seconds after it became idle (letting a hand nearby finish first). Rules:

- ``"fifo"``: in the order the workpieces were released (the loop's ``remaining`` order);
- ``"tour"``: by their place in the shortest tour of the empty table;
- ``"rank"``: by a given rank per workpiece (e.g. a random permutation);
- ``"needed"``: by how soon a given person sequence comes to the workpiece, counted from the
  person's current one (``needed_after()`` gives that workpiece): the current one first (the
  person may be waiting for its mid-unit inspection), then the next in their sequence;
- ``"gate"`` (``gate-first``): the inspection the person waits for (``state.gate``) first, then
  the others first released first (``state.released_at``; without it, the release order of
  ``remaining``). A fixed baseline of serving the cell's work rather than the robot's tour.

They see nothing but the planning state (and, for ``"needed"``, the person's sequence and
current workpiece, which only a reference simulated against the true shift has: the old
best-of-N ``hindsight`` reference drew its fixed policies from these rules).
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from dataclasses import replace

from forehand.hrc.cell.workcell import Workcell
from forehand.hrc.planning.common import decision
from forehand.hrc.planning.contract import PlanDecision, PlanningState

RULES = ("fifo", "tour", "rank", "needed", "gate")


def gate_first(state: PlanningState) -> list[int]:
    """The gating inspection first, then first released first (ties and no release times: the
    order of ``state.remaining``, which the loop keeps in release order)."""
    remaining = [int(w) for w in state.remaining]
    released = state.released_at if len(state.released_at) == len(remaining) else None
    place = {w: (w != state.gate, released[i] if released else 0.0, i)
             for i, w in enumerate(remaining)}  # fmt: skip
    return sorted(remaining, key=place.__getitem__)


class PriorityPlanner:
    """Pending workpieces in a fixed rule's order (module docstring)."""

    def __init__(
        self,
        workcell: Workcell,
        rule: str = "fifo",
        *,
        delay: float = 0.0,
        rank: Sequence[int] | None = None,
        sequence: Sequence[int] | None = None,
        needed_after: Callable[[], int | None] | None = None,
    ) -> None:
        if rule not in RULES:
            raise ValueError(f"unknown priority rule {rule!r}; known: {', '.join(RULES)}")
        if not delay >= 0:
            raise ValueError(f"delay must be non-negative, got {delay}")
        n = len(workcell.workpieces)
        if rule == "tour":
            from forehand.hrc.planning.static import StaticPlanner

            rank = [0] * n
            for position, w in enumerate(StaticPlanner(workcell).order):
                rank[w] = position
        if rule == "rank" and (rank is None or sorted(rank) != list(range(n))):
            raise ValueError(f"rule 'rank' needs a permutation of 0..{n - 1}, got {rank}")
        if rule == "needed" and (sequence is None or needed_after is None):
            raise ValueError("rule 'needed' needs the person's sequence and needed_after()")
        self.workcell, self.rule, self.delay = workcell, rule, float(delay)
        self.rank = None if rank is None else tuple(rank)
        self.sequence = None if sequence is None else tuple(sequence)
        self.needed_after = needed_after
        self.name = f"priority:{rule}" + (f"+{delay:g}s" if delay else "")
        self._idle_at: tuple[int, float] | None = None

    def plan(self, state: PlanningState) -> PlanDecision:
        started = time.perf_counter()
        remaining = [int(w) for w in state.remaining]
        if self.rule == "fifo":
            order = remaining
        elif self.rule == "needed":
            current = self.needed_after()
            n = len(self.sequence)
            at = -1 if current is None else self.sequence.index(current)
            # The current workpiece counts 0 (needed now: a mid-unit inspection, or the unit
            # just closed and reopened next round), the one after it 1, and so on.
            at = max(at, 0)
            soon = {w: (self.sequence.index(w) - at) % n for w in remaining}
            order = sorted(remaining, key=lambda w: soon[w])
        elif self.rule == "gate":
            order = gate_first(state)
        else:
            order = sorted(remaining, key=lambda w: self.rank[w])
        depart = None
        if state.moving_to is None and self.delay > 0:
            if self._idle_at is None or self._idle_at[0] != state.robot_node:
                self._idle_at = (int(state.robot_node), float(state.time))
            depart = self._idle_at[1] + self.delay
        else:
            self._idle_at = None
        made = decision([w + 1 for w in order], (), (), state.time, started, self.rule)
        return replace(made, depart_at=depart)
