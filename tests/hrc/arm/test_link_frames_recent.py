"""link_frames remembers the last few single poses: the same frames as computing them, and a
caller's copy of its own (writing to one changes no later answer)."""

import numpy as np

from forehand.hrc.arm import ur10e
from forehand.hrc.arm.ur10e import base_transform, forward_kinematics, link_frames
from forehand.hrc.cell.workcell import Workcell


def test_a_remembered_pose_gives_the_computed_frames_and_a_copy_of_its_own():
    base = base_transform(Workcell().robot)
    rng = np.random.default_rng(3)
    poses = rng.uniform(-3, 3, (6, 6))
    for q in list(poses) + list(poses[::-1]):  # the second half: remembered or recomputed
        for b in (None, base):
            expected = ur10e._link_frames(q, b)
            got = link_frames(q, b)
            assert got.tobytes() == expected.tobytes()
            got[:] = np.nan  # the caller's own copy
            assert link_frames(q, b).tobytes() == expected.tobytes()
            assert forward_kinematics(q, b).tobytes() == expected[-1].tobytes()
    batch = link_frames(poses, base)
    assert batch.shape == (6, 7, 4, 4)
    assert batch.tobytes() == ur10e._link_frames(poses, base).tobytes()
