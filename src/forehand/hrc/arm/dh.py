"""Universal Robots' published DH parameters of the UR10e (metres, radians), the one copy.

Standard (distal) DH: joint ``i`` contributes ``Rz(q_i) Tz(d_i) Tx(a_i) Rx(alpha_i)``. The
kinematics (:mod:`forehand.hrc.arm.ur10e`), the MuJoCo model (:mod:`forehand.hrc.sim.scene`)
and the workcell's reach check (:mod:`forehand.hrc.cell.workcell`) all read them from here.
Plain tuples and no imports, so the workcell can use them without pulling in the arm's code.
"""

from __future__ import annotations

import math

UR10E_A: tuple[float, ...] = (0.0, -0.6127, -0.57155, 0.0, 0.0, 0.0)
UR10E_D: tuple[float, ...] = (0.1807, 0.0, 0.0, 0.17415, 0.11985, 0.11655)
UR10E_ALPHA: tuple[float, ...] = (math.pi / 2, 0.0, 0.0, math.pi / 2, -math.pi / 2, 0.0)
UR10E_SHOULDER_HEIGHT = UR10E_D[0]  # d1: the shoulder axis above the base
