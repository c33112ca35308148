"""Tests of the person's hand behaviour generator."""

import numpy as np
import pytest

from forehand.hrc.cell.workcell import Workcell
from forehand.hrc.sim.people import (
    PeopleConfig,
    fitts_seconds,
    generate_episode,
    minimum_jerk,
    reach,
)

SEEDS = range(12)


@pytest.fixture(scope="module")
def workcell() -> Workcell:
    return Workcell()


@pytest.fixture(scope="module")
def episodes(workcell):
    return [generate_episode(workcell, duration_s=20.0, rng=seed) for seed in SEEDS]


def _inside(workcell, points, margin, height):
    """(..., n) bool: points within footprint + margin and below top + height."""
    out = []
    for piece in workcell.workpieces:
        x0, y0, x1, y1 = piece.footprint()
        x, y, z = points[..., 0], points[..., 1], points[..., 2]
        out.append(
            (x >= x0 - margin) & (x <= x1 + margin) & (y >= y0 - margin) & (y <= y1 + margin)
            & (z <= piece.height + height)
        )  # fmt: skip
    return np.stack(out, axis=-1)


def test_config_errors_name_the_field():
    """Invalid settings raise ValueError naming the field."""
    with pytest.raises(ValueError, match="hold_seconds"):
        PeopleConfig(hold_seconds=(2.0, 1.0))
    with pytest.raises(ValueError, match="leave_probability"):
        PeopleConfig(leave_probability=1.5)
    with pytest.raises(ValueError, match="contact_margin"):
        PeopleConfig(contact_margin=0.1, occupancy_margin=0.05)
    with pytest.raises(ValueError, match="jitter"):
        PeopleConfig(jitter=-1.0)


def test_seeded_determinism(workcell):
    """The same seed gives the same episode; another seed a different one."""
    a = generate_episode(workcell, duration_s=10.0, rng=3)
    b = generate_episode(workcell, duration_s=10.0, rng=np.random.default_rng(3))
    c = generate_episode(workcell, duration_s=10.0, rng=4)
    assert np.array_equal(a.positions, b.positions) and np.array_equal(a.yaw, b.yaw)
    assert np.array_equal(a.present, b.present) and a.contacts == b.contacts
    assert not np.array_equal(a.positions, c.positions)


def test_shapes_and_sides(workcell, episodes):
    """Arrays have the documented shapes; the left hand rests at -x, the right at +x."""
    for episode in episodes:
        t = 600
        assert episode.positions.shape == (t, 2, 3) and episode.present.shape == (t, 2)
        assert episode.yaw.shape == (t, 2) and episode.occupancy.shape == (t, 4)
        assert np.isfinite(episode.positions).all()
        for hand, sign in ((0, -1), (1, 1)):
            if episode.present[0, hand]:
                assert np.sign(episode.positions[0, hand, 0]) == sign
                assert abs(episode.positions[0, hand, 1] - (-0.35)) < 0.1


def test_contacts_happen_where_the_palm_is_at_a_workpiece(workcell, episodes):
    """At each contact frame the palm is present, over the footprint and low."""
    config = PeopleConfig()
    total = 0
    for episode in episodes:
        for contact in episode.contacts:
            palm = episode.positions[contact.frame, contact.hand]
            assert episode.present[contact.frame, contact.hand]
            at = _inside(workcell, palm, config.contact_margin, config.contact_height)
            assert at[contact.workpiece]
            assert episode.occupancy[contact.frame, contact.workpiece]
            total += 1
        frames = [c.frame for c in episode.contacts]
        assert frames == sorted(frames)
    assert total > 5 * len(episodes)  # people do work: several contacts per 20 s


def test_contacts_are_first_frames_of_visits(workcell, episodes):
    """The frame before a contact the hand was not yet touching that workpiece."""
    config = PeopleConfig()
    for episode in episodes:
        for contact in episode.contacts:
            if contact.frame == 0:
                continue
            before = episode.positions[contact.frame - 1, contact.hand]
            touching = _inside(workcell, before, config.contact_margin, config.contact_height)
            occupied = episode.hand_occupancy[contact.frame - 1, contact.hand, contact.workpiece]
            assert not (touching[contact.workpiece] and occupied)


def test_occupancy_matches_positions(workcell, episodes):
    """occupancy is a present hand within the grown footprint and below the height limit."""
    config = PeopleConfig()
    for episode in episodes:
        inside = _inside(workcell, episode.positions, config.occupancy_margin,
                         config.occupancy_height) & episode.present[..., None]  # fmt: skip
        assert np.array_equal(inside.any(axis=1), episode.occupancy)


def test_hands_never_both_on_one_workpiece(workcell, episodes):
    """No frame has both hands in one workpiece's occupancy region."""
    config = PeopleConfig()
    for episode in episodes:
        inside = _inside(workcell, episode.positions, config.occupancy_margin,
                         config.occupancy_height) & episode.present[..., None]  # fmt: skip
        assert not inside.all(axis=1).any()


def test_minimum_jerk_endpoints_and_zero_velocity():
    """A reach starts and ends exactly at its endpoints with zero velocity (and no lift)."""
    start, goal = np.array([0.2, -0.35, 0.03]), np.array([-0.15, 0.01, 0.07])
    ends = reach(start, goal, np.array([0.0, 1.0]), lift=0.06)
    assert np.array_equal(ends[0], start) and np.array_equal(ends[1], goal)
    h = 1e-6
    for s in (0.0, 1.0 - h):
        a, b = reach(start, goal, np.array([s, s + h]), lift=0.06)
        assert np.linalg.norm(b - a) / h < 1e-4
    middle = reach(start, goal, np.array([0.5]), lift=0.06)[0]
    assert middle[2] == pytest.approx((start[2] + goal[2]) / 2 + 0.06)
    assert minimum_jerk(np.array([0.5]))[0] == pytest.approx(0.5)


def test_reach_durations_follow_fitts_law():
    """Farther targets take longer; the clipped law stays in the human 0.5-1.5 s range."""
    config = PeopleConfig()
    times = [fitts_seconds(d, 0.08, config) for d in (0.05, 0.2, 0.5, 1.0)]
    assert times == sorted(times)
    assert all(config.reach_seconds[0] <= t <= config.reach_seconds[1] for t in times[1:])


def test_withdrawn_hands_are_outside_the_camera(workcell):
    """A withdrawn hand lies beyond the table's -y edge and projects outside the image."""
    config = PeopleConfig(leave_probability=0.5, rest_probability=0.1, move_probability=0.1)
    camera = workcell.make_camera()
    withdrawn = 0
    for seed in range(4):
        episode = generate_episode(workcell, config, duration_s=20.0, rng=seed)
        away = ~episode.present
        points = episode.positions[away]
        withdrawn += len(points)
        assert (points[:, 1] < -workcell.table.width / 2).all()
        assert not camera.in_image(camera.project(points)).any()
    assert withdrawn > 0


def test_a_hand_can_be_absent_all_episode(workcell):
    """With absent_probability 1 no hand is present and nothing is touched."""
    episode = generate_episode(workcell, PeopleConfig(absent_probability=1.0), 5.0, rng=0)
    assert not episode.present.any() and not episode.contacts and not episode.occupancy.any()
