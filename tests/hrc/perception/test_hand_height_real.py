"""Palms at their height with MediaPipe's real models on renders of lifted hands (issue 26).

The rendered hand is the simulator's stylised one (an ellipsoid palm, capsule fingers); the
landmark model finds it at every height here. ``benchmarks/hand_height.py`` runs the full set
(90 views) and writes the table; this is a subset of 18 views, each seen with one landmark crop
(the default) and with five (``landmark_crops``), about 25 s.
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
# What the 18 views reach, per number of landmark crops, with a small margin. Measured: one
# crop xy 0.83 cm mean, 17/18 within 2 cm, height 1.97 cm mean, 12/18 within 3 cm (max 6.0);
# five crops xy 0.66 cm, 17/18, height 1.36 cm, 16/18 (max 4.3).
XY_MEAN = {1: 0.010, 5: 0.008}  # m, mean xy error
XY_WITHIN = {1: 0.9, 5: 0.9}  # share within 2 cm in xy
DZ_MEAN = {1: 0.022, 5: 0.016}  # m, mean |height error|
DZ_WITHIN = {1: 0.6, 5: 0.8}  # share within 3 cm in height


@pytest.fixture(scope="module")
def views():
    """(camera, {crops: [(true palm centre, the most present detection or None)]}) at 640x480
    for 1 and 5 landmark crops: one hand at x in (-0.45, 0, 0.45), y in (-0.2, 0.15), lifted 0,
    10 and 20 cm."""
    pytest.importorskip("mujoco")
    from forehand.hrc.cell.camera import CameraConfig
    from forehand.hrc.cell.workcell import Workcell
    from forehand.hrc.perception.camera_hands import table_region, tiles_for
    from forehand.hrc.perception.mediapipe_hands import MediaPipeHands, MediaPipeHandsConfig
    from forehand.hrc.sim.scene import HandPose, SimScene

    workcell = Workcell(camera=CameraConfig(width=640, height=480))
    region = table_region(workcell)
    one = MediaPipeHands(
        MediaPipeHandsConfig(palm_region=region, palm_tiles=tiles_for(workcell, region))
    )
    five = MediaPipeHands(
        MediaPipeHandsConfig(palm_region=region, palm_tiles=tiles_for(workcell, region),
                             landmark_crops=5),
        palms=one.palms, landmarker=one.landmarker,
    )  # fmt: skip
    out = {1: [], 5: []}
    with SimScene(workcell) as scene:
        for x, y, lift in itertools.product((-0.45, 0.0, 0.45), (-0.2, 0.15), LIFTS):
            truth = np.array([x, y, RESTING + lift])
            pose = HandPose(tuple(truth))
            scene.set_hands(pose, None) if x < 0 else scene.set_hands(None, pose)
            frame = scene.render()
            for crops, hands in ((1, one), (5, five)):
                hands.reset()
                found = hands.detect(frame)
                found = hands.detect(frame) or found  # tracked from its own landmarks
                best = max(found, key=lambda d: d.presence) if found else None
                out[crops].append((truth, best))
    return workcell.make_camera(), out


def errors(camera, seen):
    """(learned span, xy errors, |height errors|, today's xy errors, covered) over the views,
    the span learned over a session doing them three times, resting half the time."""
    from forehand.hrc.perception.camera_hands import (
        KNUCKLES,
        WRIST,
        CameraHandsConfig,
        locate_hand,
        span_learner,
    )
    from forehand.hrc.perception.hand_height import measured_span, resting_span

    learner = span_learner(CameraHandsConfig())
    for truth, d in seen * 3:
        table_span, _ = measured_span(d.landmarks, camera, d.crop_landmarks)
        for _ in range(2 if truth[2] == RESTING else 1):
            learner.add(resting_span(table_span, camera, RESTING))
    assert learner.learned
    xy, dz, today, covered = [], [], [], []
    for truth, d in seen:
        where = locate_hand(d, camera, knuckle_span=learner.span)
        xy.append(np.linalg.norm(where.position_m[:2] - truth[:2]))
        dz.append(where.height_m - truth[2])
        covered.append(np.linalg.norm(where.position_m - truth) <= where.uncertainty_m)
        five = d.landmarks[[WRIST, *KNUCKLES]].mean(axis=0)
        today.append(np.linalg.norm(camera.pixel_to_plane(five, RESTING)[:2] - truth[:2]))
    return learner.span, np.array(xy), np.abs(dz), np.array(today), np.array(covered)


def test_lifted_rendered_hands_are_put_at_their_height(views):
    """One crop (the default): every hand found, the learned span the render's (~5.9 cm); the
    palm within 2 cm in xy for nearly all and 1 cm on average (today's plane: 5+ cm at
    20 cm); the height within 3 cm for most views, every error within the stated bound. (Not
    every view within 3 cm: one crop gives the knuckle span to ~3.5 %.)"""
    camera, seen = views
    assert all(d is not None for _, d in seen[1])
    span, xy, dz, today, covered = errors(camera, seen[1])
    lifted = np.array([t[2] for t, _ in seen[1]]) >= RESTING + 0.2 - 1e-9
    assert 0.055 < span < 0.062  # the render's knuckles: ~5.9 cm
    assert np.mean(xy) < XY_MEAN[1] and np.mean(xy <= 0.02) >= XY_WITHIN[1], xy
    assert np.mean(dz) < DZ_MEAN[1] and np.mean(dz <= 0.03) >= DZ_WITHIN[1], dz
    assert all(covered)
    assert today[lifted].mean() > 0.05 and xy[lifted].mean() < today[lifted].mean() / 4


def test_five_crops_put_lifted_hands_closer_to_their_height(views):
    """Five landmark crops (the median span): every hand found; nearer in height than one crop
    on these views, in the mean and in the share within 3 cm; every error within the bound,
    which is tighter than one crop's."""
    camera, seen = views
    assert all(d is not None for _, d in seen[5])
    span, xy, dz, _, covered = errors(camera, seen[5])
    _, _, dz_one, _, _ = errors(camera, seen[1])
    assert 0.055 < span < 0.062
    assert np.mean(xy) < XY_MEAN[5] and np.mean(xy <= 0.02) >= XY_WITHIN[5], xy
    assert np.mean(dz) < DZ_MEAN[5] and np.mean(dz <= 0.03) >= DZ_WITHIN[5], dz
    assert np.mean(dz) < np.mean(dz_one) and np.mean(dz <= 0.03) >= np.mean(dz_one <= 0.03)
    assert all(covered)
