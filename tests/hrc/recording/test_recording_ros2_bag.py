"""ROS 2 bags from session recordings: read back with rosbags, counts, times and values exact."""

from __future__ import annotations

import subprocess
import sys
from collections import defaultdict

import numpy as np
import pytest
import yaml

pytest.importorskip("rosbags")
pytest.importorskip("mcap")
pytest.importorskip("foxglove_schemas_protobuf")
pytest.importorskip("cv2")

from mcap.reader import make_reader  # noqa: E402
from mcap.writer import Writer as McapWriter  # noqa: E402
from recording_fixtures import SIZE, write_session  # noqa: E402
from rosbags.rosbag2 import Reader  # noqa: E402

from forehand.hrc.arm.ur10e import forward_kinematics  # noqa: E402
from forehand.hrc.recording import channels as ch  # noqa: E402
from forehand.hrc.recording import ros2_bag as rb  # noqa: E402
from forehand.hrc.recording.images import camera_for_size  # noqa: E402
from forehand.hrc.recording.ros2_messages import TYPESTORE  # noqa: E402

# bag topic -> the recording channel whose messages it carries one for one
SOURCE_OF = {
    rb.IMAGE: ch.CAMERA_IMAGE, rb.CAMERA_INFO: ch.CAMERA_IMAGE,  # a camera_info with each frame
    rb.HANDS[0]: ch.HAND_REPORT, rb.HANDS[1]: ch.HAND_REPORT, rb.FORECAST: ch.FORECAST_DATA,
    rb.JOINT_STATES: ch.ROBOT_STATE, rb.TF: ch.ROBOT_STATE, rb.ROSOUT: ch.SUPERVISOR_EVENT,
    rb.DIAGNOSTICS: ch.LATENCY,
}  # fmt: skip


@pytest.fixture(scope="module")
def session(tmp_path_factory):
    path = tmp_path_factory.mktemp("session") / "session.mcap"
    return path, write_session(path, seconds=6.0)


@pytest.fixture(scope="module", params=rb.STORAGES)
def bag(request, session, tmp_path_factory):
    """(export report, {topic: [(bag time, message)]}, connections by topic) of each storage."""
    path, _ = session
    out = tmp_path_factory.mktemp("bags") / "bag"
    report = rb.export_ros2_bag(path, out, storage=request.param)
    messages = defaultdict(list)
    with Reader(report.path) as reader:
        connections = {c.topic: c for c in reader.connections}
        for connection, ns, data in reader.messages():
            message = TYPESTORE.deserialize_cdr(data, connection.msgtype)
            messages[connection.topic].append((ns, message))
    return report, messages, connections


def _log_times(path) -> dict[str, list[int]]:
    """The recording's MCAP log times per channel, read with the mcap library itself."""
    times = defaultdict(list)
    with open(path, "rb") as handle:
        for _, channel, message in make_reader(handle).iter_messages(log_time_order=False):
            times[channel.topic].append(message.log_time)
    return times


def test_every_topic_has_its_channel_s_count_and_log_times(session, bag):
    """Each bag topic holds one message per message of its recording channel, at the same
    nanosecond, with the header stamp equal to the bag time; the workcell's topics one each."""
    path, _ = session
    report, messages, connections = bag
    times = _log_times(path)
    for topic, source in SOURCE_OF.items():
        bag_times = [ns for ns, _ in messages[topic]]
        assert len(bag_times) == len(times[source]) > 0, topic
        assert sorted(bag_times) == sorted(times[source]), topic
        assert report.messages[topic] == len(bag_times)
    for topic in (rb.TF_STATIC, rb.CELL):
        assert [ns for ns, _ in messages[topic]] == [0]
    for topic, items in messages.items():
        for ns, message in items:
            stamp = message.stamp if topic == rb.ROSOUT else (
                message.transforms[0].header.stamp if topic in (rb.TF, rb.TF_STATIC) else
                message.markers[0].header.stamp if topic in (rb.FORECAST, rb.CELL) else
                message.header.stamp)  # fmt: skip
            assert stamp.sec * 1_000_000_000 + stamp.nanosec == ns, topic
    assert connections[rb.IMAGE].msgtype == "sensor_msgs/msg/CompressedImage"
    assert connections[rb.CAMERA_INFO].msgtype == "sensor_msgs/msg/CameraInfo"
    assert connections[rb.HANDS[0]].msgtype == "geometry_msgs/msg/PoseArray"
    assert connections[rb.FORECAST].msgtype == "visualization_msgs/msg/MarkerArray"
    assert connections[rb.JOINT_STATES].msgtype == "sensor_msgs/msg/JointState"
    assert connections[rb.TF_STATIC].msgtype == "tf2_msgs/msg/TFMessage"
    assert set(report.not_exported) == {ch.PLAN, ch.ROBOT_COMMAND}


