"""Robot travel times between the workcell's poses, as the sequencer's duration matrix.

Node 0 is the home pose, node ``i`` the inspection pose of workpiece ``i - 1``. Entry ``(i, j)``
is the movej time from pose ``i`` to pose ``j`` plus the service time of ``i`` (the convention of
:class:`forehand.sequencing.problem.ProblemData`: the matrix includes the origin's service;
home has none), so it plugs into ``ProblemData`` and ``DynamicInstance`` as ``durations``.
"""

from __future__ import annotations

import numpy as np

from forehand.hrc.arm.ik import inspection_joints
from forehand.hrc.arm.motion import movej
from forehand.hrc.cell.workcell import Workcell


def robot_poses(workcell: Workcell) -> np.ndarray:
    """(n + 1, 6) joint poses: home, then each workpiece's inspection pose."""
    home = np.asarray(workcell.robot.home_joints, dtype=np.float64)
    return np.vstack([home, inspection_joints(workcell)])


def service_times(workcell: Workcell) -> np.ndarray:
    """(n + 1,) seconds spent at each node; 0 at home."""
    return np.array([0.0] + [w.service_time for w in workcell.workpieces])


def travel_time_matrix(workcell: Workcell, include_service: bool = True) -> np.ndarray:
    """(n + 1, n + 1) seconds: movej between the nodes' poses (+ the origin's service time)."""
    poses = robot_poses(workcell)
    robot = workcell.robot
    n = len(poses)
    durations = np.zeros((n, n))
    for i in range(n):
        for j in range(i + 1, n):
            t = movej(poses[i], poses[j], robot.speed, robot.acceleration).duration
            durations[i, j] = durations[j, i] = t
    if include_service:
        durations += service_times(workcell)[:, None]
        np.fill_diagonal(durations, 0.0)
    return durations
