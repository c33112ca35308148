"""A proactive planner whose forecasts stop coming falls back to the reactive planner.

The proactive planner plans on the forecast worker's newest forecast. When the worker fails (the
forecaster raised: a broken checkpoint, an out-of-memory, a bug on an input never seen), that
forecast only gets older, and a plan on it would keep the arm away from where the person *was
going to be* seconds ago. :class:`FallbackPlanner` plans with the proactive planner while the
worker is healthy and, from the first plan after the worker failed, with the reactive planner
(the hands seen now, no forecast) for the rest of the run. It says so once (``on_fallback(text)``,
which the runtime prints and records) and keeps the reason in :attr:`FallbackPlanner.reason`.
"""

from __future__ import annotations

from collections.abc import Callable

from forehand.hrc.planning.contract import PlanDecision, PlanningState

__all__ = ["FallbackPlanner"]


class FallbackPlanner:
    """``primary`` until ``failure()`` returns an error, then ``fallback`` (module docstring)."""

    def __init__(self, primary, fallback, failure: Callable[[], BaseException | None],
                 on_fallback: Callable[[float, str], None] | None = None) -> None:  # fmt: skip
        self.primary, self.fallback, self.failure = primary, fallback, failure
        self.on_fallback = on_fallback
        self.name = str(getattr(primary, "name", type(primary).__name__))
        self.fallback_name = str(getattr(fallback, "name", type(fallback).__name__))
        self.reason = ""  # why it fell back; empty while the primary plans
        self.since: float | None = None  # the planning time (s from the start) it fell back at

    @property
    def active(self):
        """The planner that plans now."""
        return self.primary if not self.reason else self.fallback

    def plan(self, state: PlanningState) -> PlanDecision:
        if not self.reason:
            error = self.failure()
            if error is not None:
                self.reason = (f"the forecast worker failed ({type(error).__name__}: {error}); "
                               f"planning {self.fallback_name} from {state.time:.1f} s on")  # fmt: skip
                self.since = float(state.time)
                if self.on_fallback is not None:
                    self.on_fallback(float(state.time), self.reason)
        return self.active.plan(state)
