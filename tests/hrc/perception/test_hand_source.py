"""CameraHandSource with a stub detector: table-plane positions, visibility, identity, threads."""

from __future__ import annotations

import threading

import numpy as np
import pytest

from forehand.hrc.cell.camera import Camera, CameraConfig
from forehand.hrc.cell.workcell import Workcell
from forehand.hrc.perception.camera_hands import (
    CameraHandsConfig,
    CameraHandSource,
    HandDetection,
    table_region,
)

FPS = 30.0
CONFIG = CameraConfig(width=640, height=480)
FRAME = np.zeros((480, 640, 3), np.uint8)
# A calibrated camera, tilted, with lens distortion: positions must still land exactly.
CALIBRATED = CameraConfig(
    position=(0.05, -0.35, 1.25), look_at=(0.0, 0.05, 0.0), up=(0.05, 1.0, 0.0), width=640,
    height=480, intrinsics=(520.0, 515.0, 322.5, 238.0), distortion=(-0.21, 0.08, 0.001, -0.002),
)  # fmt: skip


class StubDetector:
    """Answers each frame with the next scripted list of detections."""

    def __init__(self, script=()):
        self.script = list(script)

    def detect(self, frame):
        return self.script.pop(0) if self.script else []


def detection_at(camera: Camera, world_xy, label="Left", score=0.5, presence=0.9, height=0.03):
    """A hand whose palm centre projects from the world point (x, y, height)."""
    pixel = camera.project(np.array([*world_xy, height]))
    landmarks = np.tile(pixel, (21, 1))
    spread = np.array([[4.0, 0.0], [-4.0, 0.0], [0.0, 5.0], [0.0, -5.0], [0.0, 0.0]])
    landmarks[[0, 5, 9, 13, 17]] += spread  # mean of the palm landmarks stays on `pixel`
    return HandDetection(landmarks, label, score, presence)


def run(source: CameraHandSource, frames, start=0.0):
    """Feed scripted frames; the identities (row of each visible hand) per frame."""
    reports = []
    for i, detections in enumerate(frames):
        source.detector.script.append(detections)
        reports.append(source.process(FRAME, start + i / FPS))
    return reports


def test_palm_centre_lands_on_the_table_plane_exactly():
    """A palm projected from a known world point at palm height comes back as that point, for a
    calibrated, distorted camera."""
    camera = Camera(CALIBRATED)
    source = CameraHandSource(StubDetector(), camera)
    point = (0.21, -0.12)
    report = run(source, [[detection_at(camera, point)]])[0]
    hand = int(np.flatnonzero(report.visible)[0])
    np.testing.assert_allclose(report.positions_m[hand], [*point, 0.03], atol=1e-9)
    assert report.time == 0.0


def test_palm_height_is_a_setting():
    """With palm_height 0.05 the same pixel is read on the plane 5 cm above the table."""
    camera = Camera(CALIBRATED)
    source = CameraHandSource(StubDetector(), camera, CameraHandsConfig(palm_height=0.05))
    report = run(source, [[detection_at(camera, (-0.3, 0.1), height=0.05)]])[0]
    np.testing.assert_allclose(report.positions_m[report.visible][0], [-0.3, 0.1, 0.05], atol=1e-9)


def test_visibility_follows_the_confidence_threshold():
    """Presence below min_confidence is not seen; at it, seen with that confidence."""
    camera = Camera(CONFIG)
    source = CameraHandSource(StubDetector(), camera, CameraHandsConfig(min_confidence=0.6))
    low, at = run(source, [[detection_at(camera, (0.2, 0.0), presence=0.59)]] +
                  [[detection_at(camera, (0.2, 0.0), presence=0.6)]])  # fmt: skip
    assert not low.visible.any() and np.isnan(low.positions_m).all()
    assert at.visible.sum() == 1 and at.confidence[at.visible][0] == pytest.approx(0.6)


@pytest.mark.parametrize("mirrored, row", [(False, 1), (True, 0)])
def test_mediapipe_labels_are_swapped_for_an_unmirrored_camera(mirrored, row):
    """MediaPipe's "Left" assumes a mirrored image: on this cell's camera it is the right hand."""
    camera = Camera(CONFIG)
    source = CameraHandSource(StubDetector(), camera, CameraHandsConfig(image_mirrored=mirrored))
    report = run(source, [[detection_at(camera, (0.0, 0.0), label="Left", score=0.95)]])[0]
    assert list(np.flatnonzero(report.visible)) == [row]


def test_side_of_the_body_decides_without_labels_or_history():
    """With an uninformative label a lone hand at -x is the left one, at +x the right one."""
    camera = Camera(CONFIG)
    left = run(CameraHandSource(StubDetector(), camera), [[detection_at(camera, (-0.3, 0.0))]])
    right = run(CameraHandSource(StubDetector(), camera), [[detection_at(camera, (0.3, 0.0))]])
    assert left[0].visible.tolist() == [True, False]
    assert right[0].visible.tolist() == [False, True]


def crossing_paths(camera, frames=40, label_score=0.5):
    """Two hands swapping sides along x (4 cm apart in y); detections in shuffled order."""
    script = []
    for i in range(frames):
        x = -0.3 + 0.6 * i / (frames - 1)
        a = detection_at(camera, (x, -0.02), "Right", label_score)  # the person's left
        b = detection_at(camera, (-x, 0.02), "Left", label_score)
        script.append([a, b] if i % 2 else [b, a])
    return script


