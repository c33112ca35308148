"""Cut the 60-frame FHP clips (``cropped_videos_ant/<sample_id>.mp4``) from canonical clips.

Ego4D ships the canonical clips (``clips/<clip_uid>.mp4``) but not the per-sample clips the
FHP code trains on. For every sample this cuts the 60 frames before ``pre_45``, clip-level frames
``pre_45.clip_frame - 60 .. pre_45.clip_frame - 1``, keeping the frame size, at 30 fps.

Each canonical clip is decoded once, front to back, and all its samples are cut in that one
pass (in frame order, holding only the frames of windows still open). A clip that is missing,
undecodable or too short is counted in the report with the reason and never stops the run;
outputs that already exist are skipped, so an interrupted run resumes where it stopped.

Frame rate: the annotation frame indices are at 30 fps. A 30 fps clip is cut by frame index
(exact). A clip at another rate is resampled by timestamp to 30 fps (frame j shows the source
frame on screen at time j / 30 s from the first frame: sample and hold) and is listed in
:attr:`PrepareReport.resampled`, since its indices are then only as good as its timestamps.
"""

from __future__ import annotations

import bisect
import os
from collections.abc import Iterable, Iterator, Sequence
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass, field
from multiprocessing import get_context
from pathlib import Path
from typing import Any

import numpy as np

from .annotations import read_annotations
from .fhp_format import CLIP_FRAMES, FPS
from .video import write_clip

PathLike = str | os.PathLike[str]


@dataclass
class PrepareReport:
    """What :func:`prepare_clips` did: clips written, outputs already there, failures by
    sample id (with the reason), and the canonical clips resampled from another frame rate
    (clip_uid -> source fps)."""

    written: int = 0
    skipped_existing: int = 0
    failed: dict[str, str] = field(default_factory=dict)
    resampled: dict[str, float] = field(default_factory=dict)

    @property
    def total(self) -> int:
        return self.written + self.skipped_existing + len(self.failed)

    def summary(self, max_failures: int = 20) -> str:
        """A few lines for a person: the counts, then the failures one per line."""
        lines = [
            f"{self.total} samples: {self.written} written, {self.skipped_existing} already "
            f"there, {len(self.failed)} failed"
        ]
        for clip_uid, fps in sorted(self.resampled.items()):
            lines.append(f"resampled to 30 fps by timestamp: {clip_uid} ({fps:g} fps)")
        for i, (sample, reason) in enumerate(sorted(self.failed.items())):
            if i == max_failures:
                lines.append(f"... and {len(self.failed) - max_failures} more failures")
                break
            lines.append(f"failed {sample}: {reason}")
        return "\n".join(lines)


@dataclass(frozen=True)
class _ClipJob:
    clip_uid: str
    source: str
    out_dir: str
    windows: tuple[tuple[int, str], ...]  # (first clip frame, sample id), sorted


@dataclass
class _ClipResult:
    written: int = 0
    failed: dict[str, str] = field(default_factory=dict)
    fps: float | None = None  # the source rate when it is not 30 fps


def prepare_clips(
    annotation_files: PathLike | Sequence[PathLike],
    clips_dir: PathLike,
    out_dir: PathLike,
    num_workers: int = 1,
    overwrite: bool = False,
    progress: bool = True,
) -> PrepareReport:
    """Cut ``out_dir/<sample_id>.mp4`` for every sample of the annotation files.

    A sample listed in several files (train, val and trainval) is cut once. Bad clips are
    reported in :attr:`PrepareReport.failed`, never raised; ``num_workers > 1`` decodes that
    many canonical clips at once in worker processes (started with "spawn", so a script that
    calls this must do so under ``if __name__ == "__main__":``). A malformed annotation file raises
    :class:`~forehand.forecasting.annotations.FHPFormatError` before any work is done.
    """
    from tqdm.auto import tqdm

    if num_workers < 1:
        raise ValueError(f"num_workers must be positive, got {num_workers}")
    if isinstance(annotation_files, str | os.PathLike):
        annotation_files = [annotation_files]
    clips_dir, out_dir = Path(clips_dir), Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    report = PrepareReport()
    jobs = _plan_jobs(annotation_files, clips_dir, out_dir, overwrite, report)
    bar = tqdm(total=len(jobs), desc="cutting FHP clips", unit="clip", disable=not progress)
    with bar:
        for job, result in _run(jobs, num_workers):
            report.written += result.written
            report.failed.update(result.failed)
            if result.fps is not None:
                report.resampled[job.clip_uid] = result.fps
            bar.update()
    return report


def _plan_jobs(
    annotation_files: Iterable[PathLike],
    clips_dir: Path,
    out_dir: Path,
    overwrite: bool,
    report: PrepareReport,
) -> list[_ClipJob]:
    """One job per canonical clip with the windows still to cut; counts existing outputs."""
    windows: dict[str, dict[str, int]] = {}
    for path in annotation_files:
        for sample in read_annotations(path).samples:
            windows.setdefault(sample.clip_uid, {})[sample.sample_id] = (
                sample.pre45_clip_frame - CLIP_FRAMES
            )
    jobs = []
    for clip_uid, starts in windows.items():
        todo = []
        for sample, start in starts.items():
            if not overwrite and (out_dir / f"{sample}.mp4").is_file():
                report.skipped_existing += 1
            elif start < 0:
                report.failed[sample] = (
                    f"pre_45 is at clip frame {start + CLIP_FRAMES}, fewer than {CLIP_FRAMES} "
                    "frames after the clip starts"
                )
            else:
                todo.append((start, sample))
        if todo:
            source = str(clips_dir / f"{clip_uid}.mp4")
            jobs.append(_ClipJob(clip_uid, source, str(out_dir), tuple(sorted(todo))))
    return jobs


