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


# A flat palm pointing +y (the person's side is -y): wrist, then the index to pinky knuckles
# 6 cm across (CameraHandsConfig's knuckle_span), midway between them the palm centre.
PALM = np.array([[0.0, -0.05], [-0.03, 0.05], [-0.01, 0.05], [0.01, 0.05], [0.03, 0.05]])


def detection_at(camera: Camera, world_xy, label="Left", score=0.5, presence=0.9, height=0.03,
                 span=0.06):  # fmt: skip
    """A hand whose flat palm (knuckle span ``span``) is centred on the world point (x, y,
    height): its landmarks are the palm's points projected (the others on the palm centre)."""
    centre = np.array([*world_xy, height], dtype=np.float64)
    points = np.tile(centre, (5, 1))
    points[:, :2] += PALM * [span / 0.06, 1.0]
    pixel = camera.project(centre)
    landmarks = np.tile(pixel, (21, 1))
    landmarks[[0, 5, 9, 13, 17]] = camera.project(points)
    # the projection of the centre is not quite the centre of the projections (perspective,
    # distortion): the wrist moved by that fraction of a pixel, the palm centre lands on it
    # exactly and the knuckles stay exact projections
    landmarks[0] = 2 * pixel - landmarks[[5, 9, 13, 17]].mean(axis=0)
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
    """Two hands swapping sides along x, 7 cm apart in y where they pass (palms side by side:
    nearer, the two would be one hand found twice); detections in shuffled order."""
    script = []
    for i in range(frames):
        x = -0.3 + 0.6 * i / (frames - 1)
        a = detection_at(camera, (x, -0.035), "Right", label_score)  # the person's left
        b = detection_at(camera, (-x, 0.035), "Left", label_score)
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
    np.testing.assert_allclose([r.positions_m[0, 1] for r in reports], -0.035, atol=1e-9)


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


def rows_of(report, left_x):
    """(row of the hand nearer x = left_x, row of the other) for a report seeing both hands."""
    assert report.visible.all()
    near = np.abs(report.positions_m[:, 0] - left_x)
    return (0, 1) if near[0] < near[1] else (1, 0)


def steady_pair(camera, labels, jitter=0.0, rng=None):
    """Frames of the person's left hand at x = -0.3 and right at +0.3; ``labels`` per frame
    give (left's label, right's label, score); optional position jitter (m)."""
    frames = []
    for left_label, right_label, score in labels:
        dx = rng.normal(0, jitter, 4) if rng is not None else np.zeros(4)
        a = detection_at(camera, (-0.3 + dx[0], 0.1 + dx[1]), left_label, score)
        b = detection_at(camera, (0.3 + dx[2], 0.1 + dx[3]), right_label, score)
        frames.append([b, a] if len(frames) % 2 else [a, b])  # the detector's order says nothing
    return frames


def test_a_wrong_first_assignment_is_corrected_within_a_second_and_stays():
    """Both labels certain and wrong for the first 5 frames give the hands the wrong rows; the
    right labels (score 0.8) then put them right within 1 s, and they stay right."""
    camera = Camera(CONFIG)
    # unmirrored camera: MediaPipe's "Right" is the person's left hand
    wrong, right = ("Left", "Right", 0.99), ("Right", "Left", 0.8)
    reports = run(CameraHandSource(StubDetector(), camera),
                  steady_pair(camera, [wrong] * 5 + [right] * 85))  # fmt: skip
    rows = [rows_of(r, -0.3) for r in reports]
    assert rows[0] == (1, 0)  # the wrong first assignment happened
    fixed = next(i for i, r in enumerate(rows) if r == (0, 1))
    assert 5 < fixed <= 5 + FPS  # within a second of the right labels
    assert all(r == (0, 1) for r in rows[fixed:])


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_noisy_labels_never_swap_two_steady_hands(seed):
    """Labels (score 0.9) flipped at random in 30 % of the frames, each hand on its own, and
    positions jittering by 5 mm: after the first second the rows never swap, in 10 s."""
    camera = Camera(CONFIG)
    rng = np.random.default_rng(seed)
    flips = rng.random((300, 2)) < 0.3
    labels = [("Left" if fl else "Right", "Right" if fr else "Left", 0.9) for fl, fr in flips]
    reports = run(CameraHandSource(StubDetector(), camera),
                  steady_pair(camera, labels, jitter=0.005, rng=rng))  # fmt: skip
    assert all(rows_of(r, -0.3) == (0, 1) for r in reports[int(FPS) :])