@pytest.mark.parametrize("label_score", [0.5, 0.9])
def test_identity_is_kept_when_hands_cross_paths(label_score):
    """The hand that started on the left stays row 0 all the way across, whether the labels say
    nothing (continuity alone) or agree."""
    camera = Camera(CONFIG)
    reports = run(CameraHandSource(StubDetector(), camera), crossing_paths(camera, 40, label_score))
    xs = np.array([r.positions_m[0, 0] for r in reports])
    assert all(r.visible.all() for r in reports)
    np.testing.assert_allclose(xs, np.linspace(-0.3, 0.3, 40), atol=1e-9)
    np.testing.assert_allclose([r.positions_m[0, 1] for r in reports], -0.02, atol=1e-9)


def test_a_hand_lost_for_a_moment_keeps_its_identity():
    """The right hand reaching over to -x drops out for 6 frames and reappears where it left:
    still the right hand, although the side of the body says left."""
    camera = Camera(CONFIG)
    source = CameraHandSource(StubDetector(), camera)
    start = [[detection_at(camera, (0.2 - 0.05 * i, 0.0))] for i in range(6)]  # to x = -0.05
    reports = run(source, start + [[]] * 6 + [[detection_at(camera, (-0.06, 0.0))]])
    assert reports[0].visible.tolist() == [False, True]
    assert not any(r.visible.any() for r in reports[6:12])
    assert reports[-1].visible.tolist() == [False, True]
    np.testing.assert_allclose(reports[-1].positions_m[1, :2], [-0.06, 0.0], atol=1e-9)


def test_a_hand_lost_too_long_is_assigned_afresh():
    """After `memory` seconds the old position no longer anchors the identity."""
    camera = Camera(CONFIG)
    source = CameraHandSource(StubDetector(), camera, CameraHandsConfig(memory=0.1))
    start = [[detection_at(camera, (0.2 - 0.05 * i, 0.0))] for i in range(6)]
    reports = run(source, start + [[]] * 6 + [[detection_at(camera, (-0.06, 0.0))]])
    assert reports[-1].visible.tolist() == [True, False]


def test_read_returns_the_newest_report_captured_by_now():
    """read(now) never returns a report from after now; before any frame, nobody is seen."""
    camera = Camera(CONFIG)
    source = CameraHandSource(StubDetector(), camera)
    before = source.read(0.5)
    assert not before.visible.any() and before.time == 0.5
    run(source, [[detection_at(camera, (0.1, 0.0))], [], [detection_at(camera, (0.1, 0.0))]],
        start=1.0)  # fmt: skip
    assert source.read(1.0 + 1.5 / FPS).time == pytest.approx(1.0 + 1 / FPS)
    assert source.read(10.0).time == pytest.approx(1.0 + 2 / FPS)
    assert source.read(10.0).visible.sum() == 1


def test_bad_frames_and_times_are_refused():
    """A frame of another size than the camera's, or a capture time going back, is an error."""
    camera = Camera(CONFIG)
    source = CameraHandSource(StubDetector(), camera)
    with pytest.raises(ValueError, match=r"frame is \(320, 240\).*camera is 640x480"):
        source.process(np.zeros((240, 320, 3), np.uint8), 0.0)
    source.process(FRAME, 1.0)
    with pytest.raises(ValueError, match="capture_time 1.0 is not after"):
        source.process(FRAME, 1.0)


def test_config_errors_name_the_field():
    """Settings are validated with the field's name."""
    with pytest.raises(ValueError, match="camera_hands.min_confidence"):
        CameraHandsConfig(min_confidence=1.2)
    with pytest.raises(ValueError, match="camera_hands.image_mirrored"):
        CameraHandsConfig(image_mirrored="no")
    with pytest.raises(ValueError, match="camera_hands.motion_scale must be positive"):
        CameraHandsConfig(motion_scale=0.0)
    with pytest.raises(ValueError, match="HandDetection.handedness"):
        HandDetection(np.zeros((21, 2)), "left", 0.9, 0.9)


def test_process_and_read_from_two_threads():
    """A capture thread processing 300 frames while another thread reads: no errors, and every
    read sees a capture time no later than its `now` and never going back."""
    camera = Camera(CONFIG)
    script = crossing_paths(camera, 300)
    source = CameraHandSource(StubDetector(script), camera)
    errors, seen = [], []
    done = threading.Event()

    def capture():
        try:
            for i in range(300):
                source.process(FRAME, i / FPS)
        except Exception as error:  # pragma: no cover - reported below
            errors.append(error)
        done.set()

    def reader():
        while not done.is_set():
            now = 300 / FPS
            seen.append(source.read(now).time)

    threads = [threading.Thread(target=capture), threading.Thread(target=reader)]
    for thread in threads:
        thread.start()
    for thread in threads:
        thread.join(timeout=30)
    assert not errors
    assert seen and np.all(np.diff(seen) >= 0) and max(seen) <= 300 / FPS
    assert source.read(1e9).time == pytest.approx(299 / FPS)


def test_table_region_covers_the_table_inside_the_image():
    """The palm detector's region holds the projected table centre and stays inside the frame."""
    workcell = Workcell(camera=CONFIG)
    x0, y0, x1, y1 = table_region(workcell)
    u, v = workcell.make_camera().project(np.zeros(3))
    assert 0 <= x0 < u < x1 <= 640 and 0 <= y0 < v < y1 <= 480


@pytest.mark.parametrize("size", [(320, 240), (640, 480), (1280, 960)])
def test_palm_tiles_follow_the_hand_size_not_the_resolution(size):
    """The default cell's table splits into 3 x 2 tiles at any resolution (tiles about four
    hand lengths on a side)."""
    from forehand.hrc.perception.camera_hands import tiles_for

    workcell = Workcell(camera=CameraConfig(width=size[0], height=size[1]))
    assert tiles_for(workcell, table_region(workcell)) == (3, 2)
