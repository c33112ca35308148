import math
from dataclasses import replace

import numpy as np
import pytest

from forehand.forecasting.forecast import HandForecast
from forehand.hrc.planning.occupancy import (
    OccupancyConfig,
    dynamic_instance,
    free_windows,
    hand_points_m,
    occupancy_intervals,
    paper_durations,
    paper_instance,
    paper_regions,
)
from forehand.hrc.arm.travel import service_times, travel_time_matrix
from forehand.hrc.cell.workcell import Workcell
from forehand.sequencing.dynamic_vns import solve_dynamic
from forehand.sequencing.plan import evaluate

T0 = 100.0
# p3, p2, p1, p at 1, 16, 31, 46 frames (30 fps) after t0; contact at 2.0 s.
OFFSETS = np.array([1, 16, 31, 46, 60]) / 30.0
FAR = (0.0, -0.35)  # 0.33 m from the footprints of workpieces 1 and 2, farther from 0 and 3


@pytest.fixture(scope="module")
def cell() -> Workcell:
    """The default cell: workpieces at x = -0.45, -0.15, 0.15, 0.45 (8 cm squares), y = 0."""
    return Workcell()


@pytest.fixture(scope="module")
def camera(cell):
    return cell.make_camera()


def forecast_of(camera, left, right, existence=(1.0, 1.0), offsets=OFFSETS, t0=T0):
    """A forecast whose pixels are the projections of table points (5 per hand, metres)."""
    world = np.zeros((2, 5, 3))
    world[0, :, :2] = np.broadcast_to(np.asarray(left, dtype=float), (5, 2))
    world[1, :, :2] = np.broadcast_to(np.asarray(right, dtype=float), (5, 2))
    pixels = camera.project(world)
    exist = np.empty((2, 5))
    exist[0], exist[1] = existence
    return HandForecast(
        t0=t0,
        key_offsets=np.asarray(offsets, dtype=float),
        positions_px=pixels,
        existence=exist,
        contact_probability=0.9,
        frame_size=camera.size,
    )


def piece(cell, i):
    return cell.workpieces[i].position


def test_pixels_back_project_to_table_points(cell, camera):
    """hand_points_m recovers the table points the pixels were projected from."""
    forecast = forecast_of(camera, piece(cell, 1), FAR)
    points = hand_points_m(forecast, camera)
    np.testing.assert_allclose(points[0], np.tile(piece(cell, 1), (5, 1)), atol=1e-9)
    np.testing.assert_allclose(points[1], np.tile(FAR, (5, 1)), atol=1e-9)
    metres = forecast.with_table_positions(np.ones((2, 5, 2)))
    np.testing.assert_allclose(hand_points_m(metres, camera), 1.0)


def test_parked_hand_busies_its_workpiece_for_the_whole_forecast(cell, camera):
    """A hand on workpiece 1 at every key time makes it busy from p3 to contact + hold only."""
    # neighbours 0.26 m away stay out of reach; nothing is assumed after the contact's hold
    config = OccupancyConfig(uncertainty_growth=0.0, persist_seconds=0.0)
    forecast = forecast_of(camera, piece(cell, 1), FAR, existence=(1.0, 0.0))
    busy = occupancy_intervals(forecast, cell, camera, config)
    start = T0 + OFFSETS[0] - config.time_margin
    end = T0 + OFFSETS[-1] + config.hold_after_contact + config.time_margin
    assert len(busy) == 4
    assert busy[1] == [pytest.approx((start, end))]
    assert busy[0] == busy[2] == busy[3] == []


def test_hand_reaching_at_contact_busies_from_then_on(cell, camera):
    """A hand that moves onto workpiece 2 only at the contact key time busies it from its approach."""
    right = np.tile([0.15, -0.38], (5, 1))
    right[4] = piece(cell, 2)
    forecast = forecast_of(camera, FAR, right, existence=(0.0, 1.0))
    config = OccupancyConfig(persist_seconds=0.0, uncertainty_growth=0.05, max_growth=1.0)
    busy = occupancy_intervals(forecast, cell, camera, config)
    # On the segment p -> c (u = 0..1 along it, y from -0.38 to 0) the hand's distance to the
    # footprint edge y = -0.04 is 0.34 - 0.38 u and the radius 0.15 + 0.05 t; the first t where
    # the distance is within the radius (about 1.66 s) is found on a fine grid.
    t_p, t_c = OFFSETS[3], OFFSETS[4]
    u = np.linspace(0, 1, 100001)
    t = t_p + u * (t_c - t_p)
    first = t[np.argmax(0.34 - 0.38 * u <= 0.15 + 0.05 * t)]
    assert t_p < first < t_c
    assert len(busy[2]) == 1
    a, b = busy[2][0]
    assert a == pytest.approx(T0 + first - config.time_margin, abs=0.02)
    assert b == pytest.approx(T0 + t_c + config.hold_after_contact + config.time_margin)
    assert busy[0] == []
    # Workpieces 1 and 3 lie 0.26 m from the contact point: reached once the radius
    # 0.15 + 0.05 t has grown to 0.26 m, at t = 2.2 s, during the hold.
    assert busy[1] == busy[3]
    assert busy[1] == [
        pytest.approx((T0 + 2.2 - config.time_margin, b), abs=config.sample_interval + 1e-9)
    ]


