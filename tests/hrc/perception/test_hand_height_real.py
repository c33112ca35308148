"""Palms at their height with MediaPipe's real models on renders of lifted hands (issue 26).

The rendered hand is the simulator's stylised one (an ellipsoid palm, capsule fingers); the
landmark model finds it at every height here. ``benchmarks/hand_height.py`` runs the full set
(90 views) and writes the table; this is a subset of 18 views (about 20 s).
"""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from forehand.hrc.perception.hand_models import model_status

INSTALLED = all(s.verified for s in model_status())
pytestmark = pytest.mark.skipif(
    not INSTALLED, reason="hand models not installed: run forehand models install"
)
pytest.importorskip("ai_edge_litert", reason="the hand tracker needs the cell extra (LiteRT)")

RESTING = 0.03
LIFTS = (0.0, 0.1, 0.2)


@pytest.fixture(scope="module")
def views():
    """(camera, [(true palm centre, the most present detection or None)]) at 640x480: one hand
    at x in (-0.45, 0, 0.45), y in (-0.2, 0.15), lifted 0, 10 and 20 cm."""
    pytest.importorskip("mujoco")
    from forehand.hrc.cell.camera import CameraConfig
    from forehand.hrc.cell.workcell import Workcell
    from forehand.hrc.perception.camera_hands import table_region, tiles_for
    from forehand.hrc.perception.mediapipe_hands import MediaPipeHands, MediaPipeHandsConfig
    from forehand.hrc.sim.scene import HandPose, SimScene

    workcell = Workcell(camera=CameraConfig(width=640, height=480))
    region = table_region(workcell)
    hands = MediaPipeHands(
        MediaPipeHandsConfig(palm_region=region, palm_tiles=tiles_for(workcell, region))
    )
    out = []
    with SimScene(workcell) as scene:
        for x, y, lift in itertools.product((-0.45, 0.0, 0.45), (-0.2, 0.15), LIFTS):
            truth = np.array([x, y, RESTING + lift])
            pose = HandPose(tuple(truth))
            scene.set_hands(pose, None) if x < 0 else scene.set_hands(None, pose)
            frame = scene.render()
            hands.reset()
            found = hands.detect(frame)
            found = hands.detect(frame) or found  # tracked from its own landmarks
            out.append((truth, max(found, key=lambda d: d.presence) if found else None))
    return workcell.make_camera(), out


def test_lifted_rendered_hands_are_put_at_their_height(views):
    """With the span learned over a session resting half the time: every hand found; the palm
    within 2 cm in xy for nearly all and 1 cm on average (today's plane: 5+ cm at 20 cm);
    the height within 3 cm for most views, 2 cm on average, every error within the stated
    bound. (Not every view within 3 cm: one frame gives the knuckle span to ~3.5 %.)"""
    from forehand.hrc.perception.camera_hands import (
        KNUCKLES,
        WRIST,
        CameraHandsConfig,
        locate_hand,
        span_learner,
    )
    from forehand.hrc.perception.hand_height import resting_span, span_on_table

    camera, seen = views
    assert all(d is not None for _, d in seen)
    learner = span_learner(CameraHandsConfig())
    for truth, d in seen * 3:  # a session doing this three times, resting half the time
        sample = resting_span(span_on_table(d.landmarks, camera), camera, RESTING)
        for _ in range(2 if truth[2] == RESTING else 1):
            learner.add(sample)
    assert learner.learned and 0.055 < learner.span < 0.062  # the render's knuckles: ~5.9 cm
    xy, dz, today, covered = [], [], [], []
    for truth, d in seen:
        where = locate_hand(d, camera, knuckle_span=learner.span)
        xy.append(np.linalg.norm(where.position_m[:2] - truth[:2]))
        dz.append(where.height_m - truth[2])
        covered.append(np.linalg.norm(where.position_m - truth) <= where.uncertainty_m)
        five = d.landmarks[[WRIST, *KNUCKLES]].mean(axis=0)
        today.append(np.linalg.norm(camera.pixel_to_plane(five, RESTING)[:2] - truth[:2]))
    xy, dz, today = np.array(xy), np.abs(dz), np.array(today)
    lifted = np.array([t[2] for t, _ in seen]) >= RESTING + 0.2 - 1e-9
    assert np.mean(xy) < 0.012 and np.mean(xy <= 0.02) >= 0.8, xy
    assert np.mean(dz) < 0.025 and np.mean(dz <= 0.03) >= 0.5, dz
    assert all(covered)
    assert today[lifted].mean() > 0.05 and xy[lifted].mean() < today[lifted].mean() / 4
