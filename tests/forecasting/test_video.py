"""Reading and writing mp4 clips with PyAV."""

from __future__ import annotations

import numpy as np
import pytest

from forehand.forecasting.video import ClipError, clip_info, read_clip, write_clip


def _frames(count: int, height: int, width: int) -> np.ndarray:
    """Smooth frames with a bright square moving one pixel per frame (compresses well)."""
    y, x = np.mgrid[0:height, 0:width]
    base = np.stack([x * 200 // width, y * 200 // height, np.full_like(x, 90)], axis=-1)
    frames = np.repeat(base[None].astype(np.uint8), count, axis=0)
    for t in range(count):
        frames[t, 8:20, t % (width - 12) : t % (width - 12) + 12] = 250
    return frames


@pytest.mark.parametrize("height, width", [(96, 128), (64, 48), (50, 90)])
def test_round_trip_keeps_frames_and_size(tmp_path, height, width):
    """Written frames read back with their size and count, within codec tolerance."""
    frames = _frames(60, height, width)
    path = write_clip(tmp_path / "clip.mp4", frames)
    back = read_clip(path)
    assert back.shape == (60, height, width, 3) and back.dtype == np.uint8
    error = np.abs(back.astype(int) - frames.astype(int))
    assert error.mean() < 3.0
    assert error.reshape(60, -1).mean(axis=1).max() < 5.0  # every frame, not just on average
    assert clip_info(path) == (60, height, width)


def test_read_from_start_and_all_frames(tmp_path):
    """``start`` skips frames and ``num_frames=None`` reads to the end."""
    frames = _frames(70, 48, 64)
    path = write_clip(tmp_path / "clip.mp4", frames)
    tail = read_clip(path, num_frames=None, start=10)
    assert tail.shape[0] == 60
    assert np.abs(tail.astype(int) - frames[10:].astype(int)).mean() < 3.0
    assert read_clip(path, num_frames=5, start=65).shape == (5, 48, 64, 3)


def test_too_short_clip_is_an_error(tmp_path):
    """Asking for more frames than the clip holds raises ClipError naming file and counts."""
    path = write_clip(tmp_path / "short.mp4", _frames(30, 48, 64))
    with pytest.raises(ClipError, match=r"short\.mp4.*30 frames.*60 are needed"):
        read_clip(path)


def test_corrupt_file_is_an_error(tmp_path):
    """A file that is not a video, or a truncated one, raises ClipError naming it."""
    garbage = tmp_path / "garbage.mp4"
    garbage.write_bytes(b"not a video at all" * 100)
    with pytest.raises(ClipError, match="garbage.mp4"):
        read_clip(garbage)
    data = write_clip(tmp_path / "good.mp4", _frames(60, 48, 64)).read_bytes()
    truncated = tmp_path / "truncated.mp4"
    truncated.write_bytes(data[: len(data) // 2])
    with pytest.raises(ClipError, match="truncated.mp4"):
        read_clip(truncated)
    with pytest.raises(ClipError, match="garbage.mp4"):
        clip_info(garbage)


def test_missing_file_is_an_error(tmp_path):
    """Reading a clip that does not exist raises ClipError naming it."""
    with pytest.raises(ClipError, match=r"nothere\.mp4.*not found"):
        read_clip(tmp_path / "nothere.mp4")


def test_write_rejects_odd_sizes_and_no_frames(tmp_path):
    """H.264 4:2:0 needs even sizes; an empty clip is refused; neither leaves a file."""
    with pytest.raises(ValueError, match="even"):
        write_clip(tmp_path / "odd.mp4", _frames(5, 49, 64))
    with pytest.raises(ValueError, match="no frames"):
        write_clip(tmp_path / "empty.mp4", [])
    assert not list(tmp_path.iterdir())


def test_write_sets_the_frame_rate(tmp_path):
    """A clip is written at the asked frame rate (30 fps by default)."""
    import av

    for fps in (30, 15):
        path = write_clip(tmp_path / f"clip{fps}.mp4", _frames(10, 48, 64), fps=fps)
        with av.open(str(path)) as container:
            assert float(container.streams.video[0].average_rate) == fps
