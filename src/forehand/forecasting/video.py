"""Read and write short mp4 clips with PyAV, keeping each clip's own frame size.

Frames are ``uint8`` arrays of shape (T, H, W, 3) in RGB. Ego4D clips come at many sizes and the
annotations are in the pixels of the source frame, so nothing here resizes: the frame size is
returned with the frames and carried with every sample.
"""

from __future__ import annotations

import os
from collections.abc import Iterable
from pathlib import Path

import numpy as np

from forehand.atomic import atomic_path

from .fhp_format import CLIP_FRAMES, FPS


class ClipError(ValueError):
    """A clip file that cannot be used: missing, unreadable, too short or of a changing size."""


def read_clip(
    path: str | os.PathLike[str],
    num_frames: int | None = CLIP_FRAMES,
    start: int = 0,
) -> np.ndarray:
    """Decode frames ``start .. start + num_frames - 1`` (all from ``start`` when None).

    Raises :class:`ClipError` naming the file when it is missing, undecodable, holds fewer frames
    than asked for, or changes frame size midway.
    """
    import av  # lazy: PyAV pulls in FFmpeg's libraries
    from av.video.reformatter import VideoReformatter

    path = Path(path)
    if not path.is_file():
        raise ClipError(f"{path}: clip file not found")
    # A reformatter of our own per call: VideoFrame.to_ndarray shares one per thread whose
    # swscale thread pool does not survive fork, so a forked DataLoader worker would hang once
    # the parent had converted a frame (PyAV 18, FFmpeg 8).
    reformatter = VideoReformatter()
    frames: list[np.ndarray] = []
    try:
        with av.open(str(path)) as container:
            for index, frame in enumerate(container.decode(video=0)):
                if index < start:
                    continue
                frames.append(reformatter.reformat(frame, format="rgb24").to_ndarray())
                if num_frames is not None and len(frames) == num_frames:
                    break
    except (av.error.FFmpegError, IndexError) as error:
        raise ClipError(f"{path}: cannot decode video ({error})") from None
    if num_frames is not None and len(frames) < num_frames:
        raise ClipError(
            f"{path}: clip has {len(frames)} frames from frame {start}, {num_frames} are needed"
        )
    if not frames:
        raise ClipError(f"{path}: clip has no frames")
    sizes = {frame.shape for frame in frames}
    if len(sizes) > 1:
        raise ClipError(f"{path}: frames change size within the clip: {sorted(sizes)}")
    return np.stack(frames)


def clip_info(path: str | os.PathLike[str]) -> tuple[int, int, int]:
    """(frame count, height, width) of a clip, from its stream header where it has one."""
    import av

    path = Path(path)
    try:
        with av.open(str(path)) as container:
            stream = container.streams.video[0]
            count = stream.frames or sum(1 for _ in container.decode(video=0))
            return int(count), int(stream.height), int(stream.width)
    except (av.error.FFmpegError, IndexError) as error:
        raise ClipError(f"{path}: cannot open video ({error})") from None


def write_clip(
    path: str | os.PathLike[str],
    frames: Iterable[np.ndarray],
    fps: float = FPS,
    crf: int = 18,
) -> Path:
    """Encode RGB frames as H.264 mp4 (yuv420p, so width and height must be even).

    Written to a temporary name and renamed, so an interrupted export never leaves a clip that
    looks complete.
    """
    import av

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    stream = None
    with atomic_path(path) as temporary:
        with av.open(str(temporary), "w") as container:
            for frame in frames:
                if stream is None:
                    height, width = frame.shape[:2]
                    if height % 2 or width % 2:
                        raise ValueError(f"{path}: frame size {width}x{height} must be even")
                    stream = container.add_stream("libx264", rate=round(fps))
                    stream.width, stream.height, stream.pix_fmt = width, height, "yuv420p"
                    stream.options = {"crf": str(crf), "preset": "ultrafast"}
                image = av.VideoFrame.from_ndarray(np.ascontiguousarray(frame), format="rgb24")
                container.mux(stream.encode(image))
            if stream is None:
                raise ValueError(f"{path}: no frames to write")
            container.mux(stream.encode())
    return path
