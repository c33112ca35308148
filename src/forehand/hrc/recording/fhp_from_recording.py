"""A session recording as training data: an Ego4D FHP dataset and the track forecaster's data.

``forehand fhp from-recording session.mcap --out DIR`` writes under ``DIR`` the layout that
``forehand sim export-fhp`` writes, so ``forehand fhp train --data DIR`` fine-tunes the video
forecaster on the real cell, and ``DIR/tracks/shift_<clip_id>.npz``
(:mod:`~forehand.hrc.recording.tracks_from_recording`) for ``forehand tracks train``.

The FHP clock. The format counts 30 fps frames; a recording's frames come at the camera's own
rate with their time stamps, so the session is put on a 30 fps grid from its first frame
(grid frame k is ``t_first + k / 30`` s and shows the newest recorded frame at or before
then): key frames keep their meaning in seconds whatever the camera's rate.

Samples (one canonical clip per session, ``clip_id`` from the settings, frame offset 0):

- *contact* samples: a contact is a dwell of a tracked palm in a workpiece's footprint
  (:mod:`~forehand.hrc.recording.dwell`), its ``contact_frame`` the dwell's first grid frame;
  as in the export, ``pre_frame = contact - lead`` with ``lead`` drawn from 0..30 frames
  (``seed``), ``pre_15/30/45 = pre_frame - 15/30/45``, and the clip the 60 grid frames before
  ``pre_45`` (a contact without 60 frames before its ``pre_45`` has no sample);
- *loop* samples under ``DIR/loop`` every ``loop_stride`` frames, ``contact_frame`` the next
  contact at or after ``pre_45`` within ``loop_horizon`` frames (none: no contact key).

Hand positions at a key frame are the newest hand report at or before it (at most
``hands_max_age`` s old), its visible palms projected through the workcell's camera at the
frames' size; a hand not seen, or outside the image, is missing (absent from ``boxes``). The
whole session goes to one split (``split``): frames of one session are too alike to split
between training and validation. Not written, unlike the export: ``episodes/`` (the
simulator's ground truth, which a real session does not have).
"""

from __future__ import annotations

import bisect
import dataclasses
import json
import uuid
from collections import deque
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from forehand.atomic import write_atomic
from forehand.forecasting.annotations import (
    annotation_document,
    sample_record,
    write_annotations,
    write_json_atomic,
)
from forehand.forecasting.fhp_format import (
    CLIP_FRAMES,
    FPS,
    KEYFRAME_OFFSETS_FRAMES,
    PRE_FRAME_OFFSET,
    TEST_GROUNDTRUTH,
    annotation_filename,
    pick_pre45,
    sample_id,
)
from forehand.hrc.cell.camera import Camera
from forehand.hrc.perception.hands import HandReport
from forehand.hrc.sim.export import LOOP_DIR, prepare_fhp_folder

from . import channels as ch
from .dwell import Dwell, DwellConfig, contacts, find_dwells
from .images import camera_for_size
from .reader import SessionReader

SPLITS = ("train", "val", "test")
CONFIG_FILE = "from_recording.json"


