"""forehand run: the live loop on a rendered simulated episode, its recording and its replay."""

from __future__ import annotations

import threading
import time

import numpy as np
import pytest

from forehand.cli.main import main
from forehand.hrc.arm.robot import Pause, SimulatedUR10e, Stop
from forehand.hrc.cell.workcell import Workcell
from forehand.hrc.live.capture import Capture
from forehand.hrc.live.frames import CameraOpenError, Frame, open_frames
from forehand.hrc.live.latency import LatencyLog
from forehand.hrc.live.runtime import LiveConfig, run_live
from forehand.hrc.live.wall_robot import WallClockSimulatedRobot
from forehand.hrc.perception.hands import HandReport
from forehand.hrc.runtime.clock import SimulatedClock

pytest.importorskip("mcap")

ALL_CHANNELS = ("/camera/image", "/hands/report", "/forecast/data", "/plan", "/robot/state",
                "/robot/command", "/supervisor/event", "/latency")  # fmt: skip


def _models_installed() -> bool:
    from forehand.hrc.perception.hand_models import model_status

    return all(status.verified for status in model_status())


needs_models = pytest.mark.skipif(not _models_installed(),
                                  reason="hand models not installed: run forehand models install")  # fmt: skip


@pytest.fixture(scope="module")
def episode_video(tmp_path_factory) -> str:
    """A rendered 12 s episode of the paper's cell at 10 fps, 320x240."""
    from forehand.hrc.sim.episode import save_episode
    from forehand.hrc.sim.people import generate_episode
    from forehand.hrc.sim.replay import replay_episode

    folder = tmp_path_factory.mktemp("episode")
    workcell = Workcell()
    save_episode(folder / "ep.npz", generate_episode(workcell, duration_s=12.0, fps=10.0, rng=3))
    replay_episode(folder / "ep.npz", folder / "ep.mp4", workcell, size=(320, 240))
    return str(folder / "ep.mp4")


@pytest.fixture(scope="module")
def fast_session(episode_video, tmp_path_factory) -> str:
    """forehand run as fast as possible on the rendered episode, recorded."""
    if not _models_installed():
        pytest.skip("hand models not installed: run forehand models install")
    out = tmp_path_factory.mktemp("run") / "session.mcap"
    assert main(["run", "--camera", episode_video, "--robot", "sim", "--fast",
                 "--record", str(out)]) == 0  # fmt: skip
    return str(out)


@needs_models
def test_run_on_a_rendered_episode_records_every_channel(fast_session):
    """A run on a rendered episode finishes with the video and records every channel."""
    from forehand.hrc.recording.reader import SessionReader

    reader = SessionReader(fast_session)
    reader.require(*ALL_CHANNELS)
    assert reader.frame_count == 120
    assert len(reader.hands()) == 120
    assert len(reader.forecasts()) == 12  # one a second
    kinds = [e.kind for e in reader.events()]
    assert kinds[0] == "start" and kinds[-1] == "end"
    assert reader.workcell == Workcell()


@needs_models
def test_replaying_the_recording_reproduces_its_plans(fast_session, tmp_path):
    """The session replayed through the loop makes the recorded plans (order, departure)."""
    from forehand.hrc.recording.reader import SessionReader

    again = tmp_path / "again.mcap"
    assert main(["run", "--camera", fast_session, "--fast", "--record", str(again)]) == 0
    before, after = SessionReader(fast_session).plans(), SessionReader(again).plans()
    assert len(before) == len(after) >= 10
    for (t0, state0, decision0), (t1, state1, decision1) in zip(before, after):
        assert t1 == pytest.approx(t0, abs=1e-6)
        assert decision1.order == decision0.order
        assert state1.remaining == state0.remaining
        if decision0.depart_at is None:
            assert decision1.depart_at is None
        else:
            assert decision1.depart_at == pytest.approx(decision0.depart_at, abs=1e-6)


@needs_models
def test_run_in_real_time_with_threads(episode_video, tmp_path, capsys):
    """In real time the capture, perception and forecast threads feed the loop for --seconds."""
    out = tmp_path / "live.mcap"
    tic = time.monotonic()
    assert main(["run", "--camera", episode_video, "--seconds", "3", "--record", str(out),
                 "--json"]) == 0  # fmt: skip
    assert 3.0 <= time.monotonic() - tic < 30.0
    import json

    summary = json.loads(capsys.readouterr().out)
    assert summary["frames"] >= 20  # 10 fps for 3 s, minus start-up
    assert summary["forecasts"] >= 2 and summary["plans"] >= 2
    stages = {row["stage"] for row in summary["latency_ms"]}
    assert {"capture_to_report", "perception", "forecast", "plan", "loop_interval"} <= stages
    from forehand.hrc.recording.reader import SessionReader

    SessionReader(out).require(*ALL_CHANNELS)