@pytest.mark.parametrize("direction", [1, -1])
def test_a_lone_hand_crossing_the_centre_line_keeps_its_identity(direction):
    """A lone hand with uninformative labels moving 0.6 m across the body in 2 s and resting
    there 3 s keeps the row its first side gave it: continuity beats the side prior."""
    camera = Camera(CONFIG)
    xs = np.concatenate([np.linspace(0.3, -0.3, 60), np.full(90, -0.3)]) * direction
    reports = run(CameraHandSource(StubDetector(), camera),
                  [[detection_at(camera, (x, 0.0))] for x in xs])  # fmt: skip
    row = 1 if direction == 1 else 0
    assert all(r.visible.tolist() == [row == 0, row == 1] for r in reports)
    np.testing.assert_allclose([r.positions_m[row, 0] for r in reports], xs, atol=1e-9)


def test_a_lost_hand_keeps_its_row_while_the_other_is_seen():
    """The left hand unseen for 0.5 s while the right one goes on being seen comes back as
    the left hand, whatever its label says in the frame it reappears."""
    camera = Camera(CONFIG)
    both = steady_pair(camera, [("Right", "Left", 0.6)] * 30)
    only_right = [[detection_at(camera, (0.3, 0.1), "Left", 0.6)]] * 15
    back = steady_pair(camera, [("Left", "Left", 0.9)])  # the left hand's label is wrong
    reports = run(CameraHandSource(StubDetector(), camera), both + only_right + back)
    assert all(r.visible.tolist() == [False, True] for r in reports[30:45])
    assert rows_of(reports[-1], -0.3) == (0, 1)


def test_a_hand_reappearing_beyond_the_gate_takes_its_identity_from_evidence():
    """A lone right hand lost at x = +0.3 reappearing 0.6 m away (beyond the gate) is first
    taken for the other hand; its labels, clearly the right hand's, give it the right row
    within 0.3 s (the lost track was this hand), and it keeps it."""
    camera = Camera(CONFIG)
    start = [[detection_at(camera, (0.3, 0.0), "Left", 0.95)]] * 30
    later = [[detection_at(camera, (-0.3, 0.0), "Left", 0.95)]] * 30
    reports = run(CameraHandSource(StubDetector(), camera), start + [[]] * 10 + later)
    assert all(r.visible.tolist() == [False, True] for r in reports[:30])
    assert reports[40].visible.tolist() == [True, False]
    switched = next(i for i in range(40, 70) if reports[i].visible.tolist() == [False, True])
    assert switched <= 40 + 0.3 * FPS
    assert all(r.visible.tolist() == [False, True] for r in reports[switched:])


def test_a_hand_found_twice_is_reported_once():
    """Two detections 2 cm apart are one hand: the more confident is reported, the other hand's
    row stays empty, and the identity is not disturbed."""
    camera = Camera(CONFIG)
    lone = [[detection_at(camera, (0.3, 0.0), "Left", 0.9)]] * 10
    twice = [[detection_at(camera, (0.31, 0.0), "Left", 0.9, presence=0.7),
              detection_at(camera, (0.29, 0.0), "Right", 0.9, presence=0.8)]]  # fmt: skip
    reports = run(CameraHandSource(StubDetector(), camera), lone + twice + lone)
    assert all(r.visible.tolist() == [False, True] for r in reports)
    np.testing.assert_allclose(reports[10].positions_m[1, :2], [0.29, 0.0], atol=1e-9)
    assert reports[10].confidence[1] == pytest.approx(0.8)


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
    with pytest.raises(ValueError, match="camera_hands.evidence_time must be positive"):
        CameraHandsConfig(evidence_time=0.0)
    with pytest.raises(ValueError, match="camera_hands.gate must be positive"):
        CameraHandsConfig(gate=0.0)
    with pytest.raises(ValueError, match="camera_hands.switch_margin must be >= 0"):
        CameraHandsConfig(switch_margin=-0.1)
    with pytest.raises(ValueError, match="camera_hands.min_hand_separation must be a number"):
        CameraHandsConfig(min_hand_separation="5 cm")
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
    # Before any frame a read is the unseen report stamped at its `now` (10 s here), later
    # than every frame to come: frame 0 goes in before the threads start, so the reader cannot
    # begin with it (under load the reader used to win the race: 10.0, then 0.0, "going back").
    before = source.read(300 / FPS)
    assert before.time == 300 / FPS and not np.any(before.visible)
    source.process(FRAME, 0.0)

    def capture():
        try:
            for i in range(1, 300):
                source.process(FRAME, i / FPS)
        except Exception as error:  # pragma: no cover - reported below
            errors.append(error)
        done.set()

    def reader():
        while True:  # at least one read, however fast the capture finishes
            finished = done.is_set()
            seen.append(source.read(300 / FPS).time)
            if finished:
                break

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


