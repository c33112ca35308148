"""Worker.future goes on with its last copy while nothing departed from it: exactly a new
copy's future, frame for frame, whatever the arm and the inspections did."""

import numpy as np

from forehand.hrc.cell.layouts import LayoutFamily, make_layout
from forehand.hrc.sim.worker import JobBoard, PersonConfig, Worker, draw_person

WORKCELL = make_layout(2, LayoutFamily(kinds=("row",), workpieces=(6, 6)))


def test_a_reused_future_is_bit_for_bit_a_new_copys_future():
    # An arm over two of the workpieces for a while (the person holds off, then makes room),
    # and every release inspected 1.5 s later: both must end a reuse, nothing else may.
    pieces = np.array([[*w.position, 0.12] for w in WORKCELL.workpieces[:2]])
    near = (pieces, pieces + [0, 0, 0.01], np.full(len(pieces), 0.03))
    config = PersonConfig(compliance=1.0, arm_patience=2.0)
    board = JobBoard(3)
    worker = Worker(WORKCELL, draw_person(4, WORKCELL, config), board, config, seed=4)
    reused = fresh = 0
    for frame in range(1, 30 * 60):
        arm = (lambda: near) if 300 <= frame < 900 else None
        worker.advance_to(frame, arm)
        for piece in board.pending():
            if frame / 30 - board.released_at(piece) >= 1.5:
                board.inspected(piece, frame / 30)
        if frame % 7 == 0 or frame % 30 == 0:
            expected = worker._clone()._run_on(8.0)
            last = worker._future
            points, frames = worker.future(8.0)
            if last is not None and worker._future is last:
                reused += 1
            else:
                fresh += 1
            assert points.shape == expected[0].shape == (240, 2, 3)
            assert points.tobytes() == expected[0].tobytes()  # NaN rows and all
            np.testing.assert_array_equal(frames, expected[1])
    assert worker.arm_effects > 0 and board.inspections
    assert reused > fresh > 5  # most calls went on; the arm and the inspections ended some
