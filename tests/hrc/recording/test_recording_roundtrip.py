"""Session recordings: exact round trips of every channel, Foxglove schemas, files, errors."""

from __future__ import annotations

import shutil
import threading

import numpy as np
import pytest

pytest.importorskip("mcap")
pytest.importorskip("foxglove_schemas_protobuf")
pytest.importorskip("cv2")

from recording_fixtures import SIZE, write_session  # noqa: E402

from forehand.hrc.arm.robot import MoveJ  # noqa: E402
from forehand.hrc.perception.hands import HandReport  # noqa: E402
from forehand.hrc.recording import channels as ch  # noqa: E402
from forehand.hrc.recording.reader import SessionReader  # noqa: E402
from forehand.hrc.recording.writer import SessionRecorder  # noqa: E402


@pytest.fixture(scope="module")
def session(tmp_path_factory):
    path = tmp_path_factory.mktemp("session") / "session.mcap"
    return path, write_session(path, seconds=6.0)


def _same(a, b) -> None:
    """Two contract objects have the same fields, arrays equal bit for bit (NaN == NaN)."""
    assert type(a) is type(b)
    for name in vars(a) if not hasattr(a, "__dataclass_fields__") else a.__dataclass_fields__:
        x, y = getattr(a, name), getattr(b, name)
        if isinstance(x, np.ndarray) or isinstance(y, np.ndarray):
            np.testing.assert_array_equal(np.asarray(x), np.asarray(y), err_msg=name)
            assert np.asarray(x).dtype == np.asarray(y).dtype, name
        elif hasattr(x, "__dataclass_fields__"):
            _same(x, y)
        elif isinstance(x, tuple) and x and hasattr(x[0], "__dataclass_fields__"):
            assert len(x) == len(y), name
            for u, v in zip(x, y):
                _same(u, v)
        else:
            assert x == y, name


def test_every_exact_channel_reads_back_exactly(session):
    """Hand reports, forecasts, plans, robot states (with events), commands, supervisor
    events and latencies come back with exactly the values recorded."""
    path, recorded = session
    reader = SessionReader(path)
    for a, b in zip(reader.hands(), recorded.hands, strict=True):
        _same(a, b)
    for (ta, fa), (tb, fb) in zip(reader.forecasts(), recorded.forecasts, strict=True):
        assert ta == tb
        _same(fa, fb)
    for (ta, sa, da), (tb, sb, db) in zip(reader.plans(), recorded.plans, strict=True):
        assert ta == tb
        _same(sa, sb)
        _same(da, db)
    for a, b in zip(reader.robot_states(), recorded.robot, strict=True):
        _same(a, b)
    assert any(obs.events for obs in reader.robot_states())
    assert any(obs.paused for obs in reader.robot_states())
    commands = reader.commands()
    assert [(t, type(c)) for t, c in commands] == [(t, type(c)) for t, c in recorded.commands]
    moves = [(c, r) for (_, c), (_, r) in zip(commands, recorded.commands) if isinstance(c, MoveJ)]
    for a, b in moves:
        _same(a, b)
    events = [(e.time, e.kind, e.text, e.fields) for e in reader.events()]
    assert events == recorded.events
    latencies = [(s.time, s.stage, s.seconds) for s in reader.latencies()]
    assert latencies == recorded.latencies


def test_nan_positions_of_unseen_hands_survive(session):
    """A hand not seen (NaN position, confidence 0) reads back as NaN and not visible."""
    path, _ = session
    report = SessionReader(path).hands()[65]
    assert not report.visible[0] and np.isnan(report.positions_m[0]).all()
    assert report.confidence[0] == 0.0 and report.visible[1]


def test_frames_come_back_lazily_with_their_times_and_close_to_the_images(session):
    """Frames decode to RGB of the recorded size, at the recorded times, within JPEG error."""
    path, recorded = session
    reader = SessionReader(path)
    assert reader.frame_times() == pytest.approx(recorded.frame_times, abs=1e-9)
    frames = reader.frames()
    t, image = next(frames)
    assert t == 0.0 and image.shape == (*SIZE, 3) and image.dtype == np.uint8
    assert np.abs(image.astype(int) - recorded.frames[0]).mean() < 4.0
    later = list(reader.frames(start=1.0, end=2.0))
    assert [t for t, _ in later] == pytest.approx([1.0 + i / 10 for i in range(10)])


def test_workcell_and_metadata_are_the_sessions(session):
    """The workcell attachment reads back equal; the metadata keeps the caller's keys."""
    path, recorded = session
    reader = SessionReader(path)
    assert reader.workcell == recorded.workcell
    assert reader.metadata["site"] == "test" and "forehand_version" in reader.metadata
    assert reader.has(ch.WORKCELL)


