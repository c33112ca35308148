"""HandForecast: key times and layout from the model's 21 outputs."""

import numpy as np
import pytest

from forehand.forecasting.forecast import HandForecast


def _outputs():
    regression = np.arange(21, dtype=float) * 10.0
    regression[20] = 60.0  # contact 60 frames after pre_45
    existence = np.linspace(0.0, 1.0, 21)
    return regression, existence


def test_key_offsets_follow_the_fhp_frame_offsets():
    """p3, p2, p1, p are 1, 16, 31, 46 frames after t0; c is 1 + delay frames."""
    forecast = HandForecast.from_outputs(*_outputs(), t0=2.0, frame_size=(96, 128))
    np.testing.assert_allclose(forecast.key_offsets, np.array([1, 16, 31, 46, 61]) / 30.0)
    np.testing.assert_allclose(forecast.key_times, 2.0 + np.array([1, 16, 31, 46, 61]) / 30.0)


def test_positions_are_hand_major():
    """positions_px[hand, key] is (x, y) from entries 4k + 2h, 4k + 2h + 1."""
    regression, existence = _outputs()
    forecast = HandForecast.from_outputs(regression, existence, t0=0.0, frame_size=(96, 128))
    assert forecast.positions_px.shape == (2, 5, 2)
    np.testing.assert_allclose(forecast.positions_px[1, 2], regression[[10, 11]])  # right, p1
    assert forecast.existence[1, 2] == pytest.approx(existence[[10, 11]].mean())
    assert forecast.contact_probability == pytest.approx(1.0)


def test_contact_before_pre_frame_is_clamped():
    """A predicted delay under 45 frames is clamped: contact never precedes p."""
    regression, existence = _outputs()
    regression[20] = 10.0
    forecast = HandForecast.from_outputs(regression, existence, t0=0.0, frame_size=(96, 128))
    assert forecast.key_offsets[4] == pytest.approx(46 / 30.0)


def test_table_positions_must_match_the_layout():
    """with_table_positions checks the (2, 5, 2) shape."""
    forecast = HandForecast.from_outputs(*_outputs(), t0=0.0, frame_size=(96, 128))
    assert forecast.with_table_positions(np.zeros((2, 5, 2))).positions_m is not None
    with pytest.raises(ValueError, match="shape"):
        forecast.with_table_positions(np.zeros((5, 2)))


def test_workpiece_occupancy_is_validated_and_gives_busy_runs_at_a_risk_level():
    import numpy as np
    import pytest

    from forehand.forecasting.forecast import WorkpieceOccupancy

    p = np.zeros((2, 8))
    p[0, 1:3] = 0.6  # 0.25-0.75 s at 60 %
    p[0, 5] = 0.3
    p[1, 7] = 0.9
    occ = WorkpieceOccupancy(p)
    assert occ.horizon == 2.0
    assert occ.busy_intervals(10.0, 0.5) == [[(10.25, 10.75)], [(11.75, 12.0)]]
    assert occ.busy_intervals(10.0, 0.3) == [[(10.25, 10.75), (11.25, 11.5)], [(11.75, 12.0)]]
    with pytest.raises(ValueError, match="within \\[0, 1\\]"):
        WorkpieceOccupancy(p + 1.0)
    with pytest.raises(ValueError, match="must be \\(workpieces, bins\\)"):
        WorkpieceOccupancy(np.zeros(8))
    with pytest.raises(ValueError, match="bin_seconds must be positive"):
        WorkpieceOccupancy(p, 0.0)


def test_a_forecast_refuses_uncertainty_of_the_wrong_shape_or_occupancy_of_the_wrong_type():
    import numpy as np
    import pytest

    from forehand.forecasting.forecast import HandForecast

    args = dict(t0=0.0, key_offsets=np.arange(5) / 10, positions_px=np.zeros((2, 5, 2)),
                existence=np.ones((2, 5)), contact_probability=1.0, frame_size=(120, 160))
    assert HandForecast(**args, uncertainty_m=np.full((2, 5), 0.02)).uncertainty_m.shape == (2, 5)
    with pytest.raises(ValueError, match="uncertainty_m must be \\(2, 5\\)"):
        HandForecast(**args, uncertainty_m=np.zeros((5, 2)))
    with pytest.raises(ValueError, match="occupancy must be a WorkpieceOccupancy"):
        HandForecast(**args, occupancy=np.zeros((3, 32)))
