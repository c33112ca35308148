"""The simulated UR10e on the wall clock, for ``forehand run --robot sim`` in real time.

:class:`~forehand.hrc.arm.robot.SimulatedUR10e` is exact in simulation time and advances only
when told. Here it is advanced to the session clock before every observation and command, so
the live loop drives it exactly as it drives a real arm: commands take effect at the moment they
are sent and observations (and event times) are on the session clock.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import replace

from forehand.hrc.arm.robot import Command, RobotObservation, SimulatedUR10e
from forehand.hrc.cell.workcell import Workcell

__all__ = ["WallClockSimulatedRobot"]


class WallClockSimulatedRobot:
    """A :class:`SimulatedUR10e` following ``clock`` (seconds, the session clock)."""

    def __init__(self, workcell: Workcell, clock: Callable[[], float]) -> None:
        self.sim = SimulatedUR10e(workcell)
        self.clock = clock
        self._offset = 0.0  # session time - simulation time

    @property
    def q(self):
        return self.sim.q

    def connect(self) -> None:
        self.sim.connect()
        self._offset = self.clock() - self.sim.time

    def _catch_up(self) -> None:
        self.sim.advance_to(max(self.sim.time, self.clock() - self._offset))

    def observe(self) -> RobotObservation:
        self._catch_up()
        obs = self.sim.observe()
        events = tuple(replace(e, time=e.time + self._offset) for e in obs.events)
        return replace(obs, time=obs.time + self._offset, events=events)

    def send(self, command: Command) -> None:
        self._catch_up()
        self.sim.send(command)

    def disconnect(self) -> None:
        self.sim.disconnect()
