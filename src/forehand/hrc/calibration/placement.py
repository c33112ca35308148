"""Where the board lies on the table: its frame in the table (world) frame.

The board lies printed side up. OpenCV's board frame has z into the board, the world z up, so
the board's z is the world's -z and, to stay right-handed, with the board's x along the world
direction at ``yaw`` its y (down the printed page) points along the world's x turned by
yaw - 90 degrees: at yaw 0 the page's top edge faces +y (the robot's side of the table).
``origin`` is where the *centre* of the squares area lies on the table (default: the table's
centre, the world origin) and ``thickness`` lifts the printed surface above the table top.

``forehand calibrate table`` and ``forehand calibrate robot`` take the same placement options,
so the corner ids the robot touches have the table positions the camera was posed against.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from forehand.hrc.calibration.board import CharucoBoardSpec


@dataclass(frozen=True)
class BoardPlacement:
    """The board's centre on the table (metres), its yaw and its thickness."""

    origin: tuple[float, float] = (0.0, 0.0)
    yaw_degrees: float = 0.0  # the board's x axis from the table's x axis, counter-clockwise
    thickness: float = 0.0  # metres; the printed surface is at z = thickness

    def __post_init__(self) -> None:
        origin = tuple(float(v) for v in self.origin)
        if len(origin) != 2 or not all(math.isfinite(v) for v in origin):
            raise ValueError(f"board origin must be two finite numbers X,Y, got {self.origin!r}")
        object.__setattr__(self, "origin", origin)
        if not math.isfinite(self.yaw_degrees):
            raise ValueError(f"board yaw must be finite, got {self.yaw_degrees}")
        if not (math.isfinite(self.thickness) and 0 <= self.thickness < 0.2):
            raise ValueError(f"board thickness must be in [0, 0.2) m, got {self.thickness}")

    def board_to_world(self, spec: CharucoBoardSpec) -> np.ndarray:
        """4x4 transform: board-frame points -> table (world) frame."""
        c, s = math.cos(math.radians(self.yaw_degrees)), math.sin(math.radians(self.yaw_degrees))
        R = np.array([[c, s, 0.0], [s, -c, 0.0], [0.0, 0.0, -1.0]])  # columns: board x, y, z
        width, height = spec.size
        centre = np.array([*self.origin, self.thickness])
        T = np.eye(4)
        T[:3, :3] = R
        T[:3, 3] = centre - R @ [width / 2, height / 2, 0.0]
        return T

    def corner_positions(self, spec: CharucoBoardSpec, ids: np.ndarray | None = None) -> np.ndarray:
        """(n, 3) table-frame positions of ChArUco corners ``ids`` (default: all)."""
        T = self.board_to_world(spec)
        return spec.corner_positions(ids) @ T[:3, :3].T + T[:3, 3]