@dataclass(frozen=True)
class FromRecordingConfig:
    """Settings of :func:`fhp_from_recording` (module docstring); seconds unless named frames."""

    dwell: DwellConfig = field(default_factory=DwellConfig)
    split: str = "train"
    clip_id: int = 0
    seed: int = 0
    loop_stride: int = 15  # frames; 0: no loop samples
    loop_horizon: int = 90  # frames
    hands_max_age: float = 0.1
    crf: int = 18
    tracks: bool = True  # also the track forecaster's shift file
    track_every: float = 0.5  # s between track snapshots
    track_history_seconds: float = 4.0

    def __post_init__(self) -> None:
        if isinstance(self.dwell, dict):
            object.__setattr__(self, "dwell", DwellConfig(**self.dwell))
        if self.split not in SPLITS:
            raise ValueError(f"split must be one of {', '.join(SPLITS)}, got {self.split!r}")
        for name in ("clip_id", "seed", "loop_stride", "loop_horizon", "crf"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or value < 0:
                raise ValueError(f"{name} must be a non-negative integer, got {value!r}")
        for name in ("hands_max_age", "track_every", "track_history_seconds"):
            if not getattr(self, name) > 0:
                raise ValueError(f"{name} must be positive, got {getattr(self, name)}")


@dataclass(frozen=True)
class FromRecordingReport:
    """What :func:`fhp_from_recording` wrote."""

    out_dir: Path
    grid_frames: int  # 30 fps frames the session spans
    contacts: tuple[Dwell, ...]
    contact_frames: tuple[int, ...]  # grid frame of each contact
    samples: dict[str, int]  # contact samples per split file
    loop_samples: dict[str, int]
    track_file: Path | None


@dataclass(frozen=True)
class _Sample:
    sample_id: str
    pre45: int
    contact: int | None


def fhp_from_recording(
    recording: str | Path,
    out_dir: str | Path,
    config: FromRecordingConfig | None = None,
    overwrite: bool = False,
    tracks_dir: str | Path | None = None,
) -> FromRecordingReport:
    """Write the FHP dataset (and the track file) of one session under ``out_dir``.

    The track file goes to ``tracks_dir`` (default ``out_dir/tracks``) as
    ``shift_<clip_id>.npz``: one folder can collect several sessions for ``forehand tracks
    train``; a shift file already there is replaced only with ``overwrite``.

    Refuses a folder that already holds a dataset (``annotations/``) unless ``overwrite``;
    ValueError naming the file when the recording lacks the camera, the hand reports or the
    workcell, or has too few frames for one sample.
    """
    config = config or FromRecordingConfig()
    out = Path(out_dir)
    reader = SessionReader(recording)
    reader.require(ch.CAMERA_IMAGE, ch.HAND_REPORT, ch.WORKCELL)
    shift_file = Path(tracks_dir) / f"shift_{config.clip_id}.npz" if tracks_dir else None
    if config.tracks and shift_file is not None and shift_file.exists() and not overwrite:
        raise FileExistsError(f"{shift_file}: a session's track data is already there (another "
                              "--clip-id, or --overwrite)")  # fmt: skip
    prepare_fhp_folder(out, overwrite, CONFIG_FILE)
    times = reader.frame_times()
    if any(b < a for a, b in zip(times, times[1:])):
        raise ValueError(f"{reader.path}: camera frames are not in time order")
    origin = times[0]
    grid = int(np.floor((times[-1] - origin) * FPS + 1e-6)) + 1
    shortest = CLIP_FRAMES + PRE_FRAME_OFFSET + 1
    if grid < shortest:
        raise ValueError(
            f"{reader.path}: the frames span {grid / FPS:.2f} s; one FHP sample needs "
            f"{shortest / FPS:.2f} s"
        )
    with reader:  # ends the iterator that reads the first frame
        first = next(reader.frames())[1]
    camera = camera_for_size(reader.workcell.camera, first.shape[:2])
    reports = reader.hands()
    pixels, visible = grid_hands(reports, camera, origin, grid, config.hands_max_age)
    found = contacts(find_dwells(reports, reader.workcell, config.dwell))
    frames = [int(round((d.start - origin) * FPS)) for d in found]
    keep = [k for k, f in enumerate(frames) if 0 <= f < grid]
    found, frames = [found[k] for k in keep], [frames[k] for k in keep]
    rng = np.random.default_rng(config.seed)
    contact = contact_samples(frames, grid, config.clip_id, rng)
    loop = loop_samples(frames, grid, config)
    _write_clips(reader, out, times, origin, grid, contact, loop, config.crf)
    clip_uid, video_uid = _uids(reader)
    height, width = first.shape[:2]
    for root in (out, out / LOOP_DIR):
        write_json_atomic(root / "frame_sizes.json", {clip_uid: [height, width]})
    write_json_atomic(out / "cameras.json", {clip_uid: {
        "split": config.split, "clip_id": config.clip_id, "frame_offset": 0,
        "camera": json.loads(json.dumps(dataclasses.asdict(camera.config))),
    }})  # fmt: skip
    write_atomic(out / "workcell.toml", reader.workcell.to_toml())
    track_file = None
    if config.tracks:
        from .tracks_from_recording import tracks_from_recording

        shared = tracks_dir is not None
        folder = Path(tracks_dir) if shared else out / "tracks"
        track_file = tracks_from_recording(
            reader, folder / f"shift_{config.clip_id}.npz", dwell=config.dwell,
            every=config.track_every, history_seconds=config.track_history_seconds,
            seed=config.clip_id, overwrite=overwrite or not shared,  # (a fresh dataset's own)
        )  # fmt: skip
    _write_config(out, reader, config, found, frames)
    clip = {"clip_id": config.clip_id, "clip_uid": clip_uid, "video_uid": video_uid}

    def hands(frame: int):
        return tuple(pixels[frame, h] if visible[frame, h] else None for h in (0, 1))

    counts = _write_annotations(out, clip, contact, hands, config.split, "contact")
    loop_counts = _write_annotations(out / LOOP_DIR, clip, loop, hands, config.split, "loop")
    return FromRecordingReport(out, grid, tuple(found), tuple(frames), counts, loop_counts,
                               track_file)  # fmt: skip


def grid_hands(reports: Sequence[HandReport], camera: Camera, origin: float, frames: int,
               max_age: float) -> tuple[np.ndarray, np.ndarray]:  # fmt: skip
    """(T, 2, 2) pixels and (T, 2) visibility of the palms at each 30 fps grid frame: the
    newest report at or before the frame, at most ``max_age`` s old, projected by ``camera``."""
    times = [r.time for r in reports]
    pixels = np.full((frames, 2, 2), np.nan)
    visible = np.zeros((frames, 2), dtype=bool)
    for k in range(frames):
        t = origin + k / FPS
        i = bisect.bisect_right(times, t + 1e-9) - 1
        if i < 0 or t - times[i] > max_age + 1e-9:
            continue
        report = reports[i]
        uv = camera.project(report.positions_m)
        seen = report.visible & np.isfinite(uv).all(axis=1)
        seen &= camera.in_image(np.where(np.isfinite(uv), uv, -1.0))
        pixels[k] = uv
        visible[k] = seen
    return pixels, visible


def contact_samples(contact_frames: Sequence[int], grid: int, clip_id: int,
                    rng: np.random.Generator) -> list[_Sample]:  # fmt: skip
    """One sample per contact whose ``pre_45`` has 60 frames before it (``pre_45`` unique)."""
    samples: dict[int, _Sample] = {}
    for contact in sorted(contact_frames):
        pre45 = pick_pre45(contact, rng, samples)
        if pre45 is not None:
            samples[pre45] = _Sample(sample_id(clip_id, pre45), pre45, contact)
    return [samples[k] for k in sorted(samples)]


def loop_samples(contact_frames: Sequence[int], grid: int, config: FromRecordingConfig
                 ) -> list[_Sample]:  # fmt: skip
    """A sample every ``loop_stride`` frames; its contact the next within ``loop_horizon``."""
    if config.loop_stride == 0:
        return []
    ordered = sorted(contact_frames)
    samples = []
    for pre45 in range(CLIP_FRAMES, grid - PRE_FRAME_OFFSET, config.loop_stride):
        k = bisect.bisect_left(ordered, pre45)
        near = k < len(ordered) and ordered[k] - pre45 <= config.loop_horizon
        samples.append(_Sample(sample_id(config.clip_id, pre45), pre45,
                               ordered[k] if near else None))  # fmt: skip
    return samples


# ---------------------------------------------------------------------------------------------
# Files


def _write_clips(reader: SessionReader, out: Path, times: list[float], origin: float, grid: int,
                 contact: list[_Sample], loop: list[_Sample], crf: int) -> None:  # fmt: skip
    """Stream the frames once onto the 30 fps grid, keeping only the last 60, and write each
    sample's clip (the 60 grid frames before its ``pre_45``) when the grid reaches it."""
    from forehand.forecasting.video import write_clip

    due: dict[int, list[Path]] = {}
    for root, samples in ((out, contact), (out / LOOP_DIR, loop)):
        for s in samples:
            due.setdefault(s.pre45, []).append(root / "cropped_videos_ant" / f"{s.sample_id}.mp4")
    window: deque[np.ndarray] = deque(maxlen=CLIP_FRAMES)
    source = reader.frames()
    index, image = -1, None
    last = max(due, default=0)
    for k in range(min(grid, last + 1)):
        for path in due.get(k, ()):
            write_clip(path, list(window), crf=crf)
        wanted = bisect.bisect_right(times, origin + k / FPS + 1e-9) - 1
        while index < wanted:
            index, (_, image) = index + 1, next(source)
        window.append(image)


def _uids(reader: SessionReader) -> tuple[str, str]:
    """Stable ids of the session's clip and video: from its start time and file name."""
    key = f"forehand-session:{reader.metadata.get('created_utc', '')}:{reader.path.name}"
    return str(uuid.uuid5(uuid.NAMESPACE_URL, key)), str(uuid.uuid5(uuid.NAMESPACE_URL, key + "/v"))


def _write_config(out: Path, reader: SessionReader, config: FromRecordingConfig,
                  found: Sequence[Dwell], frames: Sequence[int]) -> None:  # fmt: skip
    document: dict[str, Any] = {
        "recording": str(reader.path),
        "metadata": reader.metadata,
        "config": json.loads(json.dumps(dataclasses.asdict(config))),
        "contacts": [
            {"frame": f, "time": d.start, "seconds": d.seconds, "hand": d.hand,
             "workpiece": d.workpiece}
            for d, f in zip(found, frames)
        ],
    }  # fmt: skip
    write_json_atomic(out / CONFIG_FILE, document)


def _write_annotations(root: Path, clip: dict, samples: list[_Sample], hands, split: str,
                       kind: str) -> dict[str, int]:  # fmt: skip
    description = f"forehand session recording as FHP data, {kind} samples"

    def records(annotated: bool) -> list[dict]:
        frames = []
        for s in samples:
            keyframes = [*(s.pre45 + o for o in KEYFRAME_OFFSETS_FRAMES), s.contact]
            end = s.contact if annotated and s.contact is not None else s.pre45 + PRE_FRAME_OFFSET
            frames.append(sample_record(keyframes, hands, 0, end, annotated, fps=FPS))
        return [{**clip, "frames": frames}]

    counts = {}
    for name, holds in (("train", "train"), ("val", "val"), ("test_unannotated", "test")):
        clips = records(annotated=name != "test_unannotated") if split == holds else []
        document = annotation_document(name, clips, description=description)
        write_annotations(root / "annotations" / annotation_filename(name), document, True)
        counts[name] = len(samples) if split == holds else 0
    truth = records(annotated=True) if split == "test" else []
    document = annotation_document("test", truth, description=description)
    write_annotations(root / "annotations" / TEST_GROUNDTRUTH, document, overwrite=True)
    return counts
