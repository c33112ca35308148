"""The pick-to-light cue: which workpiece lights for which hand when, and that it is rendered."""

import dataclasses
import importlib.util
import json

import numpy as np
import pytest

from forehand.hrc.cell.camera import Camera
from forehand.hrc.cell.workcell import Workcell
from forehand.hrc.sim.export import ExportConfig, export_fhp, render_frames
from forehand.hrc.sim.people import (
    CUE_OFF,
    Contact,
    CueConfig,
    HandEpisode,
    cue_lead_frames,
    cue_schedule,
    generate_episode,
)

FPS = 30.0
TWO_SECONDS = CueConfig(lead_seconds=(2.0, 2.0))  # exactly 60 frames of lead


def _episode(num_frames: int, contacts, num_workpieces: int = 4) -> HandEpisode:
    """Both hands withdrawn (out of view) all along; only the contacts matter for the cue."""
    positions = np.zeros((num_frames, 2, 3))
    positions[:, :, 1] = -1.5  # behind the table's -y edge
    positions[:, 0, 0], positions[:, 1, 0] = -0.3, 0.3
    return HandEpisode(
        positions=positions,
        present=np.zeros((num_frames, 2), dtype=bool),
        yaw=np.full((num_frames, 2), np.pi / 2),
        contacts=tuple(sorted(contacts, key=lambda c: (c.frame, c.hand))),
        occupancy=np.zeros((num_frames, num_workpieces), dtype=bool),
        fps=FPS,
    )


def test_schedule_lights_the_contacts_workpiece_for_its_hand_until_the_contact():
    """Contact (100, left, 2) lights piece 2 cyan-for-left on frames 40..99, nothing else."""
    episode = _episode(200, [Contact(100, 0, 2), Contact(170, 1, 0)])
    lit = cue_schedule(episode, TWO_SECONDS)
    assert lit.shape == (200, 4) and lit.dtype == np.int8
    expected = np.full((200, 4), CUE_OFF)
    expected[40:100, 2] = 0
    expected[110:170, 0] = 1
    np.testing.assert_array_equal(lit, expected)


def test_schedule_starts_at_frame_zero_and_the_sooner_contact_wins_an_overlap():
    """A contact under `lead` frames in lights from frame 0; on a piece picked by both hands in
    quick succession, the light shows the next pick's hand."""
    episode = _episode(200, [Contact(30, 1, 3), Contact(100, 0, 1), Contact(130, 1, 1)])
    lit = cue_schedule(episode, TWO_SECONDS)
    np.testing.assert_array_equal(lit[:30, 3], 1)
    assert (lit[30:, 3] == CUE_OFF).all()
    np.testing.assert_array_equal(lit[40:100, 1], 0)  # the left hand picks piece 1 first
    np.testing.assert_array_equal(lit[100:130, 1], 1)  # then the right hand's light
    assert (lit[:40, 1] == CUE_OFF).all() and (lit[130:, 1] == CUE_OFF).all()
    assert (lit[:, [0, 2]] == CUE_OFF).all()


def test_leads_are_drawn_in_range_per_contact_and_reproducibly():
    """Each lead lies in lead_seconds; the same episode always gets the same schedule, another
    seed other leads; nothing depends on the episode's own random streams."""
    episode = generate_episode(Workcell(), duration_s=40.0, rng=5)
    assert len(episode.contacts) >= 5
    config = CueConfig()
    leads = [cue_lead_frames(c, config, FPS) for c in episode.contacts]
    assert all(57 <= lead <= 69 for lead in leads) and len(set(leads)) > 1
    np.testing.assert_array_equal(cue_schedule(episode), cue_schedule(episode, config))
    other = [cue_lead_frames(c, CueConfig(seed=1), FPS) for c in episode.contacts]
    assert other != leads


def test_every_lit_frame_announces_the_next_contact_at_that_workpiece():
    """On a generated episode: a piece lit for hand h at frame t is next touched by hand h,
    within the lead; every contact's piece is lit for its hand the frame before."""
    config = CueConfig()
    for seed in range(3):
        episode = generate_episode(Workcell(), duration_s=30.0, rng=seed)
        lit = cue_schedule(episode, config)
        for t, w in zip(*np.nonzero(lit != CUE_OFF)):
            upcoming = [c for c in episode.contacts if c.workpiece == w and c.frame > t]
            assert upcoming, f"piece {w} lit at frame {t} with no contact to come"
            nxt = min(upcoming, key=lambda c: c.frame)
            assert lit[t, w] == nxt.hand and nxt.frame - t <= cue_lead_frames(nxt, config, FPS)
        for contact in episode.contacts:
            if contact.frame > 0:
                assert lit[contact.frame - 1, contact.workpiece] == contact.hand