def test_visual_channels_carry_foxglove_schemas(session):
    """The camera, scene, joint, transform and log channels use Foxglove's protobuf schemas;
    the exact channels are JSON with a JSON Schema."""
    path, _ = session
    info = SessionReader(path).channels
    expected = {
        ch.CAMERA_IMAGE: "foxglove.CompressedImage",
        ch.CAMERA_CALIBRATION: "foxglove.CameraCalibration",
        ch.HANDS_SCENE: "foxglove.SceneUpdate",
        ch.FORECAST_SCENE: "foxglove.SceneUpdate",
        ch.ROBOT_JOINTS: "foxglove.JointStates",
        ch.ROBOT_TOOL: "foxglove.FrameTransform",
        ch.LOG: "foxglove.Log",
    }
    for topic, name in expected.items():
        assert info[topic].schema_name == name and info[topic].message_encoding == "protobuf"
        assert info[topic].schema_encoding == "protobuf"
    for topic in ch.EXACT_CHANNELS:
        assert info[topic].message_encoding == "json", topic
        assert info[topic].schema_encoding == "jsonschema", topic


def test_message_log_times_are_session_nanoseconds(session):
    """Each message's MCAP log time is its session time in nanoseconds (file start = 0)."""
    from mcap.reader import make_reader

    path, recorded = session
    with open(path, "rb") as handle:
        times = [m.log_time for _, c, m in make_reader(handle).iter_messages(ch.HAND_REPORT)]
    assert times == [round(r.time * 1e9) for r in recorded.hands]


def test_scene_spheres_sit_at_the_seen_palms(session):
    """The /hands scene holds one sphere per palm seen, at its position."""
    from foxglove_schemas_protobuf.SceneUpdate_pb2 import SceneUpdate

    path, recorded = session
    raw = SessionReader(path).raw(ch.HANDS_SCENE)
    for k in (0, 65):
        update = SceneUpdate.FromString(raw[k])
        spheres = update.entities[0].spheres
        seen = recorded.hands[k].positions_m[recorded.hands[k].visible]
        got = [(s.pose.position.x, s.pose.position.y, s.pose.position.z) for s in spheres]
        np.testing.assert_allclose(got, seen)


def test_an_existing_file_is_refused_without_overwrite(tmp_path):
    """A path that exists is refused (naming it) and left untouched; overwrite replaces it."""
    from forehand.hrc.cell.workcell import Workcell

    path = tmp_path / "taken.mcap"
    path.write_bytes(b"mine")
    with pytest.raises(FileExistsError, match="taken.mcap"):
        SessionRecorder(path, Workcell())
    assert path.read_bytes() == b"mine"
    with SessionRecorder(path, Workcell(), overwrite=True) as recorder:
        recorder.latency(0.0, "x", 1.0)
    assert SessionReader(path).latencies()[0].seconds == 1.0


def test_the_file_appears_only_on_close_and_a_crash_leaves_a_readable_partial(tmp_path):
    """While recording only a hidden temporary file exists; a copy of it taken mid-session
    (a crash) reads back up to its last flushed chunk and says it is truncated."""
    from forehand.hrc.cell.workcell import Workcell

    path = tmp_path / "live.mcap"
    recorder = SessionRecorder(path, Workcell(), flush_seconds=1e-9)  # flush every message
    for k in range(20):
        recorder.hands(HandReport.unseen(k / 30))
    assert not path.exists() and recorder.temporary.exists()
    assert recorder.temporary.name.startswith(".live.mcap.")
    crashed = tmp_path / "crashed.mcap"
    shutil.copy(recorder.temporary, crashed)
    recorder.close()
    recorder.close()  # idempotent
    assert path.exists() and not recorder.temporary.exists()
    partial = SessionReader(crashed)
    assert partial.truncated and len(partial.hands()) == 20
    assert partial.workcell == Workcell()
    assert not SessionReader(path).truncated


def test_recording_after_close_is_an_error(tmp_path):
    """A late write after close raises instead of vanishing."""
    from forehand.hrc.cell.workcell import Workcell

    recorder = SessionRecorder(tmp_path / "a.mcap", Workcell())
    recorder.close()
    with pytest.raises(RuntimeError, match="closed"):
        recorder.latency(1.0, "late", 0.1)


def test_threads_may_record_concurrently(tmp_path):
    """Four threads writing at once lose no message and corrupt nothing."""
    from forehand.hrc.cell.workcell import Workcell

    path = tmp_path / "threads.mcap"
    with SessionRecorder(path, Workcell()) as recorder:

        def work(stage: str) -> None:
            for k in range(200):
                recorder.latency(k / 100, stage, k * 1e-3)

        threads = [threading.Thread(target=work, args=(f"s{i}",)) for i in range(4)]
        for thread in threads:
            thread.start()
        for thread in threads:
            thread.join()
    samples = SessionReader(path).latencies()
    assert len(samples) == 800
    assert sorted(s.seconds for s in samples if s.stage == "s2") == [k * 1e-3 for k in range(200)]


