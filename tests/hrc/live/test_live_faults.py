"""Faults in a live run on the fake UR controller: the controller killed mid-move, the camera
ending or stalling, a forecast worker that raises, perception slower than the cell assumes."""

from __future__ import annotations

import json
import sys
import threading
import time
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from forehand.cli.main import main
from forehand.hrc.cell.workcell import Workcell
from forehand.hrc.live.frames import Frame
from forehand.hrc.perception.hands import HandReport

sys.path.insert(0, str(Path(__file__).resolve().parent))
from ur_on_fake import ur_on_fake  # noqa: E402

pytest.importorskip("mcap")

FPS = 10.0


def _session(path: Path, seconds: float, workcell: Workcell | None = None) -> str:
    """A recorded session of ``seconds`` of small frames at 10 fps, no hand in view: what
    ``--camera SESSION.mcap`` replays (frames and the recorded hand reports)."""
    from forehand.hrc.recording.writer import SessionRecorder

    with SessionRecorder(path, workcell or Workcell(), metadata={"fps": repr(FPS)}) as recorder:
        for k in range(int(round(seconds * FPS))):
            t = k / FPS
            recorder.frame(t, np.full((48, 64, 3), 90, np.uint8))
            recorder.hands(HandReport.unseen(t))
    return str(path)


class _LiveStream:
    """A recorded session's frames as a live camera delivers them: ``read`` blocks until each
    frame's time (from the first read), ``stall`` (start s, seconds) blocks once for that
    long, ``end_at`` (s) ends the stream there (a camera unplugged)."""

    live = True

    def __init__(self, inner, stall: tuple[float, float] | None = None,
                 end_at: float | None = None) -> None:  # fmt: skip
        self.inner, self.stall, self.end_at = inner, stall, end_at
        self.name, self.fps = f"live:{inner.name}", inner.fps
        self._t0: float | None = None
        self.stalled: tuple[float, float] | None = None  # (from, to) on the monotonic clock

    def read(self):
        frame = self.inner.read()
        if self._t0 is None:
            self._t0 = time.monotonic()
        if frame is None or (self.end_at is not None and frame.time >= self.end_at):
            return None
        due = frame.time
        if self.stall is not None and frame.time >= self.stall[0]:
            due += self.stall[1]
            if self.stalled is None:
                self.stalled = (self._t0 + self.stall[0], self._t0 + self.stall[0] + self.stall[1])
        time.sleep(max(0.0, self._t0 + due - time.monotonic()))
        return Frame(frame.index, frame.time, frame.image)

    def close(self) -> None:
        self.inner.close()


def _live_camera(monkeypatch, **kwargs) -> list[_LiveStream]:
    """``--camera SESSION.mcap`` opened as a live stream (see :class:`_LiveStream`)."""
    import forehand.hrc.live.frames as frames_module

    made: list[_LiveStream] = []
    real = frames_module.open_frames

    def open_live(spec, fps=None):
        made.append(_LiveStream(real(spec, fps), **kwargs))
        return made[-1]

    monkeypatch.setattr(frames_module, "open_frames", open_live)
    return made


def _speed(obs) -> float:
    return float(np.max(np.abs(obs.qd)))


@pytest.fixture
def compiled():
    """The planner's kernels compiled before a test's clock runs (cached on disk after once)."""
    from forehand.hrc.live.runtime import warm_up

    warm_up(Workcell(), "reactive")


