"""A compact generator of tiny Ego4D FHP datasets for the forecasting tests.

Each canonical clip shows a flat table with four coloured squares and two hands (skin-coloured
discs, the left one on the left half) gliding between random points, now and then below the
bottom edge, out of view. Samples start every ``SAMPLE_STRIDE`` frames from frame 60 on, with
the FHP timing (pre_30/15/pre_frame 15/30/45 frames after pre_45, the contact 0..30 frames after
pre_frame). A hand out of view is missing in all three Ego4D ways: absent from ``boxes``, a
keyframe without ``boxes`` (or with ``"boxes": []``), a sample without ``contact_frame``.
Everything follows from the seed.

This is test data only: forehand's data source is the simulated workcell's exporter
(``forehand sim export-fhp``), which writes the same layout.
"""

from __future__ import annotations

import uuid
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from forehand.forecasting.annotations import (
    annotation_document,
    sample_record,
    write_annotations,
)
from forehand.forecasting.fhp_format import (
    CLIP_FRAMES,
    FPS,
    KEYFRAME_OFFSETS_FRAMES,
    KEYFRAMES,
    MAX_CONTACT_LEAD,
    PRE_FRAME_OFFSET,
    TEST_GROUNDTRUTH,
    annotation_filename,
    sample_id,
)
from forehand.forecasting.video import write_clip

FILES = {"train": "train", "val": "val", "test_unannotated": "test"}  # file split -> clip split
SAMPLE_STRIDE = 37  # frames between one sample's pre_45 and the next
HAND_RADIUS = 7  # pixels
OFF_VIEW = 0.4  # chance that a hand's next point is below the frame


@dataclass(frozen=True)
class TinySample:
    sample_id: str
    pre45: int  # clip frame
    contact: int  # clip frame
    contact_key: bool  # False: the contact_frame key is left out
    empty_boxes: tuple[bool, ...]  # keyframe without a visible hand: "boxes": [] (else no key)

    @property
    def keyframes(self) -> tuple[int, ...]:
        return (*(self.pre45 + offset for offset in KEYFRAME_OFFSETS_FRAMES), self.contact)


@dataclass(frozen=True, eq=False)
class TinyClip:
    split: str  # train, val or test
    clip_id: int
    clip_uid: str
    video_uid: str
    frame_offset: int  # video frame = clip frame + frame_offset
    size: tuple[int, int]  # (width, height)
    hands: np.ndarray  # (T, 2, 2) left and right hand centres, pixels, to 0.01 px
    samples: tuple[TinySample, ...]

    @property
    def visible(self) -> np.ndarray:
        """(T, 2): the hand's centre is inside the frame."""
        (width, height), x, y = self.size, self.hands[..., 0], self.hands[..., 1]
        return (x >= 0) & (x <= width - 1) & (y >= 0) & (y <= height - 1)

    def record(self, annotated: bool = True) -> dict[str, Any]:
        """This clip's entry of ``clips`` in an annotation file."""

        def hands(frame: int):
            return tuple(self.hands[frame, h] if self.visible[frame, h] else None for h in (0, 1))

        frames = []
        for s in self.samples:
            keyframes = [*s.keyframes[:-1], s.contact if s.contact_key else None]
            end = s.contact if annotated else s.pre45 + PRE_FRAME_OFFSET
            frames.append(
                sample_record(
                    keyframes, hands, self.frame_offset, end, annotated, s.empty_boxes, FPS
                )
            )
        ids = {"clip_id": self.clip_id, "clip_uid": self.clip_uid, "video_uid": self.video_uid}
        return {**ids, "frames": frames}


def make_clips(
    seed: int = 0,
    counts: tuple[int, int, int] = (3, 2, 2),
    num_frames: int = 255,
    size: tuple[int, int] = (128, 96),
) -> list[TinyClip]:
    """``counts`` train, val and test clips of ``num_frames`` frames at ``size`` (w, h)."""
    rng = np.random.default_rng(seed)
    clips = []
    for split, count in zip(("train", "val", "test"), counts):
        for _ in range(count):
            clip_id, offset = 100 + len(clips), int(rng.integers(0, 9000))
            hands = np.stack([_path(rng, hand, num_frames, *size) for hand in (0, 1)], axis=1)
            last = num_frames - PRE_FRAME_OFFSET - MAX_CONTACT_LEAD
            samples = tuple(
                TinySample(
                    sample_id=sample_id(clip_id, pre45 + offset),
                    pre45=pre45,
                    contact=pre45 + PRE_FRAME_OFFSET + int(rng.integers(0, MAX_CONTACT_LEAD + 1)),
                    contact_key=bool(rng.random() > 0.15),
                    empty_boxes=tuple(bool(b) for b in rng.random(len(KEYFRAMES)) < 0.5),
                )
                for pre45 in range(CLIP_FRAMES, last, SAMPLE_STRIDE)
            )
            clips.append(
                TinyClip(split, clip_id, _uuid(rng), _uuid(rng), offset, size, hands, samples)
            )
    return clips