def test_require_names_the_missing_channels_and_the_file(tmp_path):
    """A recording without a channel is refused by require, naming the file and channels."""
    path = tmp_path / "no_camera.mcap"
    write_session(path, seconds=1.0, frames=False, robot=False)
    reader = SessionReader(path)
    reader.require(ch.HAND_REPORT, ch.WORKCELL)
    with pytest.raises(ValueError, match=r"no_camera\.mcap.*/camera/image, /robot/state"):
        reader.require(ch.CAMERA_IMAGE, ch.HAND_REPORT, ch.ROBOT_STATE)


def test_a_missing_or_foreign_file_is_a_clear_error(tmp_path):
    """A missing path is FileNotFoundError, a file that is not MCAP a ValueError, both naming it."""
    with pytest.raises(FileNotFoundError, match="nothing.mcap"):
        SessionReader(tmp_path / "nothing.mcap")
    other = tmp_path / "notes.mcap"
    other.write_text("not a recording")
    with pytest.raises(ValueError, match="notes.mcap: not an MCAP"):
        SessionReader(other)


def test_bad_frames_and_metadata_are_refused(tmp_path):
    """A frame that is not (H, W, 3) uint8 and non-string metadata are ValueErrors."""
    from forehand.hrc.cell.workcell import Workcell

    with pytest.raises(ValueError, match=r"metadata\['n'\]"):
        SessionRecorder(tmp_path / "m.mcap", Workcell(), metadata={"n": 3})
    with SessionRecorder(tmp_path / "f.mcap", Workcell()) as recorder:
        with pytest.raises(ValueError, match="uint8 RGB"):
            recorder.frame(0.0, np.zeros((4, 4), dtype=np.uint8))


def test_tool_quaternion_matches_scipy():
    """The flange rotation written to /robot/tool is the pose's rotation (scipy as reference)."""
    from scipy.spatial.transform import Rotation

    from forehand.hrc.recording.foxglove import quaternion

    rng = np.random.default_rng(3)
    for rotation in [*Rotation.random(50, random_state=rng), Rotation.from_euler("x", 180, True)]:
        w, x, y, z = quaternion(rotation.as_matrix())
        reference = rotation.as_quat()  # x, y, z, w
        reference = reference if reference[3] >= 0 else -reference
        np.testing.assert_allclose([x, y, z, w], reference, atol=1e-12)


def test_close_ends_the_frame_iterators(session):
    """close() ends every frame iterator still open (their file is released)."""
    path, _ = session
    with SessionReader(path) as reader:
        frames = reader.frames()
        next(frames)
    assert list(frames) == []


KILLED_WRITER = """
import sys, time
import numpy as np
from forehand.hrc.cell.workcell import Workcell
from forehand.hrc.perception.hands import HandReport
from forehand.hrc.recording.writer import SessionRecorder
recorder = SessionRecorder(sys.argv[1], Workcell(), flush_seconds=0.01)
image = np.zeros((120, 160, 3), np.uint8)
for k in range(100000):
    recorder.frame(k / 30, image)
    recorder.hands(HandReport.unseen(k / 30))
    if k == 60:
        print(recorder.temporary, flush=True)
    time.sleep(0.001)
"""


def test_a_killed_recorder_leaves_only_a_readable_temporary_file(tmp_path):
    """A recorder process killed mid-session (SIGKILL) leaves no file under its path and a
    temporary file that reads back in order up to its last flushed chunk."""
    import subprocess
    import sys
    import time
    from pathlib import Path

    path = tmp_path / "killed.mcap"
    child = subprocess.Popen([sys.executable, "-c", KILLED_WRITER, str(path)],
                             stdout=subprocess.PIPE, text=True)  # fmt: skip
    temporary = Path(child.stdout.readline().strip())
    # Kill once 60 hand reports (each written after its frame) have reached the file, not after
    # a fixed wait (a loaded machine may flush later): the kill must not lose what was flushed.
    deadline = time.monotonic() + 30
    while len(SessionReader(temporary).hands()) < 60 and time.monotonic() < deadline:
        time.sleep(0.05)
    child.kill()
    child.wait(timeout=30)
    assert not path.exists() and temporary.exists()
    reader = SessionReader(temporary)
    reports = reader.hands()
    assert len(reports) >= 60 and reader.frame_count >= 60
    assert [r.time for r in reports] == [k / 30 for k in range(len(reports))]
    assert len(list(reader.frames())) == reader.frame_count
