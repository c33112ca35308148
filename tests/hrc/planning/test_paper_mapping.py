import numpy as np
import pytest
from planning_cases import OFFSETS, T0

from forehand.forecasting.forecast import HandForecast
from forehand.hrc.planning.paper_mapping import paper_durations, paper_instance, paper_regions


def test_paper_mapping_reproduces_the_reference():
    """Regions, 40 px squares, [0, 5000] / [5000, 20000] windows and pixel distances as specified."""
    np.testing.assert_array_equal(
        paper_regions(),
        [[0, 100, 80, 200], [80, 100, 160, 200], [160, 100, 240, 200], [240, 100, 320, 200]],
    )
    pixels = np.zeros((2, 5, 2))
    pixels[0, 0] = (40, 150)  # key 0: region 0
    pixels[1, 1] = (160, 150)  # key 1: square x 140..180 overlaps regions 1 and 2
    # key 2: both hands (0, 0) = no hand -> all free
    pixels[0, 3] = (100, 219)  # key 3: square y 199..239 overlaps region 1 by 1 px
    pixels[1, 4] = (60, 220)  # key 4: square y 200..240 only touches the regions: free
    forecast = HandForecast(T0, OFFSETS, pixels, np.full((2, 5), 0.1), 0.5, (320, 320))
    instance = paper_instance(forecast)
    occupied = {0: {1}, 1: {2, 3}, 2: set(), 3: {2}, 4: set()}
    for k, cycle in enumerate(instance.cycles):
        assert cycle.nodes == (0, 1, 2, 3, 4)
        assert cycle.windows[0] == ((0.0, 20000.0),)
        for node, windows in zip(cycle.nodes[1:], cycle.windows[1:]):
            expected = (5000.0, 20000.0) if node in occupied[k] else (0.0, 5000.0)
            assert windows == (expected,), (k, node)
    # Depot (160, 80), centres (40 + 80 r, 150): floor(hypot(120, 70)) = 138, hypot(40, 70) -> 80.
    d = paper_durations()
    assert d[0, 1] == d[0, 4] == 138 and d[0, 2] == d[0, 3] == 80
    assert d[1, 2] == 80 and d[1, 4] == 240
    np.testing.assert_array_equal(instance.durations, d)
    variant = paper_instance(forecast, visited=(2,))
    assert all(c.nodes == (0, 1, 3, 4) for c in variant.cycles)
    with pytest.raises(ValueError, match="640"):
        paper_instance(HandForecast(T0, OFFSETS, pixels, np.ones((2, 5)), 0.5, (480, 640)))