def test_existence_below_threshold_is_ignored(cell, camera):
    """Key points less likely than the threshold occupy nothing; likelier ones do."""
    forecast = forecast_of(camera, piece(cell, 1), piece(cell, 2), existence=(0.49, 0.5))
    busy = occupancy_intervals(forecast, cell, camera, OccupancyConfig(uncertainty_growth=0.0))
    assert busy[1] == []
    assert len(busy[2]) == 1
    strict = OccupancyConfig(uncertainty_growth=0.0, probability_threshold=0.9)
    assert all(b == [] for b in occupancy_intervals(forecast, cell, camera, strict))


def test_uncertainty_growth_widens_later_intervals(cell, camera):
    """The same pass over a workpiece gives a longer busy interval later in the forecast."""
    right = np.tile([0.15, -0.35], (5, 1))
    right[1] = right[3] = piece(cell, 2)  # on it at p2 and p, away at p3, p1 and c
    offsets = np.array([0.0, 0.5, 1.0, 1.5, 2.0])
    forecast = forecast_of(camera, FAR, right, existence=(0.0, 1.0), offsets=offsets)

    def widths(growth):
        config = OccupancyConfig(uncertainty_growth=growth, time_margin=0.1)
        busy = occupancy_intervals(forecast, cell, camera, config)[2]
        assert len(busy) == 2
        return [b - a for a, b in busy]

    flat = widths(0.0)
    assert flat[0] == pytest.approx(flat[1], abs=0.02)
    grown = widths(0.05)
    assert grown[1] > grown[0] + 0.05
    assert grown[0] > flat[0] and grown[1] > flat[1]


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


def test_solved_plan_never_serves_a_busy_workpiece(cell, camera):
    """solve_dynamic's plan starts workpiece 1's service only after its busy interval."""
    forecast = forecast_of(camera, piece(cell, 1), FAR, existence=(1.0, 0.0))
    config = OccupancyConfig(uncertainty_growth=0.0)
    now = T0 + 0.2
    instance = dynamic_instance(forecast, cell, camera, now, config)
    assert instance.num_cycles == 5
    service = service_times(cell)
    result = solve_dynamic(instance, seed=3)
    assert result.feasible
    for k, cycle_plan in enumerate(result.cycles):
        busy = occupancy_intervals(forecast, cell, camera, config, last_key=k)
        plan = evaluate(instance.cycle_problem(k), cycle_plan.result.tour)
        assert plan.feasible
        for stop, node in enumerate(cycle_plan.tour, start=1):
            t = now + plan.start[stop]
            for a, b in busy[node - 1]:
                # Windows are closed, so the service may end or begin exactly at a boundary.
                assert t + service[node] <= a + 1e-9 or t >= b - 1e-9, (k, node, t, (a, b))
    final = dict(
        zip(
            result.cycles[-1].tour,
            evaluate(instance.cycle_problem(4), result.cycles[-1].result.tour).start[1:],
        )
    )
    assert now + final[2] >= occupancy_intervals(forecast, cell, camera, config)[1][0][1]


def test_instance_nodes_windows_and_robot_position(cell, camera):
    """Visited and current workpieces leave every cycle; node 0 departs from where the robot is."""
    forecast = forecast_of(camera, piece(cell, 1), FAR, existence=(1.0, 0.0))
    config = OccupancyConfig(uncertainty_growth=0.0, horizon=2.0, persist_seconds=0.0)
    full = travel_time_matrix(cell)
    instance = dynamic_instance(forecast, cell, camera, T0, config, visited=(4,), robot_node=1)
    bare = travel_time_matrix(cell, include_service=False)
    np.testing.assert_allclose(instance.durations[0, 1:], bare[1, 1:] * (np.arange(1, 5) != 1))
    np.testing.assert_allclose(instance.durations[1:, :], full[1:, :])
    for cycle in instance.cycles:
        assert cycle.nodes == (0, 2, 3)
        assert cycle.windows[0] == ((0.0, math.inf),)
        assert cycle.windows[2] == ((0.0, math.inf),)  # workpiece 2 stays free
    # Cycle 0 knows only p3 (busy 0.03 +- 0.3 s); the last cycle finds workpiece 1 busy to the
    # end of the 2 s horizon, so it keeps one window after it.
    [(a, b)] = cycle_windows(instance, 0, 2)
    assert a == pytest.approx(OFFSETS[0] + 0.3) and b == math.inf
    assert cycle_windows(instance, 4, 2) == [(2.0, math.inf)]
    with pytest.raises(ValueError, match="visited"):
        dynamic_instance(forecast, cell, camera, T0, config, visited=(5,))


