"""The ur_rtde calls a robot command becomes: one mapping for the real arm and the dry run.

A :class:`RTDECall` is an interface (``control`` or ``io``), a method and its arguments. The
real arm (:class:`~forehand.hrc.arm.robot.URRTDERobot`) applies it to ur_rtde's interfaces; the
dry run logs :meth:`RTDECall.text`, which is the call exactly as made, valid Python with
ur_rtde's own parameter names, e.g. ``moveJ([0.0, -2.6, 2.6, -1.5708, -1.5708, 0.0],
speed=1.05, acceleration=1.4, asynchronous=True)``.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

__all__ = ["RTDECall", "move_joints", "set_speed_slider", "stop_joints", "stop_script"]


@dataclass(frozen=True)
class RTDECall:
    """``interface.method(*args, **kwargs)`` on ur_rtde (``kwargs`` as ordered pairs)."""

    interface: str  # "control" (RTDEControlInterface) or "io" (RTDEIOInterface)
    method: str
    args: tuple[Any, ...] = ()
    kwargs: tuple[tuple[str, Any], ...] = ()

    def __post_init__(self) -> None:
        if self.interface not in ("control", "io"):
            raise ValueError(
                f"RTDECall.interface must be 'control' or 'io', got {self.interface!r}"
            )

    def text(self) -> str:
        """The call as Python source: positional arguments, then keywords."""
        parts = [repr(a) for a in self.args] + [f"{k}={v!r}" for k, v in self.kwargs]
        return f"{self.method}({', '.join(parts)})"

    def apply(self, control: Any, io: Any = None) -> Any:
        """Make the call on the matching interface; what ur_rtde returns."""
        target = control if self.interface == "control" else io
        if target is None:
            raise RuntimeError(f"{self.text()} needs ur_rtde's RTDEIOInterface; it was not given")
        return getattr(target, self.method)(*self.args, **dict(self.kwargs))


def move_joints(q: Sequence[float], speed: float, acceleration: float) -> RTDECall:
    """A MoveJ (or its re-send after a Resume): an asynchronous ``moveJ``."""
    return RTDECall(
        "control",
        "moveJ",
        ([float(v) for v in q],),
        (("speed", float(speed)), ("acceleration", float(acceleration)), ("asynchronous", True)),
    )


def stop_joints(deceleration: float, asynchronous: bool = True) -> RTDECall:
    """A Pause or Stop (asynchronous), or the blocking stop before disconnecting."""
    return RTDECall("control", "stopJ", (float(deceleration),), (("asynchronous", asynchronous),))


def stop_script() -> RTDECall:
    """End ur_rtde's control script on the controller (on disconnect)."""
    return RTDECall("control", "stopScript")


def set_speed_slider(fraction: float) -> RTDECall:
    """A SetSpeed: the speed slider."""
    return RTDECall("io", "setSpeedSlider", (float(fraction),))