# --- identity across a stall in the stream --------------------------------------------------


def stalled_lone_hand(gap, after, config=None):
    """Both hands seen for 1 s, the right one then unseen while the left one (near the centre
    line, x = -0.03, labelled 0.69 right: evidence +0.42) is seen alone for 0.5 s; the stream
    stalls for ``gap`` s; then the left hand comes back labelled with certainty as the right
    hand for ``after`` frames. The reports after the stall, and the source."""
    camera = Camera(CONFIG)
    source = CameraHandSource(StubDetector(), camera, config)
    # unmirrored camera: MediaPipe's "Right" is the person's left hand
    frames = [[detection_at(camera, (-0.03, 0.1), "Right", 0.69),
               detection_at(camera, (0.3, 0.1), "Left", 0.69)]] * 30  # fmt: skip
    frames += [[detection_at(camera, (-0.03, 0.1), "Right", 0.69)]] * 15
    before = run(source, frames)
    assert all(r.visible.tolist() == [True, False] for r in before[30:])
    left = next(t for t in source._tracks if t.row == 0)
    assert left.evidence == pytest.approx(0.42, abs=0.005)
    wrong = [[detection_at(camera, (-0.03, 0.1), "Left", 1.0)]] * after
    return run(source, wrong, start=(len(frames) - 1) / FPS + gap), source


@pytest.mark.parametrize("gap", [0.3, 0.5, 2.0])
def test_one_certain_wrong_label_after_a_stall_keeps_a_lone_hands_identity(gap):
    """The reproduced case (before: frame intervals capped at 0.2 s, so the frame after a
    stall counted 0.55, its certain wrong label took the evidence from +0.42 to -0.34, flipped
    the hand and deleted the right hand's remembered track): the hand stays the left one and
    the right hand's track is kept, whatever the gap (memory 3 s, so that a 2 s gap forgets
    nothing); the evidence is now +0.42 * 0.8 - 0.96 * 0.2 = +0.14."""
    reports, source = stalled_lone_hand(gap, 1, CameraHandsConfig(memory=3.0))
    assert reports[0].visible.tolist() == [True, False]
    assert sorted(t.row for t in source._tracks) == [0, 1]  # the lost right hand is remembered
    left = next(t for t in source._tracks if t.row == 0)
    assert left.evidence == pytest.approx(0.42 * 0.8 - 0.96 * 0.2, abs=0.005)


@pytest.mark.parametrize("gap", [0.3, 0.5, 2.0])
def test_consistent_labels_after_a_stall_still_change_the_identity(gap):
    """Certain labels saying the other hand, frame after frame, do change it, within 0.25 s."""
    reports, _ = stalled_lone_hand(gap, 15, CameraHandsConfig(memory=3.0))
    flipped = next(i for i, r in enumerate(reports) if r.visible.tolist() == [False, True])
    assert 1 <= flipped <= 0.25 * FPS
    assert all(r.visible.tolist() == [False, True] for r in reports[flipped:])


@pytest.mark.parametrize("gap", [0.5, 2.0])
def test_one_frame_of_swapped_labels_after_a_stall_does_not_swap_a_pair(gap):
    """Two hands seen for 1 s with weak right labels; after a stall of ``gap`` s one frame with
    both labels certain and swapped leaves the rows; 10 such frames swap them."""
    camera = Camera(CONFIG)
    source = CameraHandSource(StubDetector(), camera, CameraHandsConfig(memory=3.0))
    run(source, steady_pair(camera, [("Right", "Left", 0.6)] * 30))
    swapped = steady_pair(camera, [("Left", "Right", 1.0)] * 10)
    reports = run(source, swapped, start=29 / FPS + gap)
    assert rows_of(reports[0], -0.3) == (0, 1)
    assert rows_of(reports[-1], -0.3) == (1, 0)


def test_a_frame_weight_that_could_flip_an_identity_is_refused():
    """frame_weight * (label_weight + side_weight) above half the margin is an error naming it."""
    with pytest.raises(ValueError, match="camera_hands.frame_weight .* half switch_margin"):
        CameraHandsConfig(frame_weight=0.3)
    with pytest.raises(ValueError, match="camera_hands.frame_weight"):
        CameraHandsConfig(label_weight=2.0)
    CameraHandsConfig(frame_weight=0.3, switch_margin=0.8)  # 0.36 <= 0.4


# --- palms at their height --------------------------------------------------------------------


