"""Settings of the GVNS (da Silva & Urrutia 2010 defaults), loadable from TOML."""

from __future__ import annotations

import tomllib
from dataclasses import dataclass, fields, replace
from pathlib import Path
from typing import Any

INIT_STRATEGIES = ("random", "due", "ready")


@dataclass(frozen=True)
class GVNSParams:
    """Multi-start GVNS settings.

    ``num_starts`` construction + GVNS rounds (iterMax; None: no limit, stop on the time limit
    or target cost instead); ``level_max`` shaking levels;
    ``tries_per_level`` non-improving shakes before the level rises; ``construction_level_max``
    the construction VNS's levels (None: n/2); ``construction_restarts`` bounds the restarts
    of a construction that finds no feasible tour (an infeasible instance must end).
    """

    num_starts: int | None = 30
    level_max: int = 8
    tries_per_level: int = 30
    init: str = "random"
    construction_level_max: int | None = None
    construction_restarts: int = 200
    or_opt: bool = False

    def __post_init__(self) -> None:
        for name in ("num_starts", "level_max", "tries_per_level", "construction_restarts"):
            if getattr(self, name) is not None and getattr(self, name) < 1:
                raise ValueError(f"{name} must be positive, got {getattr(self, name)}")
        if self.construction_level_max is not None and self.construction_level_max < 1:
            raise ValueError("construction_level_max must be positive or None")
        if self.init not in INIT_STRATEGIES:
            raise ValueError(f"init must be one of {INIT_STRATEGIES}, got {self.init!r}")

    def with_(self, **changes: Any) -> GVNSParams:
        return replace(self, **changes)

    @classmethod
    def from_toml(cls, path: str | Path, table: str = "gvns") -> GVNSParams:
        """Read the ``[gvns]`` table (or the top level when there is none) of a TOML file."""
        with open(path, "rb") as f:
            doc = tomllib.load(f)
        values = doc.get(table, doc)
        known = {f.name for f in fields(cls)}
        unknown = set(values) - known
        if unknown:
            raise ValueError(f"{path}: unknown GVNS settings {sorted(unknown)}; known: {sorted(known)}")
        return cls(**values)
