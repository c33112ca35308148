"""forehand run --foxglove: the session's channels over the Foxglove WebSocket protocol, live."""

from __future__ import annotations

import contextlib
import io
import json
import socket
import threading
import time

import numpy as np
import pytest

pytest.importorskip("foxglove")
pytest.importorskip("websockets")
pytest.importorskip("mcap")

from forehand.cli.main import main  # noqa: E402
from forehand.hrc.arm.robot import MoveJ, SimulatedUR10e  # noqa: E402
from forehand.hrc.cell.workcell import Workcell  # noqa: E402
from forehand.hrc.live.foxglove_probe import probe  # noqa: E402
from forehand.hrc.live.foxglove_view import FoxgloveView, LiveViewError, parse_address  # noqa: E402
from forehand.forecasting.forecast import HandForecast  # noqa: E402
from forehand.hrc.perception.hands import HandReport  # noqa: E402
from forehand.hrc.planning.contract import PlanDecision, PlanningState  # noqa: E402
from forehand.hrc.recording import channels as ch  # noqa: E402
from forehand.hrc.recording.messages import Message, channel_specs  # noqa: E402
from forehand.hrc.recording.reader import SessionReader  # noqa: E402
from forehand.hrc.recording.writer import SessionRecorder  # noqa: E402


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class _Probe:
    """A Foxglove client in a thread, subscribed to every channel until stopped."""

    def __init__(self, url: str) -> None:
        self.stop, self.ready, self.result = threading.Event(), threading.Event(), None
        self.thread = threading.Thread(target=self._run, args=(url,), daemon=True)
        self.thread.start()

    def _run(self, url: str) -> None:
        self.result = probe(url, self.stop, ready=self.ready)

    def finish(self):
        self.stop.set()
        self.thread.join(10.0)
        return self.result


# -- addresses ---------------------------------------------------------------------------------


@pytest.mark.parametrize("text, expected", [
    ("8765", ("127.0.0.1", 8765)), ("0.0.0.0:9000", ("0.0.0.0", 9000)),
    ("localhost:0", ("localhost", 0)), ("[::1]:8765", ("::1", 8765)),
])  # fmt: skip
def test_an_address_is_host_and_port_with_loopback_by_default(text, expected):
    assert parse_address(text) == expected


@pytest.mark.parametrize("text, says", [
    ("", "the port must be a number"), ("abc", "the port must be a number"),
    ("host:", "the port must be a number"), ("host:70000", "in 0-65535"),
    (":8765", "no host before ':'"), ("::1:8765", "IPv6 host goes in brackets"),
    ("host:-1", "the port must be a number"),
])  # fmt: skip
def test_a_bad_address_is_refused_naming_it(text, says):
    with pytest.raises(LiveViewError, match=f"--foxglove {text!r}: .*{says}"):
        parse_address(text)


def test_a_bad_address_stops_the_run_before_the_camera_opens(capsys):
    """The address is checked before anything opens: the error is the address, not the
    missing camera, on one line, exit 2."""
    assert main(["run", "--camera", "/no/such.mp4", "--foxglove", "host:port"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err == ["forehand run: error: --foxglove 'host:port': the port must be a number in "
                   "0-65535 (expected [HOST:]PORT)"]  # fmt: skip


def test_a_port_in_use_is_one_clear_line_and_nothing_is_written(tmp_path, capsys):
    """Another program on the port: exit 2 with one line naming it; no recording appears
    (nor a temporary one)."""
    video = tmp_path / "still.mp4"
    _write_video(video)
    with socket.socket() as taken:
        taken.bind(("127.0.0.1", 0))
        taken.listen()
        port = taken.getsockname()[1]
        code = main(["run", "--camera", str(video), "--fast", "--hands", "mediapipe",
                     "--planner", "reactive", "--record", str(tmp_path / "s.mcap"),
                     "--foxglove", f"127.0.0.1:{port}"])  # fmt: skip
    assert code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err[-1] == (f"forehand run: error: --foxglove 127.0.0.1:{port}: port {port} is in use "
                       "(another viewer or server?); pick another port")  # fmt: skip
    assert sorted(p.name for p in tmp_path.iterdir()) == ["still.mp4"]


def _write_video(path, frames: int = 4) -> None:
    import cv2

    writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"mp4v"), 10.0, (320, 240))
    for _ in range(frames):  # the size of the default cell's camera
        writer.write(np.zeros((240, 320, 3), np.uint8))
    writer.release()


# -- the view as a sink ------------------------------------------------------------------------