def test_values_round_trip_exactly(session, bag):
    """Joint positions and velocities, palm positions (and which hand is seen), the camera's
    intrinsics, the JPEG bytes, forecast key points, latencies and events: bit for bit."""
    path, recorded = session
    _, messages, _ = bag
    for (_, joints), obs in zip(messages[rb.JOINT_STATES], recorded.robot, strict=True):
        assert joints.position.tobytes() == np.asarray(obs.q, np.float64).tobytes()
        assert joints.velocity.tobytes() == np.asarray(obs.qd, np.float64).tobytes()
        assert joints.name[0] == "shoulder_pan_joint" and len(joints.name) == 6
    lefts, rights = messages[rb.HANDS[0]], messages[rb.HANDS[1]]
    for (_, left), (_, right), report in zip(lefts, rights, recorded.hands, strict=True):
        for h, poses in enumerate((left, right)):
            assert len(poses.poses) == int(report.visible[h])
            if report.visible[h]:
                p = poses.poses[0].position
                assert (p.x, p.y, p.z) == tuple(report.positions_m[h])
    assert any(len(left.poses) == 0 for _, left in lefts)  # the fixture's missed left hand
    K = camera_for_size(recorded.workcell.camera, SIZE).K.copy()
    K[:2, 2] -= 0.5  # ROS's pixel centres are at integers
    _, info = messages[rb.CAMERA_INFO][0]
    assert info.k.tobytes() == K.ravel().tobytes()
    assert (info.height, info.width, info.distortion_model) == (*SIZE, "plumb_bob")
    jpegs = _jpegs(path)
    assert [bytes(image.data) for _, image in messages[rb.IMAGE]] == jpegs
    assert messages[rb.IMAGE][0][1].format == "jpeg"
    for (_, markers), (_, forecast) in zip(messages[rb.FORECAST], recorded.forecasts, strict=True):
        assert markers.markers[0].action == markers.markers[0].DELETEALL
        strip = markers.markers[1]
        assert [(q.x, q.y) for q in strip.points] == [tuple(v) for v in forecast.positions_m[0]]
    seconds = [float(d.status[0].values[0].value) for _, d in messages[rb.DIAGNOSTICS]]
    assert seconds == [s for _, _, s in recorded.latencies]
    logs = [(m.name, m.msg, m.level) for _, m in messages[rb.ROSOUT]]
    assert logs == [("pause", "pause at 90", 30), ("resume", "resume at 120", 20)]


def _jpegs(path) -> list[bytes]:
    from foxglove_schemas_protobuf.CompressedImage_pb2 import CompressedImage

    with open(path, "rb") as handle:
        return [CompressedImage.FromString(m.data).data
                for _, c, m in make_reader(handle).iter_messages(topics=[ch.CAMERA_IMAGE],
                                                                 log_time_order=False)]  # fmt: skip