def _run(jobs: list[_ClipJob], num_workers: int) -> Iterator[tuple[_ClipJob, _ClipResult]]:
    if num_workers == 1 or len(jobs) <= 1:
        for job in jobs:
            yield job, _cut_clip(job)
        return
    # spawn, not fork: the parent may hold threads (torch, FFmpeg) that fork would copy broken
    context = get_context("spawn")
    with ProcessPoolExecutor(min(num_workers, len(jobs)), mp_context=context) as pool:
        futures = {pool.submit(_cut_clip, job): job for job in jobs}
        for future in as_completed(futures):
            job = futures[future]
            try:
                yield job, future.result()
            except Exception as error:  # a worker that died: report, never raise
                reason = f"worker failed on {job.source}: {type(error).__name__}: {error}"
                yield job, _ClipResult(failed={sample: reason for _, sample in job.windows})


def _cut_clip(job: _ClipJob) -> _ClipResult:
    """Decode ``job.source`` once and write all its windows; failures go into the result."""
    result = _ClipResult()
    cutter = _WindowCutter(job.windows, Path(job.out_dir), result)
    source = Path(job.source)
    if not source.is_file():
        cutter.fail_rest(f"canonical clip {source} not found")
        return result
    try:
        _decode_into(source, cutter, result)
    except Exception as error:  # undecodable or corrupt: whatever is left fails with the reason
        where = "" if cutter.last_index < 0 else f" after frame {cutter.last_index}"
        cutter.fail_rest(f"cannot decode {source}{where}: {error}")
    else:
        frames = cutter.last_index + 1
        cutter.fail_rest(f"{source} has {frames} frames, the sample needs frames up to {{end}}")
    return result


def _decode_into(source: Path, cutter: _WindowCutter, result: _ClipResult) -> None:
    import av

    with av.open(str(source)) as container:
        if not container.streams.video:
            raise ValueError("no video stream")
        stream = container.streams.video[0]
        stream.thread_type = "AUTO"
        rate = stream.average_rate or stream.guessed_rate
        fps = float(rate) if rate else FPS
        if abs(fps - FPS) > 0.01:
            result.fps = fps
            frames = _resampled(container.decode(stream), fps)
        else:
            frames = enumerate(container.decode(stream))
        for index, frame in frames:
            if cutter.feed(index, frame):
                return


def _resampled(frames: Iterable[Any], fps: float) -> Iterator[tuple[int, Any]]:
    """(j, frame) at 30 fps: the source frame on screen at time j / 30 s (sample and hold)."""
    held, start, j, time = None, None, 0, 0.0
    for count, frame in enumerate(frames):
        time = float(frame.time) if frame.time is not None else count / fps
        start = time if start is None else start
        while held is not None and j / FPS < time - start - 1e-6:
            yield j, held
            j += 1
        held = frame
    if held is not None:
        end = time - start + 1 / fps  # the last frame stays on screen for one source period
        while j / FPS < end - 1e-6:
            yield j, held
            j += 1


class _WindowCutter:
    """Collects the frames of sorted 60-frame windows from a stream of (index, frame) and
    writes each window as soon as its last frame has arrived."""

    def __init__(self, windows: tuple[tuple[int, str], ...], out_dir: Path, result: _ClipResult):
        self.windows, self.out_dir, self.result = windows, out_dir, result
        self.starts = [start for start, _ in windows]
        self.next = 0  # first window not yet written
        self.buffer: dict[int, np.ndarray] = {}
        self.last_index = -1

    def feed(self, index: int, frame: Any) -> bool:
        """Take frame ``index``; True when every window is done (stop decoding)."""
        self.last_index = index
        # the frame belongs to an open window iff some window starts in (index - 60, index]
        first = bisect.bisect_right(self.starts, index - CLIP_FRAMES, lo=self.next)
        if first < len(self.starts) and self.starts[first] <= index:
            self.buffer[index] = frame.to_ndarray(format="rgb24")
        while self.next < len(self.windows) and self.starts[self.next] + CLIP_FRAMES - 1 <= index:
            self._write(*self.windows[self.next])
            self.next += 1
            keep = self.starts[self.next] if self.next < len(self.windows) else index + 1
            for old in [i for i in self.buffer if i < keep]:
                del self.buffer[old]
        return self.next == len(self.windows)

    def _write(self, start: int, sample: str) -> None:
        frames = [self.buffer[i] for i in range(start, start + CLIP_FRAMES)]
        try:
            if len({f.shape for f in frames}) > 1:
                raise ValueError("the frame size changes within the window")
            write_clip(self.out_dir / f"{sample}.mp4", frames)
        except Exception as error:
            self.result.failed[sample] = f"cannot write the clip: {error}"
        else:
            self.result.written += 1

    def fail_rest(self, reason: str) -> None:
        """Fail the windows not written yet; ``{end}`` in ``reason`` becomes the window's end."""
        for start, sample in self.windows[self.next :]:
            self.result.failed[sample] = reason.replace("{end}", str(start + CLIP_FRAMES - 1))
        self.next = len(self.windows)
        self.buffer.clear()