def test_a_controller_killed_mid_move_stops_the_loop_with_one_line(compiled, monkeypatch,
                                                                    tmp_path, capsys):
    """The controller's process ends while the arm moves: the loop sends Stop (it fails: no
    controller), exits 2 with one line naming the robot, the recording is complete."""
    from forehand.hrc.recording.reader import SessionReader

    camera = _session(tmp_path / "camera.mcap", 20.0)
    out = tmp_path / "killed.mcap"
    with ur_on_fake(monkeypatch) as arm:

        def kill_mid_move():
            deadline = time.monotonic() + 30
            while time.monotonic() < deadline:
                if arm.moves and arm.moving and time.monotonic() - arm.moves[0][0] > 0.4:
                    break
                time.sleep(0.02)
            arm.kill()

        killer = threading.Thread(target=kill_mid_move, daemon=True)
        killer.start()
        tic = time.monotonic()
        code = main(["run", "--camera", camera, "--robot", "ur://127.0.0.1", "--planner",
                     "static", "--seconds", "15", "--record", str(out)])  # fmt: skip
        killer.join(5)
    err = capsys.readouterr().err
    assert code == 2
    assert time.monotonic() - arm.killed_at < 5.0  # noticed within the data timeout, not at 15 s
    assert time.monotonic() - tic < 15.0
    lines = [line for line in err.splitlines() if line.strip()]
    assert "Traceback" not in err
    errors = [line for line in lines if "error" in line]
    assert errors == [lines[-1]]
    assert lines[-1].startswith("forehand run: error: ur://127.0.0.1: lost the robot controller "
                                "(its RTDE connection closed, mid-move)")  # fmt: skip
    reader = SessionReader(out)  # the recording was closed and renamed into place
    assert not reader.truncated
    events = reader.events()
    assert events[-1].kind == "end" and "lost the robot controller" in events[-1].text
    commands = [type(c).__name__ for _, c in reader.commands()]
    assert commands[0] == "MoveJ" and commands[-1] == "Stop"
    states = reader.robot_states()
    killed_at = events[-1].time
    assert _speed(states[-1]) > 0.1  # the last the loop heard of the arm: moving
    assert [c for c in arm.calls if c[0] == "stopJ"]  # the stop was tried on the controller
    assert states[-1].time <= killed_at


@pytest.mark.parametrize("live", [True, False])
def test_a_camera_that_ends_stops_the_arm_with_a_clear_message(compiled, monkeypatch, tmp_path,
                                                               capsys, live):
    """The camera stream ends before the work is done: Stop, one clear line, the session
    says so; a live camera exits 1 (the run did not finish), a file 0 (it played to its end)."""
    from forehand.hrc.recording.reader import SessionReader

    camera = _session(tmp_path / "camera.mcap", 1.5)
    if live:
        _live_camera(monkeypatch)
    out = tmp_path / "ended.mcap"
    with ur_on_fake(monkeypatch) as arm:
        code = main(["run", "--camera", camera, "--robot", "ur://127.0.0.1", "--planner",
                     "static", "--seconds", "20", "--record", str(out), "--json"])  # fmt: skip
        final = arm.fake.state
    captured = capsys.readouterr()
    assert code == (1 if live else 0)
    summary = json.loads(captured.out)
    assert summary["camera_ended"] and not summary["finished"]
    assert summary["frames"] == 15 and summary["seconds"] < 3.0
    said = [line for line in captured.err.splitlines() if "ended after" in line]
    assert len(said) == 1 and said[0].startswith("the camera " if live else "the file ")
    assert "ended after 15 frames" in said[0] and "the arm was stopped" in said[0]
    reader = SessionReader(out)
    kinds = [e.kind for e in reader.events()]
    assert kinds.count("camera_end") == 1 and kinds[-1] == "end"
    assert type(reader.commands()[-1][1]).__name__ == "Stop"
    assert not arm.moving and final.qd == (0.0,) * 6  # at rest on the controller


def test_a_camera_stalling_for_two_seconds_holds_the_arm_then_the_run_goes_on(
    compiled, monkeypatch, tmp_path, capsys
):
    """The stream stalls for 2 s while the arm moves: the hands are taken as lost, the arm is
    held (the controller reports it at rest) until frames come again, then it moves on."""
    from forehand.hrc.recording.reader import SessionReader

    camera = _session(tmp_path / "camera.mcap", 12.0)
    streams = _live_camera(monkeypatch, stall=(0.3, 2.0))
    out = tmp_path / "stall.mcap"
    with ur_on_fake(monkeypatch) as arm:
        code = main(["run", "--camera", camera, "--robot", "ur://127.0.0.1", "--planner",
                     "static", "--seconds", "5", "--record", str(out), "--json"])  # fmt: skip
    captured = capsys.readouterr()
    assert code == 0, captured.err
    summary = json.loads(captured.out)
    assert summary["stalls"] == 1 and 1.0 < summary["stalled_seconds"] < 2.5
    assert sum("the arm is held" in line for line in captured.err.splitlines()) == 1
    reader = SessionReader(out)
    events = {e.kind: e for e in reader.events()}
    stall, back = events["stall"].time, events["stall_end"].time
    # held once the newest report is 0.5 s old, released with the first frame after 2 s
    assert 1.3 < back - stall < 2.0
    assert events["stall"].fields["report_age"] == pytest.approx(0.5, abs=0.15)
    commands = reader.commands()
    pauses = [t for t, c in commands if type(c).__name__ == "Pause"]
    resumes = [t for t, c in commands if type(c).__name__ == "Resume"]
    assert any(abs(t - stall) < 0.2 for t in pauses)
    assert any(abs(t - back) < 0.2 for t in resumes)
    states = reader.robot_states()
    before = [s for s in states if stall - 0.5 < s.time < stall]
    during = [s for s in states if stall + 0.2 < s.time < back - 0.05]
    after = [s for s in states if back < s.time < back + 1.0]
    assert before and max(map(_speed, before)) > 0.1  # it was moving when the stall began
    assert during and max(map(_speed, during)) == 0.0  # the controller: at rest, held
    assert after and max(map(_speed, after)) > 0.1  # moving again once frames came back
    assert streams[0].stalled is not None


