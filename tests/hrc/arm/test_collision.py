import math

import numpy as np
import pytest

from forehand.hrc.arm.collision import (
    CollisionError,
    arm_clears_table,
    check_trajectory,
    table_margins,
)
from forehand.hrc.arm.motion import movej, timeline
from forehand.hrc.arm.travel import robot_poses
from forehand.hrc.arm.ur10e import VELOCITY_LIMITS
from forehand.hrc.cell.workcell import Workcell

# Pan turned towards the table, upper arm 45 deg below horizontal: the elbow is under the top.
# Pan 0 faces the table (the base is turned by +pi/2); the upper arm then points down into it.
THROUGH_TABLE = np.array([0.0, math.pi / 4, 0.0, -math.pi / 2, -math.pi / 2, 0.0])


@pytest.fixture(scope="module")
def cell() -> Workcell:
    return Workcell()


def test_home_and_inspection_poses_clear(cell):
    """The home pose and every inspection pose of the default cell clear the table."""
    poses = robot_poses(cell)
    assert arm_clears_table(poses[0], cell) is True
    assert arm_clears_table(poses, cell).tolist() == [True] * len(poses)


def test_upper_arm_through_table_collides(cell):
    """A pose with the upper arm pointing down through the table does not clear it."""
    assert arm_clears_table(THROUGH_TABLE, cell) is False
    margins = table_margins(THROUGH_TABLE, cell)
    assert margins[0] < 0  # the upper arm


def test_below_edge_outside_table_is_allowed(cell):
    """Links beyond the table's edge may go below the table top."""
    pose = THROUGH_TABLE.copy()
    pose[0] = math.pi  # the same arm turned away from the table
    assert np.all(np.isinf(table_margins(pose, cell)))
    assert arm_clears_table(pose, cell) is True


def test_clearance_threshold(cell):
    """The flange capsule touches the limit exactly at clearance + radius above the top."""
    q = robot_poses(cell)[1]
    low = table_margins(q, cell, clearance=0.0).min()
    assert arm_clears_table(q, cell, clearance=low - 1e-6)
    assert not arm_clears_table(q, cell, clearance=low + 1e-6)


def test_all_planned_motions_clear_and_respect_speed_limits(cell):
    """Moves between every pair of home and inspection poses stay above the table and under
    every joint's velocity limit, sampled every 5 ms."""
    poses = robot_poses(cell)
    robot = cell.robot
    for i, qi in enumerate(poses):
        for j, qj in enumerate(poses):
            if i == j:
                continue
            traj = movej(qi, qj, robot.speed, robot.acceleration)
            check_trajectory(traj, cell, dt=0.005)
            t, _ = traj.sample(0.005)
            assert np.all(
                np.abs(traj.velocity(t)) <= np.minimum(robot.speed, VELOCITY_LIMITS) + 1e-9
            )
    plan = timeline(poses[0], [(q, 2.0) for q in poses[[1, 3, 2, 4]]])
    check_trajectory(plan, cell, dt=0.01)


def test_check_trajectory_names_time_and_link(cell):
    """A move into the table raises CollisionError naming the time and the link."""
    traj = movej(robot_poses(cell)[2], THROUGH_TABLE)
    with pytest.raises(
        CollisionError, match=r"t = \d+\.\d{3} s: (upper_arm|forearm|wrist_\d) is \d+ mm too low"
    ):
        check_trajectory(traj, cell)
