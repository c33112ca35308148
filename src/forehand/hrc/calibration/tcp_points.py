"""Touched points: which ChArUco corner the robot's TCP touched, and the TCP position there.

Three sources, one result (a list of :class:`TouchedPoint`):

* a points file: one point a line, ``corner_id, x, y, z`` with the TCP position in metres in the
  robot's base frame (as the teach pendant shows it with the Base feature, or as
  ``getActualTCPPose`` returns it; a pose's trailing rx, ry, rz may stay on the line and are
  ignored); blank lines and ``#`` comments are skipped;
* ``--point "ID:X,Y,Z"`` options, the same numbers typed on the command line;
* the robot over RTDE: for each corner the user brings the tool tip onto it and presses Enter,
  and :func:`read_tcp_position` reads ``RTDEReceiveInterface(host).getActualTCPPose()``.

The TCP must be the tip that touches the board (set the tool's TCP offset on the controller).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np


@dataclass(frozen=True)
class TouchedPoint:
    corner: int  # ChArUco corner id
    tcp: tuple[float, float, float]  # metres, robot base frame


def parse_point(text: str, where: str = "--point") -> TouchedPoint:
    """``"ID:X,Y,Z"`` (or ``"ID,X,Y,Z"``) -> a point; errors name ``where`` and the text."""
    corner_text, sep, rest = text.partition(":")
    if not sep:
        corner_text, _, rest = text.partition(",")
    values = [v.strip() for v in rest.split(",")]
    try:
        corner = int(corner_text.strip())
        numbers = [float(v) for v in values]
    except ValueError:
        raise ValueError(
            f"{where}: expected ID:X,Y,Z (corner id, TCP position in metres), got {text!r}"
        ) from None
    if len(numbers) not in (3, 6) or not all(math.isfinite(v) for v in numbers):
        raise ValueError(
            f"{where}: expected a corner id and 3 finite coordinates (or a 6-value pose), "
            f"got {text!r}"
        )
    if corner < 0:
        raise ValueError(f"{where}: corner id must be non-negative, got {corner}")
    return TouchedPoint(corner, (numbers[0], numbers[1], numbers[2]))


def read_points_file(path: str | Path) -> list[TouchedPoint]:
    """The points of a points file (see the module docstring)."""
    path = Path(path)
    try:
        lines = path.read_text(encoding="utf-8").splitlines()
    except FileNotFoundError:
        raise FileNotFoundError(f"{path}: points file not found") from None
    points = []
    for number, line in enumerate(lines, start=1):
        content = line.split("#", 1)[0].strip()
        if content:
            points.append(parse_point(content.replace(";", ","), f"{path}:{number}"))
    if not points:
        raise ValueError(f"{path}: no points (expected lines 'corner_id, x, y, z')")
    return points


def read_tcp_position(receive: Any) -> tuple[float, float, float]:
    """The TCP position (metres, base frame) from an ``RTDEReceiveInterface``."""
    pose = [float(v) for v in receive.getActualTCPPose()]
    if len(pose) != 6 or not all(math.isfinite(v) for v in pose):
        raise ValueError(f"the robot reported no valid TCP pose: {pose!r}")
    return pose[0], pose[1], pose[2]


def connect_receive(host: str, rtde_receive: Any = None) -> Any:
    """``rtde_receive.RTDEReceiveInterface(host)``; ``rtde_receive`` injects the module."""
    if rtde_receive is None:
        try:
            import rtde_receive
        except ImportError as error:
            raise ImportError(
                "reading the TCP over RTDE needs ur_rtde: pip install -e '.[robot]'"
            ) from error
    return rtde_receive.RTDEReceiveInterface(host)


def touch_points_over_rtde(
    receive: Any,
    corners: list[int],
    wait: Callable[[str], object] | None = None,
    say: Callable[[str], object] = print,
) -> list[TouchedPoint]:
    """For each corner: ask the user to touch it (``wait``, default ``input``, returns on
    Enter), then read the TCP."""
    wait = input if wait is None else wait  # looked up per call, so tests can replace it
    points = []
    for corner in corners:
        wait(f"move the tool tip onto ChArUco corner {corner}, then press Enter ")
        tcp = read_tcp_position(receive)
        say(f"  corner {corner}: TCP at ({tcp[0]:.4f}, {tcp[1]:.4f}, {tcp[2]:.4f}) m")
        points.append(TouchedPoint(corner, tcp))
    return points


def check_distinct(points: list[TouchedPoint]) -> None:
    """Each corner touched once (a repeated id is most likely a typo)."""
    seen: dict[int, int] = {}
    for i, point in enumerate(points):
        if point.corner in seen:
            raise ValueError(
                f"corner {point.corner} is given twice (points {seen[point.corner] + 1} and "
                f"{i + 1})"
            )
        seen[point.corner] = i


def as_arrays(points: list[TouchedPoint]) -> tuple[np.ndarray, np.ndarray]:
    """(n,) corner ids and (n, 3) TCP positions."""
    ids = np.array([p.corner for p in points], dtype=np.int64)
    return ids, np.array([p.tcp for p in points], dtype=np.float64).reshape(-1, 3)