def test_a_forecast_worker_that_raises_falls_back_to_reactive(compiled, monkeypatch, tmp_path,
                                                              capsys):
    """The track forecaster raises on its second forecast of the run: the planner plans
    reactively from then on, says so once (console and session), the run goes on."""
    pytest.importorskip("torch")
    from forehand.hrc.recording.reader import SessionReader
    from forehand.hrc.tracks.forecaster import TrackForecaster

    real = TrackForecaster.predict
    calls = [0]

    def predict(self, observation):
        calls[0] += 1
        if calls[0] >= 3:  # 1: the warm-up's, 2: the run's first
            raise RuntimeError("the forecaster broke")
        return real(self, observation)

    monkeypatch.setattr(TrackForecaster, "predict", predict)
    camera = _session(tmp_path / "camera.mcap", 6.0)
    out = tmp_path / "fallback.mcap"
    with ur_on_fake(monkeypatch):
        code = main(["run", "--camera", camera, "--robot", "ur://127.0.0.1", "--planner",
                     "proactive:track", "--seconds", "4", "--record", str(out), "--json"])  # fmt: skip
    captured = capsys.readouterr()
    assert code == 0, captured.err
    said = [line for line in captured.err.splitlines() if "falls back to reactive" in line]
    assert said == ["the forecast worker failed (RuntimeError: the forecaster broke): the "
                    "planner falls back to reactive for the rest of the run"]  # fmt: skip
    summary = json.loads(captured.out)
    assert summary["fallback"] == said[0] and summary["forecasts"] == 1
    reader = SessionReader(out)
    fallbacks = [e for e in reader.events() if e.kind == "fallback"]
    assert len(fallbacks) == 1 and fallbacks[0].fields["planner"] == "reactive"
    plans = reader.plans()
    assert len(reader.forecasts()) == 1
    assert sum(t > fallbacks[0].time for t, *_ in plans) >= 2  # planning went on
    assert reader.events()[-1].text == "finished"


def test_perception_slower_than_the_cell_assumes_is_warned_about_and_recorded(
    compiled, monkeypatch, tmp_path, capsys
):
    """The measured p99 of capture to report above ``[safety.ssm] perception_latency``: a
    warning naming the setting; the session holds the latency summary either way."""
    from forehand.hrc.recording.reader import SessionReader

    cell = Workcell()
    ssm = replace(cell.safety.ssm, perception_latency=1e-6)
    tiny = replace(cell, safety=replace(cell.safety, ssm=ssm))
    toml = tmp_path / "cell.toml"
    toml.write_text(tiny.to_toml())
    camera = _session(tmp_path / "camera.mcap", 3.0)
    runs = {}
    with ur_on_fake(monkeypatch):
        for name, extra in (("tiny", ["--workcell", str(toml)]), ("default", [])):
            out = tmp_path / f"{name}.mcap"
            code = main(["run", "--camera", camera, "--robot", "ur://127.0.0.1", "--planner",
                         "static", "--seconds", "2", "--record", str(out), "--json", *extra])  # fmt: skip
            assert code == 0
            runs[name] = (capsys.readouterr(), SessionReader(out))
    (captured, reader) = runs["tiny"]
    warned = [line for line in captured.err.splitlines() if line.startswith("warning:")]
    assert len(warned) == 1 and "[safety.ssm] perception_latency" in warned[0]
    assert "above the 0 ms the cell assumes" in warned[0]
    assert json.loads(captured.out)["warnings"] == warned
    kinds = [e.kind for e in reader.events()]
    assert kinds.count("warning") == 1
    (latency,) = [e for e in reader.events() if e.kind == "latency"]
    stages = {row["stage"]: row for row in latency.fields["stages"]}
    assert stages["capture_to_report"]["count"] >= 15
    assert stages["capture_to_report"]["p99_ms"] >= stages["capture_to_report"]["median_ms"]
    assert latency.fields["assumed_perception_latency_ms"] == pytest.approx(1e-3)
    # the same run with the default 50 ms assumed: recorded, not warned about
    (captured, reader) = runs["default"]
    assert not [line for line in captured.err.splitlines() if line.startswith("warning:")]
    assert [e.kind for e in reader.events()].count("latency") == 1
    assert "warning" not in [e.kind for e in reader.events()]


