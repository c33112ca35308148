import numpy as np
from planning_cases import FAR, forecast_of, piece

from forehand.hrc.planning.tracks import anchor_to_observed, hand_points_m


def test_pixels_back_project_to_table_points(cell, camera):
    """hand_points_m recovers the table points the pixels were projected from."""
    forecast = forecast_of(camera, piece(cell, 1), FAR)
    points = hand_points_m(forecast, camera)
    np.testing.assert_allclose(points[0], np.tile(piece(cell, 1), (5, 1)), atol=1e-9)
    np.testing.assert_allclose(points[1], np.tile(FAR, (5, 1)), atol=1e-9)
    metres = forecast.with_table_positions(np.ones((2, 5, 2)))
    np.testing.assert_allclose(hand_points_m(metres, camera), 1.0)


def test_anchoring_moves_each_seen_hand_onto_its_observed_position(cell, camera):
    """Every key point of a seen hand shifts by (observed - p3); an unseen hand, or one whose
    p3 is unlikely, keeps the forecast."""
    left = np.array([[0.1, -0.2], [0.12, -0.15], [0.15, -0.1], [0.18, -0.05], [0.2, 0.0]])
    forecast = forecast_of(camera, left, FAR)
    observed = np.array([[0.0, -0.3, 0.03], [np.nan] * 3])
    shifted = hand_points_m(anchor_to_observed(forecast, observed, camera), camera)
    np.testing.assert_allclose(shifted[0], left + np.array([-0.1, -0.1]), atol=1e-9)
    np.testing.assert_allclose(shifted[1], np.tile(FAR, (5, 1)), atol=1e-9)
    unlikely = forecast_of(camera, left, FAR, existence=(0.2, 1.0))
    kept = hand_points_m(anchor_to_observed(unlikely, observed, camera), camera)
    np.testing.assert_allclose(kept[0], left, atol=1e-9)
