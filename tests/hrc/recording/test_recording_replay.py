"""Rendering a session recording to an mp4 (forehand sim replay session.mcap)."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest

pytest.importorskip("mcap")
pytest.importorskip("cv2")
pytest.importorskip("av")

from recording_fixtures import SIZE, write_session  # noqa: E402

from forehand.forecasting.video import clip_info, read_clip  # noqa: E402
from forehand.hrc.recording.render import recording_fps, render_session  # noqa: E402


@pytest.fixture(scope="module")
def session(tmp_path_factory):
    path = tmp_path_factory.mktemp("replay") / "session.mcap"
    return path, write_session(path, seconds=5.0)


def test_replay_renders_one_video_frame_per_recorded_frame(session, tmp_path):
    """The mp4 has the recording's frame count and size, at its 10 fps."""
    path, recorded = session
    out = render_session(path, tmp_path / "replay.mp4")
    assert clip_info(out) == (len(recorded.frame_times), *SIZE)
    import av

    with av.open(str(out)) as container:
        assert container.streams.video[0].average_rate == 10


def test_replay_draws_the_palms_where_the_camera_sees_them(session, tmp_path):
    """At a tracked palm's projected pixel the video shows the right hand's colour (magenta),
    which the raw frame does not have."""
    from forehand.hrc.recording.images import camera_for_size

    path, recorded = session
    frames = read_clip(render_session(path, tmp_path / "palms.mp4"), None)
    camera = camera_for_size(recorded.workcell.camera, SIZE)
    u, v = np.round(camera.project(recorded.hands[0].positions_m[1])).astype(int)
    drawn = frames[0][v - 1 : v + 2, u - 1 : u + 2].reshape(-1, 3).mean(axis=0)
    raw = recorded.frames[0][v, u]
    assert drawn[0] > 150 and drawn[2] > 150 and drawn[1] < 90  # magenta
    assert not (raw[0] > 150 and raw[2] > 150 and raw[1] < 90)


def test_replay_at_another_size_and_refusing_an_existing_video(session, tmp_path):
    """--size scales the video; an existing output is refused without overwrite."""
    path, recorded = session
    out = render_session(path, tmp_path / "big.mp4", size=(320, 240))
    assert clip_info(out) == (len(recorded.frame_times), 240, 320)
    with pytest.raises(FileExistsError, match="big.mp4"):
        render_session(path, out)


def test_replay_needs_the_camera(tmp_path):
    """A recording without camera frames is refused, naming the missing channel."""
    path = tmp_path / "blind.mcap"
    write_session(path, seconds=1.0, frames=False)
    with pytest.raises(ValueError, match=r"blind\.mcap.*/camera/image"):
        render_session(path, tmp_path / "x.mp4")
    assert not (tmp_path / "x.mp4").exists()


def test_recording_fps_is_the_median_frame_rate():
    """A dropped frame does not change the rate; no intervals give 30."""
    times = [0.0, 0.1, 0.2, 0.4, 0.5, 0.6]
    assert recording_fps(times) == pytest.approx(10.0)
    assert recording_fps([1.0]) == 30.0


def test_cli_replays_a_recording_and_still_fails_cleanly(session, tmp_path):
    """forehand sim replay takes a .mcap; a bad one exits 2 with the file in the message."""
    path, recorded = session
    out = tmp_path / "cli.mp4"
    run = [sys.executable, "-m", "forehand.cli.main", "sim", "replay", str(path), "--out", str(out)]
    done = subprocess.run(run, capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    assert clip_info(out)[0] == len(recorded.frame_times)
    bad = tmp_path / "bad.mcap"
    bad.write_text("no")
    run[5] = str(bad)
    done = subprocess.run(run + ["--overwrite"], capture_output=True, text=True, timeout=120)
    assert done.returncode == 2 and "bad.mcap: not an MCAP" in done.stderr