def test_a_camera_that_cannot_be_opened_is_a_clear_error(capsys):
    """A missing file or camera is an error naming it, with exit code 2."""
    assert main(["run", "--camera", "/no/such/video.mp4", "--fast"]) == 2
    assert "/no/such/video.mp4: no such file" in capsys.readouterr().err
    with pytest.raises(CameraOpenError, match="cannot be opened"):
        open_frames("/dev/video97")


def test_a_recording_already_there_is_not_overwritten(tmp_path, episode_video, capsys):
    """--record onto an existing file is refused without --overwrite, the file untouched."""
    out = tmp_path / "keep.mcap"
    out.write_bytes(b"mine")
    assert main(["run", "--camera", episode_video, "--fast", "--record", str(out)]) == 2
    assert "already there" in capsys.readouterr().err
    assert out.read_bytes() == b"mine"


def test_replaying_a_recording_without_hands_is_refused(tmp_path, capsys):
    """A recording without the hand reports cannot be replayed with --hands recorded."""
    from forehand.hrc.recording.writer import SessionRecorder

    path = tmp_path / "frames_only.mcap"
    with SessionRecorder(path, Workcell()) as recorder:
        for k in range(3):
            recorder.frame(k / 10, np.zeros((24, 32, 3), np.uint8))
    assert main(["run", "--camera", str(path), "--fast"]) == 2
    assert "/hands/report" in capsys.readouterr().err


# -- the runtime's parts, without models -----------------------------------------------------


class _Frames:
    """A synthetic file source of ``n`` blank frames at ``fps``."""

    live = False

    def __init__(self, n: int = 50, fps: float = 20.0) -> None:
        self.n, self.fps, self.name, self.k, self.closed = n, fps, "synthetic", 0, False

    def read(self):
        if self.k >= self.n:
            return None
        self.k += 1
        return Frame(self.k - 1, (self.k - 1) / self.fps, np.zeros((24, 32, 3), np.uint8))

    def close(self):
        self.closed = True


class _Hands:
    """A hand source with one hand resting on the table; raises ``fail`` at frame ``at``."""

    def __init__(self, at: int = -1, fail: type[BaseException] = RuntimeError) -> None:
        self.at, self.fail, self.count = at, fail, 0
        self.newest = HandReport.unseen(0.0)

    def process(self, image, t):
        if self.count == self.at:
            raise self.fail("perception broke")
        self.count += 1
        self.newest = HandReport(t, np.array([[0.0, -0.35, 0.03], [np.nan] * 3]),
                                 np.array([True, False]), np.array([0.9, 0.0]))  # fmt: skip
        return self.newest

    def read(self, now):
        return self.newest


class _LoggingRobot(SimulatedUR10e):
    """The simulated arm, remembering every call in order."""

    def __init__(self, workcell) -> None:
        super().__init__(workcell)
        self.calls: list[str] = []

    def send(self, command):
        self.calls.append(type(command).__name__)
        super().send(command)

    def disconnect(self):
        self.calls.append("disconnect")
        super().disconnect()


@pytest.mark.parametrize("fail", [KeyboardInterrupt, RuntimeError])
def test_an_interrupt_or_error_stops_the_arm_first_and_keeps_the_recording(tmp_path, fail):
    """Ctrl-C or an error mid-run: Stop is sent, then the robot disconnects, then the
    recording closes readable with its end event."""
    from forehand.hrc.recording.reader import SessionReader
    from forehand.hrc.recording.writer import SessionRecorder

    workcell = Workcell()
    robot = _LoggingRobot(workcell)
    path = tmp_path / "cut.mcap"
    recorder = SessionRecorder(path, workcell)
    frames = _Frames(100)
    call = lambda: run_live(workcell, frames, _Hands(at=30, fail=fail), robot, "reactive",  # noqa: E731
                            LiveConfig(realtime=False), recorder=recorder,
                            clock=SimulatedClock(robot))  # fmt: skip
    if fail is KeyboardInterrupt:
        run = call()
        assert run.interrupted and run.log is None
    else:
        with pytest.raises(RuntimeError, match="perception broke"):
            call()
    assert robot.calls[-2:] == ["Stop", "disconnect"]
    assert frames.closed
    reader = SessionReader(path)
    events = reader.events()
    assert events[-1].kind == "end"
    assert ("interrupted" if fail is KeyboardInterrupt else "perception broke") in events[-1].text
    assert reader.frame_count == 30