def _matrix(transform) -> np.ndarray:
    q, t = transform.rotation, transform.translation
    w, x, y, z = q.w, q.x, q.y, q.z
    M = np.eye(4)
    M[:3, :3] = [[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                 [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                 [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]]  # fmt: skip
    M[:3, 3] = t.x, t.y, t.z
    return M


def test_frames_put_the_camera_and_the_arm_where_the_cell_has_them(session, bag):
    """A table point projected through /tf_static's camera pose and the CameraInfo lands on
    the recording camera's pixel (less ROS's half pixel); UR's base under base_link and the
    UR10e's kinematics from /joint_states reach /tf's measured flange pose."""
    _, recorded = session
    _, messages, _ = bag
    _, static = messages[rb.TF_STATIC][0]
    frames = {t.child_frame_id: _matrix(t.transform) for t in static.transforms}
    assert {t.header.frame_id for t in static.transforms} == {"world"}
    _, info = messages[rb.CAMERA_INFO][0]
    points = np.array([[0.1, -0.2, 0.0], [-0.3, 0.1, 0.05]])
    in_camera = (np.linalg.inv(frames["camera"]) @ np.c_[points, np.ones(2)].T)[:3].T
    pixels = in_camera @ info.k.reshape(3, 3).T
    expected = camera_for_size(recorded.workcell.camera, SIZE).project(points) - 0.5
    np.testing.assert_allclose(pixels[:, :2] / pixels[:, 2:], expected, atol=1e-9)
    base = frames["base_link"] @ np.diag([-1.0, -1.0, 1.0, 1.0])  # base_link -> UR's base
    for (_, tf), (_, joints) in zip(messages[rb.TF], messages[rb.JOINT_STATES], strict=True):
        tool = _matrix(tf.transforms[0].transform)
        assert tf.transforms[0].child_frame_id == "tool0_measured"
        np.testing.assert_allclose(forward_kinematics(joints.position, base), tool, atol=1e-9)


def test_the_bag_is_one_humble_reads(bag):
    """Metadata version 8 with every topic's QoS as a string (Humble's reader takes a string),
    and /tf_static offered transient-local so tf2's static listener gets it."""
    report, _, _ = bag
    metadata = yaml.safe_load((report.path / "metadata.yaml").read_text())
    info = metadata["rosbag2_bagfile_information"]
    assert info["version"] == 8 and info["storage_identifier"] == report.storage
    topics = {t["topic_metadata"]["name"]: t["topic_metadata"]
              for t in info["topics_with_message_count"]}  # fmt: skip
    assert all(isinstance(t["offered_qos_profiles"], str) for t in topics.values())
    assert yaml.safe_load(topics[rb.TF_STATIC]["offered_qos_profiles"])[0]["durability"] == 1
    assert "[[workpieces]]" in info["custom_data"]["forehand.workcell"]
    assert sorted(p.name for p in report.path.iterdir()) == sorted(
        ["metadata.yaml", f"bag.{'db3' if report.storage == 'sqlite3' else 'mcap'}"])
    if report.storage == "sqlite3":  # the queries Humble's sqlite3 plugin reads a bag with
        import sqlite3

        with sqlite3.connect(report.path / "bag.db3") as db:
            rows = db.execute("SELECT name, type, serialization_format, offered_qos_profiles "
                              "FROM topics ORDER BY id").fetchall()  # fmt: skip
            assert {name for name, *_ in rows} == set(report.messages)
            count = db.execute("SELECT COUNT(*) FROM messages JOIN topics ON "
                               "messages.topic_id = topics.id").fetchone()[0]  # fmt: skip
            assert count == sum(report.messages.values())


def test_each_frame_gets_the_camera_info_of_its_own_size(tmp_path):
    """Frames of two sizes in turn (a downscaling recorder): each frame's CameraInfo is the
    calibration of its size, read from its JPEG header, not the last one recorded."""
    from forehand.hrc.cell.workcell import Workcell
    from forehand.hrc.recording.writer import SessionRecorder

    path = tmp_path / "sizes.mcap"
    sizes = [(120, 160), (240, 320), (120, 160), (240, 320), (240, 320)]
    with SessionRecorder(path, Workcell()) as recorder:
        for k, size in enumerate(sizes):
            recorder.frame(k / 10, np.zeros((*size, 3), np.uint8))
    report = rb.export_ros2_bag(path, tmp_path / "bag")
    assert report.messages[rb.CAMERA_INFO] == len(sizes)
    with Reader(report.path) as reader:
        infos = [TYPESTORE.deserialize_cdr(data, c.msgtype) for c, _, data in reader.messages()
                 if c.topic == rb.CAMERA_INFO]  # fmt: skip
    assert [(i.height, i.width) for i in infos] == sizes
    assert infos[1].k[0] == 2 * infos[0].k[0]  # fx scales with the width


@pytest.mark.parametrize("size", [(120, 160), (481, 641), (1, 1)])
def test_jpeg_size_reads_the_frame_header(size):
    """(height, width) from the SOF marker equals the encoded image's; not a JPEG is refused."""
    from forehand.hrc.recording.images import encode_jpeg

    assert rb.jpeg_size(encode_jpeg(np.zeros((*size, 3), np.uint8))) == size
    with pytest.raises(ValueError, match="not a JPEG"):
        rb.jpeg_size(b"\x89PNG\r\n\x1a\n")


# -- bad input ---------------------------------------------------------------------------------


def _copy(source, target, drop: str | None = None, spoil: str | None = None) -> None:
    """Copy a recording leaving out channel ``drop`` and with ``spoil``'s first payload
    broken (not JSON), attachments and metadata kept."""
    with open(source, "rb") as handle:
        reader = make_reader(handle)
        with open(target, "wb") as out:
            writer = McapWriter(out)
            writer.start()
            ids, spoilt = {}, False
            for schema, channel, message in reader.iter_messages(log_time_order=False):
                if channel.topic == drop:
                    continue
                if channel.topic not in ids:
                    schema_id = writer.register_schema(schema.name, schema.encoding, schema.data)
                    ids[channel.topic] = writer.register_channel(
                        channel.topic, channel.message_encoding, schema_id)  # fmt: skip
                data = message.data
                if channel.topic == spoil and not spoilt:
                    data, spoilt = b"{not json", True
                writer.add_message(ids[channel.topic], message.log_time, data, message.publish_time)
            for attachment in reader.iter_attachments():
                writer.add_attachment(attachment.create_time, attachment.log_time, attachment.name,
                                      attachment.media_type, attachment.data)  # fmt: skip
            writer.finish()


def test_bad_recordings_are_refused_naming_the_file_and_channel(session, tmp_path):
    """Not an MCAP; an MCAP without the workcell; frames without their calibration; a broken
    message (named by channel and index, and no bag or temporary folder left behind)."""
    path, _ = session
    text = tmp_path / "notes.mcap"
    text.write_text("not a recording")
    with pytest.raises(ValueError, match=r"notes\.mcap: not an MCAP"):
        rb.export_ros2_bag(text, tmp_path / "a")
    foreign = tmp_path / "foreign.mcap"
    with open(foreign, "wb") as out:
        writer = McapWriter(out)
        writer.start()
        writer.add_message(writer.register_channel("/chatter", "json", 0), 0, b"{}", 0)
        writer.finish()
    missing = r"foreign\.mcap: the recording has no /workcell \(it has: /chatter\)"
    with pytest.raises(ValueError, match=missing):
        rb.export_ros2_bag(foreign, tmp_path / "b")
    blind = tmp_path / "uncalibrated.mcap"
    _copy(path, blind, drop=ch.CAMERA_CALIBRATION)
    missing = r"uncalibrated\.mcap: .*camera frames but no /camera/calibration"
    with pytest.raises(ValueError, match=missing):
        rb.export_ros2_bag(blind, tmp_path / "c")
    broken = tmp_path / "broken.mcap"
    _copy(path, broken, spoil=ch.ROBOT_STATE)
    with pytest.raises(ValueError, match=r"broken\.mcap: /robot/state message 0: "):
        rb.export_ros2_bag(broken, tmp_path / "d")
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(
        ["notes.mcap", "foreign.mcap", "uncalibrated.mcap", "broken.mcap"])
    with pytest.raises(ValueError, match="storage must be one of sqlite3, mcap"):
        rb.export_ros2_bag(path, tmp_path / "e", storage="db3")


def test_an_existing_output_is_replaced_only_when_asked_and_only_if_a_bag(session, tmp_path):
    """OUT there: refused without overwrite (untouched); with it a bag is replaced, while a
    folder holding other files or a file is never removed."""
    path, _ = session
    out = tmp_path / "bag"
    first = rb.export_ros2_bag(path, out)
    with pytest.raises(FileExistsError, match=r"without --overwrite.*'.*bag'"):
        rb.export_ros2_bag(path, out, storage="mcap")
    assert (out / "bag.db3").is_file() and not (out / "bag.mcap").exists()
    second = rb.export_ros2_bag(path, out, storage="mcap", overwrite=True)
    assert sorted(p.name for p in out.iterdir()) == ["bag.mcap", "metadata.yaml"]
    assert second.messages == first.messages
    mine = tmp_path / "mine"
    mine.mkdir()
    (mine / "thesis.tex").write_text("keep me")
    with pytest.raises(FileExistsError, match=r"not a ROS 2 bag \(no metadata\.yaml\)"):
        rb.export_ros2_bag(path, mine, overwrite=True)
    assert (mine / "thesis.tex").read_text() == "keep me"
    plain = tmp_path / "plain"
    plain.write_text("x")
    with pytest.raises(FileExistsError, match="not a ROS 2 bag folder"):
        rb.export_ros2_bag(path, plain, overwrite=True)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["bag", "mine", "plain"]


def test_a_cut_recording_exports_what_it_holds(tmp_path):
    """A recording whose writer never finished (cut mid-file) gives a bag of the messages
    before the cut, and the report says it was cut."""
    path = tmp_path / "whole.mcap"
    write_session(path, seconds=2.0, flush_seconds=1e-4)
    cut = tmp_path / "cut.mcap"
    data = path.read_bytes()
    cut.write_bytes(data[: len(data) * 2 // 3])
    report = rb.export_ros2_bag(cut, tmp_path / "bag")
    assert report.truncated
    from forehand.hrc.recording.reader import SessionReader

    kept = SessionReader(cut)
    assert report.messages[rb.HANDS[0]] == len(kept.hands()) > 0
    assert report.messages[rb.IMAGE] == kept.frame_count


def test_cli_exports_and_says_what_is_wrong(session, tmp_path):
    """forehand recording export writes the bag and lists its topics; an existing OUT and a
    file that is not a recording exit 2 with one line naming them."""
    path, _ = session
    out = tmp_path / "session_bag"
    run = [sys.executable, "-m", "forehand.cli.main", "recording", "export", str(path),
           "--ros2", str(out)]  # fmt: skip
    done = subprocess.run(run, capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    assert f"wrote {out} (sqlite3, " in done.stdout
    assert "/camera/image/compressed: 60" in done.stdout
    assert "not exported (no standard message): /plan, /robot/command" in done.stdout
    again = subprocess.run(run, capture_output=True, text=True, timeout=120)
    assert again.returncode == 2 and "session_bag" in again.stderr and "--overwrite" in again.stderr
    assert len(again.stderr.strip().splitlines()) == 1
    done = subprocess.run(run + ["--overwrite", "--storage", "mcap"], capture_output=True,
                          text=True, timeout=120)  # fmt: skip
    assert done.returncode == 0 and (out / "session_bag.mcap").is_file()
    bad = tmp_path / "bad.mcap"
    bad.write_text("no")
    run[5] = str(bad)
    done = subprocess.run(run, capture_output=True, text=True, timeout=120)
    assert done.returncode == 2 and "bad.mcap: not an MCAP" in done.stderr