def _session(recorder, workcell) -> None:
    """A little of every kind, as the runtime records it."""
    from forehand.hrc.arm.travel import robot_poses

    robot = SimulatedUR10e(workcell)
    robot.connect()
    rng = np.random.default_rng(0)
    recorder.event(0.0, "start", "test")
    robot.send(MoveJ(robot_poses(workcell)[1]))
    recorder.command(0.0, MoveJ(robot_poses(workcell)[1]))
    for k in range(10):
        t = k / 10
        recorder.frame(t, rng.integers(0, 255, (48, 64, 3), dtype=np.uint8))
        recorder.hands(HandReport(t, np.array([[0.1, -0.3, 0.03], [np.nan] * 3]),
                                  np.array([True, False]), np.array([0.9, 0.0])))  # fmt: skip
        robot.advance_to(t)
        recorder.robot(robot.observe())
        recorder.latency(t, "perception", 0.01 * k)
    points = np.array([[0.1, -0.3], [0.1, -0.25], [0.1, -0.2], [0.1, -0.15], [0.1, -0.1]])
    points = np.stack([points, np.full((5, 2), np.nan)])
    forecast = HandForecast(
        t0=0.5, key_offsets=np.array([1, 16, 31, 46, 61]) / 30.0,
        positions_px=np.where(np.isnan(points), np.nan, 20.0), existence=np.full((2, 5), 0.5),
        contact_probability=0.2, frame_size=(48, 64), positions_m=points,
    )  # fmt: skip
    recorder.forecast(0.5, forecast)
    state = PlanningState(0.5, 0, (1, 2, 3), np.full((2, 3), np.nan), forecast, robot.q)
    recorder.plan(0.5, state, PlanDecision((3, 2, 1), (1.0, 2.0, 3.0), (), None, False, "test"))
    recorder.event(1.0, "end", "finished")


def test_the_view_serves_every_channel_with_the_recordings_bytes(tmp_path):
    """A client subscribed to a recorder with a view gets every channel the file has, each
    message byte for byte what the file holds (one encoding, two sinks), the latched cell
    scene too although it was published before the client came; the view's counts go into
    the file as a metadata record."""
    workcell = Workcell()
    view = FoxgloveView("127.0.0.1", 0)
    path = tmp_path / "s.mcap"
    recorder = SessionRecorder(path, workcell)
    recorder.add_sink(view)
    client = _Probe(view.url)
    assert client.ready.wait(10.0)
    time.sleep(0.2)  # the subscription reaches the server
    _session(recorder, workcell)
    time.sleep(0.5)
    recorder.close()
    got = client.finish()
    reader = SessionReader(path)
    assert set(got.advertised) == set(channel_specs())
    for topic, info in reader.channels.items():
        assert got.advertised[topic]["schemaName"] == info.schema_name
        assert got.advertised[topic]["encoding"] == info.message_encoding
        recorded = reader.raw(topic) if topic != ch.CAMERA_IMAGE else None
        if recorded is not None:
            assert got.payloads[topic] == recorded, topic
        else:
            assert len(got.payloads[topic]) == reader.frame_count == 10
    assert got.log_times[ch.LATENCY] == [round(k / 10 * 1e9) for k in range(10)]
    assert set(reader.channels) == set(channel_specs())  # every kind was recorded
    record = reader.metadata_records["forehand.live_view"]
    assert record["dropped"] == "0" and record["clients"] == "1"
    assert int(record["written"]) == sum(info.messages for info in reader.channels.values())


class _BlockedChannel:
    """A channel whose send blocks until released: a viewer that does not keep up."""

    def __init__(self) -> None:
        self.entered, self.release, self.sent = threading.Event(), threading.Event(), []

    def log(self, data, log_time=None):
        self.entered.set()
        self.release.wait(10.0)
        self.sent.append(data)


def test_a_full_queue_drops_its_oldest_and_counts_them_without_waiting():
    """While the sender is stuck, writes return at once; past the queue's size the oldest
    messages are dropped and counted per channel; the newest ones are sent."""
    view = FoxgloveView("127.0.0.1", 0, queue_messages=4)
    blocked = _BlockedChannel()
    view._channels[ch.LATENCY] = blocked
    view.write(Message(ch.LATENCY, 0.0, b"0"))
    assert blocked.entered.wait(5.0)  # the sender holds message 0
    tic = time.perf_counter()
    for k in range(1, 10):
        view.write(Message(ch.LATENCY, k / 10, str(k).encode()))
    assert time.perf_counter() - tic < 0.05
    assert view.counts.dropped == {ch.LATENCY: 5} and view.counts.written == 10
    blocked.release.set()
    view.close()
    assert blocked.sent == [b"0", b"6", b"7", b"8", b"9"]
    assert view.counts.sent == 5 and view.counts.summary()["dropped"] == 5


