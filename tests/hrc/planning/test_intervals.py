import math

import pytest

from forehand.hrc.planning.intervals import free_windows


def test_free_windows_are_exact_start_windows():
    """The complement of the busy intervals, shortened by the service time, on a worked case."""
    busy = [(5.0, 6.0), (2.0, 3.0), (3.5, 4.0), (-1.0, 0.5), (9.0, 12.0)]
    # Clipped to [0, 10] and sorted: (0, 0.5) (2, 3) (3.5, 4) (5, 6) (9, 10).
    # Free gaps with s = 1: (0.5, 2) -> [0.5, 1]; (3, 3.5) shorter than s -> dropped;
    # (4, 5) -> [4, 4] (just fits); (6, 9) -> [6, 8]; after the horizon (10, inf) -> [10, inf).
    windows = free_windows(busy, 0.0, 10.0, service_time=1.0)
    assert windows == [(0.5, 1.0), (4.0, 4.0), (6.0, 8.0), (10.0, math.inf)]
    # No service time: the gaps themselves; nothing busy: one window open to +inf.
    assert free_windows([(2.0, 3.0)], 0.0, 10.0) == [(0.0, 2.0), (3.0, math.inf)]
    assert free_windows([], 1.5, 10.0, 2.0) == [(1.5, math.inf)]
    with pytest.raises(ValueError, match="service_time"):
        free_windows([], 0.0, 1.0, -1.0)