@pytest.mark.parametrize("height", [0.03, 0.1, 0.25, 0.45])
def test_a_lifted_palm_is_put_at_its_height_through_a_distorted_camera(height):
    """A palm of the prior's knuckle span at a known height comes back at that 3D point (the
    calibrated, tilted, distorted camera), across the table; the report bounds its error, the
    bound growing with the prior's uncertainty, not below the lateral one."""
    camera = Camera(CALIBRATED)
    for point in [(0.21, -0.12), (-0.5, 0.25), (0.55, 0.2)]:
        source = CameraHandSource(StubDetector(), camera)
        report = run(source, [[detection_at(camera, point, height=height)]])[0]
        hand = int(np.flatnonzero(report.visible)[0])
        np.testing.assert_allclose(report.positions_m[hand], [*point, height], atol=1e-6)
        assert report.heights_m[hand] == pytest.approx(height, abs=1e-6)
        # 3 sigma of the prior's 12 % and one crop's 4.5 %, times the distance from the camera
        expected = 3 * (1.25 - height) * np.hypot(0.12, 0.045)
        assert report.height_uncertainty_m[hand] == pytest.approx(expected, rel=1e-6)
        assert report.uncertainty_m[hand] > report.height_uncertainty_m[hand] > 0.03
        assert np.isnan(report.uncertainty_m[1 - hand])


def test_a_palm_measured_below_the_table_is_put_on_it():
    """A hand whose span says it is 10 cm below the table top is at palm_height: the floor."""
    camera = Camera(CALIBRATED)
    small = detection_at(camera, (0.1, 0.0), height=0.03, span=0.06 * 1.15 / 1.22)
    report = run(CameraHandSource(StubDetector(), camera), [[small]])[0]
    assert report.positions_m[report.visible][0] == pytest.approx([0.1, 0.0, 0.03], abs=2e-3)
    assert report.heights_m[report.visible][0] == 0.03


def test_the_persons_span_is_learned_over_the_session():
    """A person with a 7 cm span (the prior says 6 cm): until span_samples frames the prior
    takes the hand for nearer the camera than it is, a lifted one 17 cm too high; after 2 s
    of the hands resting half the time it is put at its height within 5 mm, the bound then
    shrunk to the learned error's."""
    camera = Camera(CONFIG)
    source = CameraHandSource(StubDetector(), camera, CameraHandsConfig(span_samples=30))
    heights = np.where(np.arange(60) % 2 == 0, 0.03, np.linspace(0.1, 0.3, 60))
    reports = run(source, [[detection_at(camera, (0.2, 0.0), height=h, span=0.07)]
                           for h in heights])  # fmt: skip
    assert reports[1].heights_m[1] > heights[1] + 0.15  # the prior's smaller hand: too high
    assert source.span.learned and source.span.span == pytest.approx(0.07, rel=1e-6)
    lifted = reports[-1]
    assert lifted.heights_m[1] == pytest.approx(heights[-1], abs=0.005)
    expected = 3 * (1.3 - heights[-1]) * np.hypot(0.02, 0.045)
    assert lifted.height_uncertainty_m[1] == pytest.approx(expected, rel=0.02)


def test_the_fixed_plane_is_a_setting_and_states_no_bound():
    """estimate_height false: a lifted palm is read on the palm_height plane (as before) and
    the report states no bound (the supervisor then uses its own Z_d)."""
    camera = Camera(CONFIG)
    source = CameraHandSource(StubDetector(), camera, CameraHandsConfig(estimate_height=False))
    report = run(source, [[detection_at(camera, (0.3, 0.1), height=0.2)]])[0]
    position = report.positions_m[report.visible][0]
    assert position[2] == pytest.approx(0.03) and position[0] > 0.3 + 0.03  # out along its ray
    assert report.uncertainty_m is None and report.height_uncertainty_m is None


def test_locate_hand_is_the_one_function_for_a_detected_hand():
    """locate_hand gives what the source reports, for one detection and the workcell's camera;
    a span given as known uses the learned error."""
    from forehand.hrc.perception.camera_hands import locate_hand

    camera = Camera(CALIBRATED)
    detection = detection_at(camera, (-0.2, 0.1), height=0.15, span=0.065)
    prior = locate_hand(detection, camera)  # the 6 cm prior: a 6.5 cm hand looks nearer
    assert prior.height_m > 0.15 + 0.05
    known = locate_hand(detection, camera, knuckle_span=0.065)
    np.testing.assert_allclose(known.position_m, [-0.2, 0.1, 0.15], atol=1e-6)
    assert known.height_m == pytest.approx(0.15, abs=1e-6)
    assert known.height_uncertainty_m < prior.height_uncertainty_m / 2