# -- the parts, without a controller -----------------------------------------------------------


class _Mode:
    """A mode supervisor that holds when told to (``hold``), with the counters the loop reads."""

    def __init__(self) -> None:
        self.hold, self.paused, self.safety_stops, self.paused_seconds = False, False, 0, 0.0
        self.last_cause, self.speed_fraction, self.mode = 0, 1.0, "fake"

    def update(self, time, q, target, hands, qd=None, speed_fraction=1.0, **kwargs):
        if self.hold and not self.paused:
            self.safety_stops += 1
        self.paused = self.hold
        return self.hold


def test_the_stall_guard_holds_while_the_report_is_stale_and_counts_it():
    """Held from the first check the report is older than stale_after, released with the
    first fresh one; announced once each way; the mode's own holds stay its own."""
    from forehand.hrc.live.stall_guard import StaleReportGuard
    from forehand.hrc.safety.causes import LOST_HAND

    said = []
    mode = _Mode()
    guard = StaleReportGuard(mode, 0.5, lambda t, stalled, age: said.append((t, stalled, age)))
    q = np.zeros(6)
    holds = []
    for k in range(40):  # checks every 0.1 s; reports stop at 1.0 s and come again at 3.0 s
        t = k / 10
        report = HandReport.unseen(t if t < 1.0 or t >= 3.0 else 0.9)
        holds.append(guard.update(t, q, None, report))
    assert holds == [False] * 15 + [True] * 15 + [False] * 10  # 0.9 + 0.5 < 1.5 (exactly later)
    assert [(round(t, 6), stalled) for t, stalled, _ in said] == [(1.5, True), (3.0, False)]
    assert said[0][2] == pytest.approx(0.6)
    assert guard.stalls == 1 and guard.stalled_seconds == pytest.approx(1.5)
    assert guard.safety_stops == 1 and guard.paused_seconds == pytest.approx(1.5)
    assert guard.mode == "fake" and guard.last_cause == 0
    guard.update(4.0, q, None, HandReport.unseen(2.0))
    assert guard.last_cause == LOST_HAND and guard.paused
    mode.hold = True  # the mode holds already when a stall begins: one stop, not two
    guard.update(4.1, q, None, HandReport.unseen(4.1))
    guard.update(4.2, q, None, HandReport.unseen(4.1))
    assert guard.safety_stops == 3 and guard.stalls == 2
    with pytest.raises(ValueError, match="stale_after"):
        StaleReportGuard(mode, 0.0)


def test_the_fallback_planner_switches_once_the_worker_failed():
    """The primary plans until the worker's error is set; from the next plan the fallback does,
    and it is said once with the reason."""
    from forehand.hrc.live.fallback import FallbackPlanner
    from forehand.hrc.planning.contract import PlanDecision, PlanningState

    class Named:
        def __init__(self, name):
            self.name, self.calls = name, 0

        def plan(self, state):
            self.calls += 1
            return PlanDecision(tuple(state.remaining))

    primary, fallback = Named("proactive"), Named("reactive")
    error: list[BaseException] = []
    said = []
    planner = FallbackPlanner(primary, fallback, lambda: error[0] if error else None,
                              lambda t, text: said.append((t, text)))  # fmt: skip
    state = lambda t: PlanningState(t, 0, (0, 1), np.full((2, 3), np.nan))  # noqa: E731
    planner.plan(state(0.0))
    error.append(RuntimeError("broke"))
    for t in (1.0, 2.0, 3.0):
        planner.plan(state(t))
    assert (primary.calls, fallback.calls) == (1, 3)
    assert said == [(1.0, "the forecast worker failed (RuntimeError: broke); planning reactive "
                          "from 1.0 s on")]  # fmt: skip
    assert planner.since == 1.0 and planner.active is fallback and planner.name == "proactive"