def _uuid(rng: np.random.Generator) -> str:
    return str(uuid.UUID(int=int.from_bytes(rng.bytes(16), "big"), version=4))


def _path(rng: np.random.Generator, hand: int, num_frames: int, width: int, height: int):
    """(T, 2) one hand's centres: straight glides of 12-40 frames to random points, then holds."""
    low, high = (0.1 + 0.45 * hand) * width, (0.45 + 0.45 * hand) * width
    point = np.array([rng.uniform(low, high), rng.uniform(0.3, 0.9) * height])
    pieces = []
    while sum(len(p) for p in pieces) < num_frames:
        below = rng.random() < OFF_VIEW
        y = height + 2 * HAND_RADIUS if below else rng.uniform(0.15, 0.9) * height
        goal = np.array([rng.uniform(low, high), y])
        steps = int(rng.integers(12, 41))
        pieces += [point + (goal - point) * (np.arange(1, steps + 1)[:, None] / steps)]
        pieces += [np.repeat(goal[None], int(rng.integers(0, 16)), axis=0)]
        point = goal
    return np.round(np.concatenate(pieces)[:num_frames], 2)


def render(clip: TinyClip) -> np.ndarray:
    """(T, H, W, 3) uint8 frames of a clip."""
    width, height = clip.size
    rng = np.random.default_rng(clip.clip_id)
    table = np.array([168, 140, 110]) + rng.integers(-20, 21, 3)
    background = np.broadcast_to(table, (height, width, 3)).astype(np.uint8).copy()
    for x in np.linspace(0.2, 0.8, 4) * width:
        y, half = int(0.3 * height), 5
        background[y - half : y + half, int(x) - half : int(x) + half] = rng.integers(0, 256, 3)
    frames = np.repeat(background[None], len(clip.hands), axis=0)
    ys, xs = np.mgrid[0:height, 0:width].astype(np.float32)
    for hand, skin in zip((0, 1), ((224, 180, 150), (200, 150, 120))):
        cx = clip.hands[:, hand, 0, None, None].astype(np.float32)
        cy = clip.hands[:, hand, 1, None, None].astype(np.float32)
        frames[(xs - cx) ** 2 + (ys - cy) ** 2 <= HAND_RADIUS**2] = skin
    return frames


@dataclass(frozen=True)
class TinyDataset:
    """A dataset on disk in Ego4D's layout, with the clips it was made from."""

    root: Path
    clips: tuple[TinyClip, ...]

    @property
    def splits(self) -> dict[str, Path]:
        return {key: self.root / "annotations" / annotation_filename(key) for key in FILES}

    @property
    def test_groundtruth(self) -> Path:
        return self.root / "annotations" / TEST_GROUNDTRUTH

    @property
    def clips_dir(self) -> Path:
        return self.root / "clips"

    @property
    def cropped_dir(self) -> Path:
        return self.root / "cropped_videos_ant"

    @property
    def num_samples(self) -> dict[str, int]:
        return {
            key: sum(len(c.samples) for c in self.clips if c.split == split)
            for key, split in FILES.items()
        }

    @property
    def frame_sizes(self) -> dict[str, tuple[int, int]]:
        """clip_uid -> (height, width)."""
        return {c.clip_uid: (c.size[1], c.size[0]) for c in self.clips}


def write_dataset(root: Path, clips: list[TinyClip]) -> TinyDataset:
    """Write canonical clips, the samples' 60-frame clips and the annotation files."""
    for clip in clips:
        frames = render(clip)
        write_clip(root / "clips" / f"{clip.clip_uid}.mp4", frames)
        for s in clip.samples:
            observed = frames[s.pre45 - CLIP_FRAMES : s.pre45]
            write_clip(root / "cropped_videos_ant" / f"{s.sample_id}.mp4", observed)
    dataset = TinyDataset(Path(root), tuple(clips))
    for key, split in (*FILES.items(), (TEST_GROUNDTRUTH, "test")):
        annotated = key != "test_unannotated"
        records = [c.record(annotated) for c in clips if c.split == split]
        name = "test" if key == TEST_GROUNDTRUTH else key
        document = annotation_document(name, records, description="forehand test data")
        path = dataset.test_groundtruth if key == TEST_GROUNDTRUTH else dataset.splits[key]
        write_annotations(path, document)
    return dataset
