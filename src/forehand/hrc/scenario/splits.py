"""Which seeds are for tuning and which for reporting: the ``dev`` and ``heldout`` splits.

Every seed is one shift: the person, their routine variant, the layout of the family and the
units all derive from the seed, so the held-out split's people and workcells are never the
development ones. ``dev`` seeds (0 .. 99 999) are for tuning (planners, forecasters, the track
forecaster's training shifts); ``heldout`` seeds (from 1 000 000) are for reporting:
:func:`check_purpose` refuses to tune on them.
"""

from __future__ import annotations

from collections.abc import Iterable

SPLITS = {"dev": (0, 100_000), "heldout": (1_000_000, 2_000_000)}


def split_seeds(split: str, episodes: int, first: int = 0) -> tuple[int, ...]:
    """``episodes`` seeds of ``split`` (``dev`` or ``heldout``), from its ``first``-th."""
    if split not in SPLITS:
        raise ValueError(f"unknown split {split!r}; known: {', '.join(SPLITS)}")
    low, high = SPLITS[split]
    if first < 0 or low + first + episodes > high:
        raise ValueError(f"split {split!r} has {high - low} seeds")
    return tuple(range(low + first, low + first + episodes))


def split_of(seed: int) -> str | None:
    for name, (low, high) in SPLITS.items():
        if low <= seed < high:
            return name
    return None


def check_purpose(seeds: Iterable[int], purpose: str) -> None:
    """``purpose`` is ``"report"`` or ``"tune"``; tuning on a held-out seed is refused."""
    if purpose not in ("report", "tune"):
        raise ValueError(f"purpose must be 'report' or 'tune', got {purpose!r}")
    if purpose == "tune":
        held = [s for s in seeds if split_of(s) == "heldout"]
        if held:
            raise ValueError(
                f"seeds {held[:5]}{'...' if len(held) > 5 else ''} are held out: they are for "
                "reporting only; tune on the dev split"
            )