def test_a_forecast_that_raises_ends_the_worker_not_the_caller():
    """In the loop's thread (a fast replay) a raising forecaster sets the error once and the
    worker forecasts no more; a KeyboardInterrupt still goes through."""
    from forehand.hrc.live.forecast_worker import ForecastWorker

    class Broken:
        history_seconds = 1.0

        def __init__(self, fail):
            self.fail, self.calls = fail, 0

        def predict(self, observation):
            self.calls += 1
            raise self.fail("no forecast")

    errors = []
    forecaster = Broken(RuntimeError)
    worker = ForecastWorker(forecaster, Workcell(), lambda: 0.0, 0.5,
                            on_error=lambda t, e: errors.append((t, str(e))))  # fmt: skip
    for t in (0.0, 0.5, 1.0):
        worker.step(t)
    assert errors == [(0.0, "no forecast")] and forecaster.calls == 1
    assert isinstance(worker.error, RuntimeError) and worker.latest() is None
    interrupted = ForecastWorker(Broken(KeyboardInterrupt), Workcell(), lambda: 0.0, 0.5)
    with pytest.raises(KeyboardInterrupt):
        interrupted.step(0.0)


def test_the_perception_latency_warning_names_the_setting_and_a_value_that_covers():
    """Above the assumption at p99 (and with enough samples): one line, the setting, the p99
    and the value to set; at or below it, or with few samples, nothing."""
    from forehand.hrc.live.latency_budget import (
        assumed_perception_latency,
        perception_latency_warning,
    )

    samples = [0.030] * 98 + [0.120, 0.120]
    text = perception_latency_warning(samples, 0.05, "[safety.ssm] perception_latency")
    assert text.startswith("warning: the measured perception latency (capture to hand report, "
                           "p99 of 100) is 120 ms, above the 50 ms the cell assumes "
                           "([safety.ssm] perception_latency)")  # fmt: skip
    assert "at least 0.12 s" in text and "\n" not in text
    assert perception_latency_warning(samples, 0.13, "x") == ""
    assert perception_latency_warning([0.5] * 19, 0.05, "x") == ""  # too few to say
    cell = Workcell()
    assert assumed_perception_latency(cell, 0.07) == (0.05, "[safety.ssm] perception_latency")
    strict = replace(cell, safety=replace(cell.safety, mode="strict"))
    assert assumed_perception_latency(strict, 0.07)[0] == 0.07


def test_recorded_hands_keep_their_age_on_the_session_clock():
    """In real time the first frame is processed at the capture's start: a report comes back
    on the session clock with the age it was recorded with; a fast replay (first frame at 0)
    gets the recorded reports exactly."""
    from forehand.hrc.live.recorded_hands import RecordedHands

    reports = [HandReport.unseen(10.0 + k / 10 - 0.03) for k in range(10)]  # 30 ms old each
    live = RecordedHands(reports, t0=10.0)
    assert live.process(None, 5.0).time == pytest.approx(5.0 - 0.03)  # the first frame's report
    assert live.process(None, 5.2).time == pytest.approx(5.0 + 0.2 - 0.03)  # the third's
    fast = RecordedHands(reports, t0=10.0)
    assert fast.process(None, 0.0).time == pytest.approx(-0.03)
    assert fast.process(None, 0.3).time == pytest.approx(0.3 - 0.03)


def test_a_stop_that_fails_after_a_lost_robot_keeps_the_loss_as_the_error():
    """run_loop stops the arm whatever went wrong; when the stop fails too the error raised is
    still the first (the stop's failure is a note on it)."""
    from forehand.hrc.arm.robot import RobotConnectionLost, SimulatedUR10e
    from forehand.hrc.planning.registry import make_planner
    from forehand.hrc.runtime.clock import SimulatedClock
    from forehand.hrc.runtime.run import run_loop

    class Lost(SimulatedUR10e):
        def observe(self):
            if self.time > 0.5:
                raise RobotConnectionLost("ur://x: lost the robot controller")
            return super().observe()

        def send(self, command):
            if self.time > 0.5:
                raise ConnectionError("no controller to stop")
            super().send(command)

    workcell = Workcell()
    robot = Lost(workcell)
    robot.connect()

    class NoHands:
        def read(self, now):
            return HandReport.unseen(now)

    with pytest.raises(RobotConnectionLost, match="lost the robot controller") as caught:
        run_loop(workcell, robot, NoHands(), SimulatedClock(robot),
                 make_planner("static", workcell), max_seconds=5)  # fmt: skip
    assert caught.value.__notes__ == ["and stopping the arm failed: ConnectionError: no "
                                      "controller to stop"]  # fmt: skip
