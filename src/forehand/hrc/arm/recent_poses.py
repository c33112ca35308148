"""A few recent single poses' results, remembered: within one loop step the robot's observation,
the supervisor, the tracker's occlusion test and the distances ask for the same two or three
arm poses, and forward kinematics is most of what each asks for."""

from __future__ import annotations

from collections.abc import Callable
from typing import TypeVar

import numpy as np

Result = TypeVar("Result")


def pose_key(q: np.ndarray, base: np.ndarray | None) -> bytes:
    """The exact bytes of a pose (and base frame): equal keys, equal inputs."""
    tail = b"" if base is None else np.asarray(base, dtype=np.float64).tobytes()
    return np.asarray(q, dtype=np.float64).tobytes() + tail


class RecentPoses:
    """The last ``size`` results of one pure function of a pose, newest last. A caller gets
    what :meth:`get` returns and must not change it (the callers hand out copies)."""

    def __init__(self, size: int = 4) -> None:
        self.size = size
        self._kept: dict[bytes, object] = {}

    def get(self, key: bytes, compute: Callable[[], Result]) -> Result:
        hit = self._kept.pop(key, None)
        if hit is None:
            hit = compute()
            if len(self._kept) >= self.size:
                self._kept.pop(next(iter(self._kept)))  # the oldest
        self._kept[key] = hit
        return hit
