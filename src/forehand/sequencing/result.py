"""The result every solver returns: forehand's GVNS, DynamicVNS cycles and the peer adapters."""

from __future__ import annotations

from dataclasses import dataclass

from .plan import Plan


@dataclass(frozen=True, eq=False)
class Result:
    """Best plan found, with how it was found.

    ``history`` holds (seconds since the start, cost) each time the best feasible cost improved,
    so the time to reach any target cost can be read off afterwards.
    """

    plan: Plan
    runtime: float
    solver: str
    seed: int = 0
    num_starts: int = 0
    history: tuple[tuple[float, float], ...] = ()
    # Seconds spent loading (or, the first time, compiling) the search kernels before the
    # search began: not in ``runtime``, which a time limit bounds.
    load_seconds: float = 0.0

    @property
    def cost(self) -> float:
        return self.plan.cost

    @property
    def tour(self) -> tuple[int, ...]:
        return self.plan.tour

    def is_feasible(self) -> bool:
        return self.plan.feasible

    def time_to_cost(self, target: float, tolerance: float = 5e-5) -> float | None:
        """Seconds until a feasible tour of cost <= target + tolerance was found; None if never.

        The default tolerance is half a unit in the 4th decimal, the precision of the
        real-valued best-known costs in shared/tsptw."""
        for seconds, cost in self.history:
            if cost <= target + tolerance:
                return seconds
        return None

    def summary(self) -> str:
        status = (
            "feasible"
            if self.is_feasible()
            else (
                f"INFEASIBLE (total lateness {self.plan.total_lateness:g}, "
                f"late nodes {sorted(self.plan.late_nodes)})"
            )
        )
        return f"{self.solver}: cost {self.cost:g}, {status}, {self.runtime:.3f} s"