def test_a_fast_run_ends_with_its_frames():
    """Without a recorder, a fast run ends when the frames end, one loop step per frame."""
    workcell = Workcell()
    robot = SimulatedUR10e(workcell)
    run = run_live(workcell, _Frames(40), _Hands(), robot, "reactive", LiveConfig(realtime=False),
                   clock=SimulatedClock(robot))  # fmt: skip
    assert run.frames == 40
    assert len(run.log.times) == 41  # the step that found the end closes the run
    assert run.log.times[-1] == pytest.approx(40 / 20.0)
    assert run.plans >= 2


def test_the_capture_skips_frames_a_slow_consumer_missed():
    """A consumer slower than the camera gets the newest frame; the skipped ones are counted."""
    capture = Capture(_Frames(30, fps=1000.0), time.monotonic, ring=4, realtime=False).start()
    while not capture.ended:
        time.sleep(0.01)
    frame = capture.next_after(-1, timeout=1.0)
    assert frame.index == 29
    assert capture.frames_skipped == 29
    assert capture.next_after(29, timeout=0.05) is None and capture.finished


def test_a_file_plays_in_real_time():
    """A file released in real time takes its own duration."""
    tic = time.monotonic()
    capture = Capture(_Frames(10, fps=50.0), time.monotonic, realtime=True).start()
    index, seen = -1, 0
    while not capture.finished:
        frame = capture.next_after(index, timeout=0.5)
        if frame is not None:
            index, seen = frame.index, seen + 1
    assert 0.17 <= time.monotonic() - tic < 2.0  # 9 frame periods of 20 ms
    assert seen >= 5


def test_the_wall_clock_robot_moves_with_the_clock():
    """The simulated arm on a wall clock is where the simulated one is at the same time."""
    now = [0.0]
    workcell = Workcell()
    live = WallClockSimulatedRobot(workcell, lambda: now[0])
    reference = SimulatedUR10e(workcell)
    live.connect()
    reference.connect()
    from forehand.hrc.arm.robot import MoveJ
    from forehand.hrc.arm.travel import robot_poses

    target = robot_poses(workcell)[1]
    now[0] = 0.5
    live.send(MoveJ(target))
    reference.advance_to(0.5)
    reference.send(MoveJ(target))
    now[0] = 1.7
    reference.advance_to(1.7)
    obs = live.observe()
    assert obs.time == pytest.approx(1.7)
    np.testing.assert_allclose(obs.q, reference.q, atol=1e-12)
    assert [e.kind for e in obs.events] == ["start"] and obs.events[0].time == pytest.approx(0.5)


def test_latency_summary_has_a_row_per_stage():
    """The latency table gives count, median, p90 and max per stage in milliseconds."""
    log = LatencyLog()
    for v in (0.001, 0.002, 0.003, 0.010):
        log.add("plan", v)
    (row,) = log.summary()
    assert row["stage"] == "plan" and row["count"] == 4
    assert row["median_ms"] == pytest.approx(2.5) and row["max_ms"] == pytest.approx(10.0)


def test_live_config_refuses_a_forecast_slower_than_one_hertz():
    """Forecasts must come at least once a second."""
    with pytest.raises(ValueError, match="forecast_period"):
        LiveConfig(forecast_period=2.0)


def test_a_supervisor_hold_is_recorded_as_an_event(tmp_path):
    """A Pause the loop sends is recorded as a command and as a hold event."""
    from forehand.hrc.live.runtime import _RecordingRobot
    from forehand.hrc.recording.reader import SessionReader
    from forehand.hrc.recording.writer import SessionRecorder

    workcell = Workcell()
    path = tmp_path / "hold.mcap"
    with SessionRecorder(path, workcell) as recorder:
        robot = _RecordingRobot(SimulatedUR10e(workcell), recorder, lambda: 1.25)
        robot.connect()
        robot.send(Pause())
        robot.send(Stop())
    reader = SessionReader(path)
    assert [e.kind for e in reader.events()] == ["hold"]
    assert len(reader.commands()) == 2


def test_threads_are_daemons_so_a_hung_camera_cannot_hold_the_process():
    """The capture thread never keeps the interpreter alive."""
    capture = Capture(_Frames(1), time.monotonic)
    assert capture._thread.daemon and isinstance(capture._thread, threading.Thread)