def test_cue_off_by_config_lights_nothing():
    episode = _episode(120, [Contact(90, 0, 1)])
    assert (cue_schedule(episode, CueConfig(enabled=False)) == CUE_OFF).all()
    assert ExportConfig().cue.enabled  # on by default in the export


def test_cue_config_validates_and_round_trips_through_the_export_config():
    with pytest.raises(ValueError, match="lead_seconds"):
        CueConfig(lead_seconds=(2.3, 1.9))
    with pytest.raises(ValueError, match="seed"):
        CueConfig(seed=-1)
    config = ExportConfig(cue=CueConfig(lead_seconds=(1.5, 2.5), seed=3))
    again = ExportConfig(**json.loads(json.dumps(config.to_dict())))
    assert again.cue == config.cue and again == config


class _NoCueScene:
    """A renderer without set_cue."""

    def __init__(self, workcell, appearance=None):
        self.size = (workcell.camera.height, workcell.camera.width, 3)

    def set_robot(self, q):
        pass

    def set_hands(self, left, right):
        pass

    def render(self, camera="overhead"):
        return np.zeros(self.size, dtype=np.uint8)


def test_a_scene_that_cannot_light_is_refused_unless_the_cue_is_off(tmp_path):
    config = ExportConfig(width=64, height=48, episode_seconds=4.6, loop_stride=30, robot="home")
    with pytest.raises(TypeError, match="set_cue"):
        export_fhp(tmp_path / "a", 1, config=config, progress=False, scene_factory=_NoCueScene)
    off = dataclasses.replace(config, cue=CueConfig(enabled=False))
    report = export_fhp(tmp_path / "b", 1, config=off, progress=False, scene_factory=_NoCueScene)
    assert report.frames_rendered == 138


# ---------------------------------------------------------------------------------------------
# Rendering (MuJoCo)


@pytest.fixture(scope="module")
def cell():
    if importlib.util.find_spec("mujoco") is None:
        pytest.skip("mujoco is not installed")
    workcell = Workcell()
    camera = dataclasses.replace(workcell.camera, width=160, height=120)
    return dataclasses.replace(workcell, camera=camera)


def _piece_pixels(workcell: Workcell) -> np.ndarray:
    """(n, 2) integer (column, row) of each workpiece top's centre in the overhead image."""
    tops = np.array([[*p.position, p.height] for p in workcell.workpieces])
    return np.floor(Camera(workcell.camera).project(tops)).astype(int)


def _render(workcell, episode, cue, appearance=None):
    from forehand.hrc.sim.scene import SimScene

    robot = np.repeat(np.asarray(workcell.robot.home_joints)[None], episode.num_frames, axis=0)
    try:
        return render_frames(workcell, episode, robot, SimScene(workcell, appearance), cue)
    except RuntimeError as error:  # no EGL / Mesa on this machine
        pytest.skip(f"offscreen rendering unavailable: {error}")


# Right hand picks piece 2 at frame 6, left hand piece 0 at frame 8; both lit 4 frames ahead.
_SHORT = CueConfig(lead_seconds=(4 / FPS, 4 / FPS))
_CONTACTS = [Contact(6, 1, 2), Contact(8, 0, 0)]


def test_rendered_cue_colours_the_lit_workpiece_in_its_hands_colour(cell):
    """With the cue, the lit piece's pixel turns magenta (right) / cyan (left) while lit and
    back to its own colour at the contact; the other pieces never change; off = no cue."""
    episode = _episode(10, _CONTACTS)
    on = _render(cell, episode, _SHORT).astype(int)
    off = _render(cell, episode, CueConfig(enabled=False)).astype(int)
    (u0, v0), _, (u2, v2), (u3, v3) = _piece_pixels(cell)
    assert np.array_equal(on[:2], off[:2])  # nothing lit yet: identical pictures
    r, g, b = on[3, v2, u2]  # right hand's light: magenta
    assert r > 200 and b > 150 and g < 100, (r, g, b)
    assert np.abs(on[3, v2, u2] - off[3, v2, u2]).sum() > 100
    r, g, b = on[5, v0, u0]  # left hand's light: cyan
    assert b > 200 and g > 180 and r < 80, (r, g, b)
    assert np.array_equal(on[6, v2, u2], off[6, v2, u2])  # picked: dark again
    assert np.array_equal(on[9], off[9])
    assert all(np.array_equal(on[t, v3, u3], off[t, v3, u3]) for t in range(10))
    lamp = on[3, v2 - 4 : v2 + 5, u2 - 4 : u2 + 5]  # the lamp plate widens the lit square
    assert (np.abs(lamp - [255, 25, 190]).sum(-1) < 120).sum() > 40