def test_the_shipped_layout_is_the_modules_and_names_only_session_channels():
    """configs/foxglove_layout.json is what foxglove_layout builds, and every topic it shows
    is a channel of the session."""
    from pathlib import Path

    from forehand.hrc.live.foxglove_layout import layout_json, topics_used

    shipped = Path(__file__).parents[3] / "configs" / "foxglove_layout.json"
    assert shipped.read_text() == layout_json()
    used = topics_used(json.loads(shipped.read_text()))
    assert used <= set(channel_specs())
    assert {ch.CAMERA_IMAGE, ch.CAMERA_HANDS, ch.CAMERA_FORECAST, ch.CELL_SCENE, ch.ROBOT_ARM,
            ch.HANDS_SCENE, ch.FORECAST_SCENE, ch.PLAN, ch.LATENCY} <= used  # fmt: skip


# -- forehand run --------------------------------------------------------------------------------


def _models_installed() -> bool:
    from forehand.hrc.perception.hand_models import model_status

    return all(status.verified for status in model_status())


@pytest.fixture(scope="module")
def episode_video(tmp_path_factory) -> str:
    """A rendered 6 s episode of the paper's cell at 10 fps, 320x240."""
    from forehand.hrc.sim.episode import save_episode
    from forehand.hrc.sim.people import generate_episode
    from forehand.hrc.sim.replay import replay_episode

    folder = tmp_path_factory.mktemp("episode")
    workcell = Workcell()
    save_episode(folder / "ep.npz", generate_episode(workcell, duration_s=6.0, fps=10.0, rng=3))
    replay_episode(folder / "ep.npz", folder / "ep.mp4", workcell, size=(320, 240))
    return str(folder / "ep.mp4")


@pytest.mark.skipif(not _models_installed(),
                    reason="hand models not installed: run forehand models install")  # fmt: skip
def test_a_client_receives_every_channel_during_a_live_run(episode_video, tmp_path):
    """forehand run in real time with --foxglove and --record: a client subscribed from the
    start receives every channel the recording has, as many messages as it holds, and the
    summary and the recording say nothing was dropped."""
    port = _free_port()
    client = _Probe(f"ws://127.0.0.1:{port}")
    out = tmp_path / "live.mcap"
    buffer = io.StringIO()
    with contextlib.redirect_stdout(buffer):
        code = main(["run", "--camera", episode_video, "--seconds", "4", "--record", str(out),
                     "--foxglove", f"127.0.0.1:{port}", "--json"])  # fmt: skip
    got = client.finish()
    assert code == 0
    summary = json.loads(buffer.getvalue())
    view = summary["live_view"]
    assert view["url"] == f"ws://127.0.0.1:{port}" and view["dropped"] == 0
    assert view["clients"] == 1
    reader = SessionReader(out)
    recorded = {topic: info.messages for topic, info in reader.channels.items()}
    assert set(recorded) == set(channel_specs())
    counts = got.counts()
    # subscribed before the loop started: every message; the cell's scene, published before
    # any client could be there, comes on subscribing (and may come twice)
    assert counts.pop(ch.CELL_SCENE) >= 1 and recorded.pop(ch.CELL_SCENE) == 1
    assert counts == recorded
    assert reader.metadata_records["forehand.live_view"]["dropped"] == "0"


def test_a_view_without_a_recording_serves_the_run_alone(tmp_path, capsys):
    """--foxglove without --record: the run publishes to the view only (nothing is written),
    says where it serves, and its summary counts what the view sent and dropped."""
    video = tmp_path / "still.mp4"
    _write_video(video, frames=6)
    assert main(["run", "--camera", str(video), "--fast", "--planner", "reactive",
                 "--foxglove", "127.0.0.1:0"]) == 0  # fmt: skip
    out, err = capsys.readouterr()
    assert "live view: ws://127.0.0.1:" in err
    (line,) = [text for text in out.splitlines() if text.startswith("live view:")]
    assert line.endswith("to 0 client(s), 0 dropped")
    sent = int(line.split()[2])
    assert sent >= 6 * 5  # per frame: image, hands report, scene and annotation, robot, ...
    assert sorted(p.name for p in tmp_path.iterdir()) == ["still.mp4"]