@needs_models
def test_a_cell_fine_tunes_the_track_forecaster_on_its_own_sessions(fast_session, episode_video,
                                                                    tmp_path):  # fmt: skip
    """Two recorded sessions -> FHP clips and track data in one folder -> the shipped track
    forecaster fine-tuned on them -> a checkpoint for this cell that the live loop loads."""
    import torch

    from forehand.hrc.tracks.forecaster import TrackForecaster

    second = tmp_path / "second.mcap"
    assert main(["run", "--camera", episode_video, "--fast", "--planner", "reactive",
                 "--record", str(second)]) == 0  # fmt: skip
    tracks = tmp_path / "tracks"
    for session, clip in ((fast_session, 1), (second, 9)):  # 9: the validation session
        assert main(["fhp", "from-recording", str(session), "--out", str(tmp_path / f"fhp{clip}"),
                     "--clip-id", str(clip), "--tracks-dir", str(tracks)]) == 0  # fmt: skip
    assert sorted(p.name for p in tracks.iterdir()) == ["shift_1.npz", "shift_9.npz"]
    # the same session again into the shared folder is refused, nothing half-written
    assert main(["fhp", "from-recording", str(second), "--out", str(tmp_path / "again"),
                 "--clip-id", "9", "--tracks-dir", str(tracks)]) == 2  # fmt: skip
    assert not (tmp_path / "again").exists()
    cell = tmp_path / "cell.toml"
    cell.write_text(Workcell().to_toml())
    config = tmp_path / "train.toml"
    config.write_text("epochs = 1\nbatch_size = 16\nthreads = 1\n")
    run = tmp_path / "run"
    assert main(["tracks", "train", "--data", str(tracks), "--out", str(run), "--config",
                 str(config), "--workcell", str(cell), "--init", "track"]) == 0  # fmt: skip
    from forehand.hrc.tracks.forecaster import DEFAULT_TRACK_CHECKPOINT

    tuned = TrackForecaster(run / "best.pt", Workcell())
    shipped = TrackForecaster(DEFAULT_TRACK_CHECKPOINT, Workcell())
    from forehand.forecasting.track_model import TrackForecasterNet

    torch.manual_seed(0)
    fresh = TrackForecasterNet(shipped.model.config)

    def distance(a, b) -> float:
        return sum(float((x - y).abs().sum()) for x, y in
                   zip(a.state_dict().values(), b.state_dict().values()))  # fmt: skip

    # one epoch from the shipped weights: moved, but far nearer them than a fresh network is
    assert 0 < distance(tuned.model, shipped.model) < 0.2 * distance(fresh, shipped.model)
    assert tuned.model.config == shipped.model.config


def test_the_separation_distance_assumes_the_frame_period_plus_the_plan_budget():
    """Live, the supervisor's period is a camera frame plus the time a replan may take."""
    config = LiveConfig(plan_budget=0.1, perception_latency=0.04)
    separation = config.separation(15.0)
    assert separation.supervisor_period == pytest.approx(1 / 15 + 0.1)
    assert separation.perception_latency == 0.04
    with pytest.raises(ValueError, match="plan_budget"):
        LiveConfig(plan_budget=-1.0)


def test_a_replan_that_holds_the_supervisor_too_long_is_counted_and_recorded(monkeypatch, tmp_path):
    """A plan slower than the budget makes a late loop step, counted and recorded."""
    import forehand.hrc.live.runtime as runtime
    from forehand.hrc.recording.reader import SessionReader
    from forehand.hrc.recording.writer import SessionRecorder

    real = runtime.live_planner

    class Slow:
        def __init__(self, planner):
            self.planner, self.calls, self.name = planner, 0, "slow"

        def plan(self, state):
            self.calls += 1
            if self.calls == 3:  # (1: the warm-up's throwaway planner is another instance)
                time.sleep(0.3)
            return self.planner.plan(state)

    monkeypatch.setattr(runtime, "live_planner", lambda *a, **k: Slow(real(*a, **k)))
    workcell = Workcell()
    path = tmp_path / "late.mcap"
    recorder = SessionRecorder(path, workcell)
    from forehand.hrc.runtime.clock import WallClock

    clock = WallClock.from_now()
    robot = WallClockSimulatedRobot(workcell, clock.now)
    config = LiveConfig(seconds=1.5, planning_period=0.2, plan_budget=0.1)
    run = run_live(workcell, _Frames(40, fps=20.0), _Hands(), robot, "reactive", config,
                   recorder=recorder, clock=clock)  # fmt: skip
    assert run.late_steps >= 1
    assert any(e.kind == "late" for e in SessionReader(path).events())
