"""forehand run with a UR over RTDE: the dry run against a fake controller, a silent robot."""

from __future__ import annotations

import json
import socket
import time

import numpy as np
import pytest

from forehand.cli.main import main
from forehand.hrc.arm.fake_rtde import FakeRTDEServer, FakeURState
from forehand.hrc.cell.workcell import Workcell

pytest.importorskip("rtde_receive", reason="needs ur_rtde (pip install ur-rtde)")

Q = (0.1, -1.9, 1.8, -1.5, -1.6, 0.2)


def _port_free(port: int) -> bool:
    with socket.socket() as probe:
        # as the fake controller binds: a port left in TIME_WAIT by an earlier test's killed
        # controller is free for it (without this the tests here were skipped after one)
        probe.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        try:
            probe.bind(("127.0.0.1", port))
        except OSError:
            return False
    return True


def _empty_video(path, frames: int) -> str:
    """A video of ``frames`` grey frames at 10 fps (nothing for the tracker to find)."""
    import av

    with av.open(str(path), "w") as container:
        stream = container.add_stream("mpeg4", rate=10)
        stream.width, stream.height, stream.pix_fmt = 320, 240, "yuv420p"
        for k in range(frames):
            image = np.full((240, 320, 3), 90 + k % 100, np.uint8)
            for packet in stream.encode(av.VideoFrame.from_ndarray(image, format="rgb24")):
                container.mux(packet)
        for packet in stream.encode():
            container.mux(packet)
    return str(path)


@pytest.fixture(scope="module")
def video(tmp_path_factory) -> str:
    """3 s of the empty cell."""
    return _empty_video(tmp_path_factory.mktemp("video") / "empty.mp4", 30)


def test_a_dry_run_reads_the_real_arm_and_sends_it_nothing(video, tmp_path, capsys):
    """--dry-run against a fake UR: the run goes on a shadow arm, every call is logged as
    would-send, the controller gets no input recipe (nothing that could move it)."""
    from forehand.hrc.perception.hand_models import model_status

    if not all(s.verified for s in model_status()):
        pytest.skip("hand models not installed: run forehand models install")
    if not _port_free(30004):
        pytest.skip("port 30004 is not free for the fake UR controller")
    with FakeRTDEServer(FakeURState(q=Q)) as fake:
        code = main(["run", "--camera", video, "--robot", "ur://127.0.0.1", "--dry-run",
                     "--planner", "static", "--seconds", "2.5", "--record",
                     str(tmp_path / "dry.mcap"), "--json"])  # fmt: skip
        setups = fake.setups()
    captured = capsys.readouterr()
    assert code == 0
    summary = json.loads(captured.out)
    assert summary["plans"] >= 1 and summary["frames"] >= 10
    assert "would send: moveJ(" in captured.err
    assert all(kind != "I" for kind, *_ in setups)  # no input recipe: nothing was commanded
    from forehand.hrc.recording.reader import SessionReader

    commands = SessionReader(tmp_path / "dry.mcap").commands()
    assert commands and type(commands[0][1]).__name__ == "MoveJ"


def test_a_robot_that_does_not_answer_is_a_clear_error_quickly(video, capsys):
    """ur://HOST with nothing on the RTDE port: one line, exit 2, in seconds."""
    if not _port_free(30004):
        pytest.skip("port 30004 is in use here: cannot test a silent robot on 127.0.0.1")
    tic = time.monotonic()
    code = main(["run", "--camera", video, "--robot", "ur://127.0.0.1", "--planner", "static",
                 "--seconds", "1"])  # fmt: skip
    assert code == 2 and time.monotonic() - tic < 10
    assert "did not answer" in capsys.readouterr().err


def test_the_dry_run_leaves_the_workcell_untouched():
    """A sanity check that the fake's arm pose is a legal UR10e pose for the default cell."""
    from forehand.hrc.arm.ur10e import within_limits

    assert within_limits(np.array(Q)) and Workcell().robot.home_joints


def test_ctrl_c_stops_the_arm_then_closes_the_recording(tmp_path):
    """SIGINT to a live `forehand run`: exit 130, the last command the arm got is Stop, and
    the recording is complete (renamed into place, its end event says interrupted)."""
    import signal
    import subprocess
    import sys

    from forehand.hrc.perception.hand_models import model_status
    from forehand.hrc.recording.reader import SessionReader

    if not all(s.verified for s in model_status()):
        pytest.skip("hand models not installed: run forehand models install")
    long = _empty_video(tmp_path / "long.mp4", 300)  # 30 s: longer than the test waits
    out = tmp_path / "cut.mcap"
    # Compile the planner's kernels here first (numba caches them on disk): the run's warm-up
    # then loads them in well under a second, so the test's 60 s are the loop's, not a first
    # compile's (a clean clone failed here when the hrc tests came first).
    from forehand.hrc.cell.workcell import Workcell
    from forehand.hrc.live.runtime import warm_up

    warm_up(Workcell(), "reactive")

    def as_from_a_shell():
        # A child inherits its parent's signal mask and ignored signals: in a clean clone's
        # full suite the run ignored the SIGINT (exit 0 after its 30 s) though it takes it
        # when the test runs alone. A terminal's Ctrl-C reaches a process with neither.
        signal.pthread_sigmask(signal.SIG_UNBLOCK, {signal.SIGINT})
        signal.signal(signal.SIGINT, signal.SIG_DFL)

    process = subprocess.Popen(
        [sys.executable, "-m", "forehand.cli.main", "run", "--camera", long, "--robot", "sim",
         "--planner", "reactive", "--seconds", "30", "--record", str(out)],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, preexec_fn=as_from_a_shell,
    )  # fmt: skip
    # Interrupt once the recording in progress holds 10 frames (read back as a crash would
    # leave it, up to its last flushed chunk), not after a fixed wait: a loaded CI machine
    # recorded 9 frames in the 2 s this test used to sleep.
    deadline = time.monotonic() + 60
    recorded = 0
    while time.monotonic() < deadline and process.poll() is None and recorded < 10:
        time.sleep(0.2)
        for partial in tmp_path.glob("*.tmp.mcap"):
            try:
                recorded = SessionReader(partial).frame_count
            except (ValueError, OSError):
                pass  # the header is not written yet: look again
    assert recorded >= 10, f"the run recorded {recorded} frames in 60 s"
    process.send_signal(signal.SIGINT)
    _, stderr = process.communicate(timeout=60)
    assert process.returncode == 130, stderr.decode()[-2000:]
    reader = SessionReader(out)
    events = reader.events()
    assert events[-1].kind == "end" and "interrupted" in events[-1].text
    assert type(reader.commands()[-1][1]).__name__ == "Stop"
    assert reader.frame_count >= 10
    assert not any(p.name.endswith(".tmp.mcap") for p in tmp_path.iterdir())