def test_cue_shows_under_randomised_appearance(cell):
    """Whatever the random colours and light, the lit piece is the hand's colour."""
    from forehand.hrc.sim.scene import random_appearance

    episode = _episode(5, [Contact(4, 0, 1)])
    (_, (u, v), _, _) = _piece_pixels(cell)
    for seed in range(3):
        look = dataclasses.replace(random_appearance(np.random.default_rng(seed), 4),
                                   shadows=False)  # fmt: skip
        r, g, b = _render(cell, episode, _SHORT, look)[2, v, u].astype(int)
        assert b > 200 and g > 180 and r < 80, (seed, r, g, b)


def test_scene_cue_state_and_validation(cell):
    from forehand.hrc.sim.scene import SimScene

    with SimScene(cell) as scene:
        before = scene.render()
        scene.set_cue([1, -1, 0, -1])
        assert scene.cue.tolist() == [1, -1, 0, -1]
        assert not np.array_equal(scene.render(), before)
        scene.set_cue([-1] * 4)
        assert np.array_equal(scene.render(), before)  # dark lamps are invisible
        with pytest.raises(ValueError, match="4 workpieces"):
            scene.set_cue([0, 1])
        with pytest.raises(ValueError, match="-1, 0 or 1"):
            scene.set_cue([2, -1, -1, -1])


def test_replay_and_the_loop_renderer_show_the_cue(cell, tmp_path):
    """replay_episode and forecast_feed.render_episode light pieces by default, not when off."""
    from forehand.forecasting.video import read_clip
    from forehand.hrc.scenario.forecast_sources import render_episode
    from forehand.hrc.sim.episode import save_episode
    from forehand.hrc.sim.replay import replay_episode

    episode = _episode(10, _CONTACTS)
    _, _, (u2, v2), _ = _piece_pixels(cell)
    frames = render_episode(cell, episode, cue=_SHORT).astype(int)
    dark = render_episode(cell, episode, cue=CueConfig(enabled=False)).astype(int)
    assert np.abs(frames[3, v2, u2] - dark[3, v2, u2]).sum() > 100
    default = render_episode(cell, _episode(8, [Contact(7, 1, 2)])).astype(int)  # ~2 s lead
    assert np.abs(default[0, v2, u2] - default[7, v2, u2]).sum() > 100  # lit from frame 0

    path = save_episode(tmp_path / "ep.npz", episode)
    size = (cell.camera.width, cell.camera.height)
    lit = read_clip(replay_episode(path, tmp_path / "on.mp4", workcell=cell, size=size,
                                   cue=_SHORT), num_frames=None).astype(int)  # fmt: skip
    unlit = read_clip(replay_episode(path, tmp_path / "off.mp4", workcell=cell, size=size,
                                     cue=CueConfig(enabled=False)),
                      num_frames=None).astype(int)  # fmt: skip
    assert np.abs(lit[3, v2, u2] - unlit[3, v2, u2]).sum() > 100
    assert np.abs(lit[9, v2, u2] - unlit[9, v2, u2]).sum() < 40  # dark again (lossy video)


def test_dark_lamps_render_exactly_as_a_scene_without_them(cell):
    """The lamp plates change nothing while dark: same pixels as the scene minus the lamps."""
    import re

    import mujoco

    from forehand.hrc.sim.scene import SimScene

    with SimScene(cell) as scene:
        with_lamps = scene.render()
        xml = re.sub(r'<geom name="cue_[^>]*/>', "", scene.xml)
        assert xml != scene.xml
        model = mujoco.MjModel.from_xml_string(xml)
        data = mujoco.MjData(model)
        data.qpos[:] = scene.data.qpos
        mujoco.mj_kinematics(model, data)
        mujoco.mj_camlight(model, data)
        with mujoco.Renderer(model, cell.camera.height, cell.camera.width) as renderer:
            renderer.update_scene(data, camera="overhead")
            assert np.array_equal(renderer.render(), with_lamps)