def cycle_windows(instance, k, node):
    cycle = instance.cycles[k]
    return list(cycle.windows[cycle.nodes.index(node)])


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


def test_nan_hand_point_is_skipped_with_a_warning(cell, camera):
    """A NaN key point is unknown: skipped with a warning, the track bridges over it."""
    config = OccupancyConfig(uncertainty_growth=0.0)
    clean = forecast_of(camera, piece(cell, 1), FAR, existence=(1.0, 0.0))
    pixels = clean.positions_px.copy()
    pixels[0, 2] = np.nan
    broken = HandForecast(T0, OFFSETS, pixels, clean.existence, 0.9, camera.size)
    with pytest.warns(RuntimeWarning, match="left hand at key 2"):
        busy = occupancy_intervals(broken, cell, camera, config)
    assert busy == occupancy_intervals(clean, cell, camera, config)


def test_bad_inputs_name_the_problem(cell, camera):
    """A frame size other than the camera's names both sizes; bad settings name the field."""
    forecast = forecast_of(camera, piece(cell, 1), FAR)
    other = HandForecast(T0, OFFSETS, forecast.positions_px, forecast.existence, 0.9, (320, 320))
    with pytest.raises(ValueError, match=r"\(320, 320\).*\(240, 320\)"):
        occupancy_intervals(other, cell, camera)
    for field, value in [
        ("safety_radius", -0.1),
        ("probability_threshold", 1.5),
        ("horizon", 0.0),
        ("time_margin", math.nan),
    ]:
        with pytest.raises(ValueError, match=field):
            OccupancyConfig(**{field: value})


def test_long_gap_before_a_contact_is_a_wait_then_a_reach(cell, camera):
    """A contact 6 s ahead: the hand waits at its last key point and reaches in the last
    ``max_move_seconds``, instead of creeping across the table for the whole gap."""
    offsets = np.array([1, 16, 31, 46, 46 + 30 * 4.5]) / 30.0  # contact 6.03 s ahead
    left = [FAR] * 4 + [piece(cell, 1)]
    config = OccupancyConfig(
        uncertainty_growth=0.0, hold_after_contact=0.0, time_margin=0.0, persist_seconds=0.0
    )
    busy = occupancy_intervals(forecast_of(camera, left, FAR, (1.0, 0.0), offsets), cell,
                               camera, config)  # fmt: skip
    ((start, end),) = busy[1]
    contact = T0 + offsets[4]
    assert end == pytest.approx(contact, abs=1e-6)
    assert contact - config.max_move_seconds < start < contact  # only in the final reach
    creeping = replace(config, max_move_seconds=10.0)  # the old straight-line creep
    busy = occupancy_intervals(forecast_of(camera, left, FAR, (1.0, 0.0), offsets), cell,
                               camera, creeping)  # fmt: skip
    assert busy[1][0][0] < start - 1.0
    with pytest.raises(ValueError, match="max_move_seconds"):
        OccupancyConfig(max_move_seconds=0.0)


def test_anchoring_moves_each_seen_hand_onto_its_observed_position(cell, camera):
    """Every key point of a seen hand shifts by (observed - p3); an unseen hand, or one whose
    p3 is unlikely, keeps the forecast."""
    from forehand.hrc.planning.occupancy import anchor_to_observed

    left = np.array([[0.1, -0.2], [0.12, -0.15], [0.15, -0.1], [0.18, -0.05], [0.2, 0.0]])
    forecast = forecast_of(camera, left, FAR)
    observed = np.array([[0.0, -0.3, 0.03], [np.nan] * 3])
    shifted = hand_points_m(anchor_to_observed(forecast, observed, camera), camera)
    np.testing.assert_allclose(shifted[0], left + np.array([-0.1, -0.1]), atol=1e-9)
    np.testing.assert_allclose(shifted[1], np.tile(FAR, (5, 1)), atol=1e-9)
    unlikely = forecast_of(camera, left, FAR, existence=(0.2, 1.0))
    kept = hand_points_m(anchor_to_observed(unlikely, observed, camera), camera)
    np.testing.assert_allclose(kept[0], left, atol=1e-9)
