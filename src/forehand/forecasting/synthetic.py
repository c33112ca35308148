"""Seeded synthetic FHP datasets: a table, workpieces and two hands that reach for them.

Each canonical clip is one *episode* seen by an overhead camera: a textured table, ``num_targets``
coloured workpieces (squares), and two skin-coloured hands (palm + fingers ellipses and a forearm
band entering from the bottom edge; the left hand on the left half, the right on the right).
The hands rest near the bottom edge and reach for workpieces with minimum-jerk motion
(``x(s) = x0 + (x1 - x0)(10 s^3 - 15 s^4 + 6 s^5)``) lasting 0.6-1.5 s by Fitts's law, hold
each for 0.3-1.0 s (the *contact*: the first frame at the workpiece), then return or go straight
on to another workpiece; sometimes they rest, abort a reach half-way or leave the view (then
they are missing in the annotations).

Making the future predictable from the 2 observed seconds: with the FHP timing (``pre_frame`` up
to 30 frames before contact, ``pre_45`` 45 frames before that) the observed window ends 1.5-2.5 s
before the contact, before a 0.6-1.5 s reach has begun. So, as in a pick-to-light assembly
cell, the workpiece a hand will reach for lights up (a ring in the hand's colour: cyan for the
left hand, magenta for the right) 1.9-2.2 s before the reach begins, inside the observed window
for almost every sample: the ring's place says where the hand goes, its onset when. A model that
watches the clip can beat a mean-position baseline by a wide margin (a hand-written planner that
reads the cues from the ground truth gets about half the mean baseline's M.Disp and a seventh
of its C.Disp for the contacting hand); a blind one cannot.

Every contact whose ``pre_45`` has 60 frames of video before it becomes one sample; see
:func:`make_synthetic_dataset` for the files written. All randomness comes from ``config.seed``.
"""

from __future__ import annotations

import json
import tomllib
import uuid
from dataclasses import asdict, dataclass, fields
from pathlib import Path
from typing import Any

import numpy as np

from .annotations import annotation_document, sample_record, write_annotations
from .fhp_format import (
    CLIP_FRAMES,
    CONTACT_KEYFRAME,
    FPS,
    KEYFRAME_OFFSETS_FRAMES,
    KEYFRAMES,
    annotation_filename,
    sample_id,
)
from .video import write_clip

PRE_FRAME_OFFSET = KEYFRAME_OFFSETS_FRAMES[-1]  # pre_frame - pre_45, in frames
MAX_CONTACT_LEAD = 30  # contact_frame - pre_frame is drawn from 0..30 frames
SPLIT_FILES = ("train", "val", "test_unannotated")
TEST_GROUNDTRUTH = "fho_hands_test_groundtruth.json"
CONFIG_FILE = "synthetic_config.json"
CUE_RGB = np.array([[0, 230, 255], [255, 40, 200]], dtype=np.float32)  # left cyan, right magenta
_TABLE_RGB = np.array([[168, 140, 110], [150, 150, 145], [120, 130, 140], [185, 170, 150]])
_SKIN_RGB = np.array([[224, 180, 150], [200, 150, 120], [160, 110, 85], [240, 200, 175]])
_PIECE_RGB = np.array(
    [[200, 40, 40], [40, 160, 60], [40, 70, 200], [230, 140, 30], [220, 200, 40],
     [120, 60, 160], [20, 120, 120], [240, 240, 235]]
)  # fmt: skip


@dataclass(frozen=True)
class SyntheticConfig:
    """Settings of :func:`make_synthetic_dataset`; every duration is in seconds at 30 fps.

    ``frame_size`` is (width, height), or a tuple of them: clip i then gets size i mod len, so
    a dataset mixes frame sizes as Ego4D does. ``absent_probability``: a hand stays out of view
    for a whole episode; ``leave_probability``, ``rest_probability``: chance that a resting hand
    next leaves the view for 1-3 s or rests on, otherwise it starts working (reaching);
    ``abort_probability``: a reach stops half-way; ``chain_probability``: after a contact the hand
    goes straight on to another workpiece; ``contact_dropout``: the ``contact_frame`` key is
    left out of a sample (the third way Ego4D marks a missing hand).
    """

    frame_size: tuple[int, int] | tuple[tuple[int, int], ...] = (128, 96)
    train_clips: int = 8
    val_clips: int = 2
    test_clips: int = 2
    episode_seconds: float = 12.0
    num_targets: int = 4
    absent_probability: float = 0.05
    leave_probability: float = 0.07
    rest_probability: float = 0.15
    abort_probability: float = 0.1
    chain_probability: float = 0.35
    contact_dropout: float = 0.05
    reach_seconds: tuple[float, float] = (0.6, 1.5)
    hold_seconds: tuple[float, float] = (0.3, 1.0)
    cue_lead_seconds: tuple[float, float] = (1.9, 2.2)
    seed: int = 0

    def __post_init__(self) -> None:
        object.__setattr__(self, "frame_size", _normalise_sizes(self.frame_size))
        for name in ("reach_seconds", "hold_seconds", "cue_lead_seconds"):
            object.__setattr__(self, name, tuple(getattr(self, name)))
        for width, height in self.sizes:
            if width < 32 or height < 32 or width % 2 or height % 2:
                raise ValueError(f"frame_size must be even and >= 32 pixels, got {width}x{height}")
        for name in ("train_clips", "val_clips", "test_clips", "num_targets", "seed"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or value < 0:
                raise ValueError(f"{name} must be a non-negative integer, got {value!r}")
        if self.train_clips + self.val_clips + self.test_clips == 0:
            raise ValueError("train_clips, val_clips and test_clips must not all be 0")
        if not 1 <= self.num_targets <= 12:
            raise ValueError(f"num_targets must be in 1..12, got {self.num_targets}")
        shortest = (CLIP_FRAMES + PRE_FRAME_OFFSET + MAX_CONTACT_LEAD + 1) / FPS
        if not self.episode_seconds >= shortest:
            raise ValueError(
                f"episode_seconds must be at least {shortest:.2f} so that one sample fits, "
                f"got {self.episode_seconds}"
            )
        for name in ("absent_probability", "leave_probability", "rest_probability",
                     "abort_probability", "chain_probability", "contact_dropout"):  # fmt: skip
            if not 0.0 <= getattr(self, name) <= 1.0:
                raise ValueError(f"{name} must be in [0, 1], got {getattr(self, name)}")
        if self.leave_probability + self.rest_probability >= 1.0:
            raise ValueError("leave_probability + rest_probability must be below 1 (hands work)")
        for name in ("reach_seconds", "hold_seconds", "cue_lead_seconds"):
            value = getattr(self, name)
            if len(value) != 2 or not 0.0 < value[0] <= value[1]:
                raise ValueError(f"{name} must be a range (low, high) with 0 < low <= high")

    @property
    def sizes(self) -> tuple[tuple[int, int], ...]:
        """The (width, height) frame sizes, clip i using ``sizes[i % len(sizes)]``."""
        return self.frame_size  # type: ignore[return-value]  # normalised in __post_init__

    @property
    def episode_frames(self) -> int:
        return int(round(self.episode_seconds * FPS))

    def clips(self, split: str) -> int:
        """Number of canonical clips of ``split`` ("train", "val" or "test")."""
        return {"train": self.train_clips, "val": self.val_clips, "test": self.test_clips}[split]

    def to_dict(self) -> dict[str, Any]:
        return {key: _listify(value) for key, value in asdict(self).items()}

    @classmethod
    def from_dict(cls, values: dict[str, Any]) -> SyntheticConfig:
        known = {f.name for f in fields(cls)}
        unknown = set(values) - known
        if unknown:
            raise ValueError(
                f"unknown synthetic settings {sorted(unknown)}; known: {sorted(known)}"
            )
        return cls(**values)

    @classmethod
    def from_toml(cls, path: str | Path, table: str = "synthetic") -> SyntheticConfig:
        """Read the ``[synthetic]`` table of a TOML file (or its top level when there is none)."""
        with open(path, "rb") as handle:
            document = tomllib.load(handle)
        try:
            return cls.from_dict(document.get(table, document))
        except (TypeError, ValueError) as error:
            raise ValueError(f"{path}: {error}") from None


def _normalise_sizes(value: Any) -> tuple[tuple[int, int], ...]:
    try:
        sizes = list(value)
        if len(sizes) == 2 and all(isinstance(v, int) for v in sizes):
            sizes = [sizes]
        result = tuple((int(w), int(h)) for w, h in sizes)
        if not result or any(not isinstance(v, int) for pair in sizes for v in pair):
            raise ValueError
    except (TypeError, ValueError):
        raise ValueError(
            f"frame_size must be (width, height) or a list of them, got {value!r}"
        ) from None
    return result


def _listify(value: Any) -> Any:
    return [_listify(v) for v in value] if isinstance(value, tuple) else value


# ---------------------------------------------------------------------------------------------
# Episodes: the scene, the hands' motion and the samples, before any pixel is drawn


@dataclass(frozen=True)
class Contact:
    """Hand ``hand`` (0 left, 1 right) arrives at workpiece ``target`` at clip frame ``frame``."""

    frame: int
    hand: int
    target: int


@dataclass(frozen=True)
class Cue:
    """Workpiece ``target`` is lit in hand ``hand``'s colour for clip frames ``start .. stop-1``."""

    start: int
    stop: int
    hand: int
    target: int


@dataclass(frozen=True)
class SampleSpec:
    """One FHP sample of an episode (clip-level frames) and how its missing hands are written.

    ``empty_boxes[k]``: keyframe k with no visible hand gets ``"boxes": []`` (else no ``boxes``
    key); ``contact_key``: whether the ``contact_frame`` key is written at all.
    """

    sample_id: str
    pre45: int
    contact: int
    hand: int
    empty_boxes: tuple[bool, ...]
    contact_key: bool

    @property
    def keyframes(self) -> tuple[int, ...]:
        """Clip frames of pre_45, pre_30, pre_15, pre_frame, contact_frame."""
        return (*(self.pre45 + offset for offset in KEYFRAME_OFFSETS_FRAMES), self.contact)


@dataclass(frozen=True, eq=False)
class Scene:
    """What stays fixed in an episode: frame size, table, workpieces, hand geometry, colours."""

    width: int
    height: int
    targets: np.ndarray  # (n, 2) workpiece centres, pixels
    target_half: int  # half the side of a workpiece square
    target_rgb: np.ndarray  # (n, 3)
    table_rgb: np.ndarray  # (3,)
    skin_rgb: np.ndarray  # (3,)
    rest: np.ndarray  # (2, 2) rest pose of the left and right hand
    anchors: np.ndarray  # (2, 2) where each forearm comes from (below the frame)
    palm_axes: tuple[float, float]  # semi-axes along and across the forearm
    arm_half_width: float
    texture_seed: int


@dataclass(frozen=True, eq=False)
class Episode:
    """One canonical clip: ids, scene, per-frame hand centres and the samples cut from it.

    ``hand_xy`` is (T, 2, 2): frame, hand (left, right), (x, y) in pixels, rounded to 0.01 px as
    written to the annotations; a hand is visible when its centre is inside the frame.
    Video-level frame = clip frame + ``frame_offset``.
    """

    split: str
    clip_id: int
    clip_uid: str
    video_uid: str
    frame_offset: int
    scene: Scene
    hand_xy: np.ndarray
    contacts: tuple[Contact, ...]
    cues: tuple[Cue, ...]
    samples: tuple[SampleSpec, ...]

    @property
    def num_frames(self) -> int:
        return len(self.hand_xy)

    @property
    def visible(self) -> np.ndarray:
        """(T, 2) bool: the hand centre lies inside the frame."""
        x, y = self.hand_xy[..., 0], self.hand_xy[..., 1]
        w, h = self.scene.width, self.scene.height
        return (x >= 0) & (x <= w - 1) & (y >= 0) & (y <= h - 1)


def generate_episodes(config: SyntheticConfig) -> list[Episode]:
    """All episodes of all splits (train, val, test), deterministic in ``config.seed``."""
    episodes: list[Episode] = []
    first_clip_id = int(np.random.default_rng([config.seed, 2]).integers(100, 900))
    for split_index, split in enumerate(("train", "val", "test")):
        for index in range(config.clips(split)):
            number = len(episodes)
            if index % 2 == 0:  # every two clips of a split are parts of one longer video
                video_rng = np.random.default_rng([config.seed, 1, split_index, index])
                video_uid = _uuid(video_rng)
                frame_offset = int(video_rng.integers(0, 9000))
            rng = np.random.default_rng([config.seed, 0, split_index, index])
            size = config.sizes[number % len(config.sizes)]
            episodes.append(
                make_episode(
                    rng, config, split, first_clip_id + number, video_uid, frame_offset, size
                )
            )
            frame_offset += config.episode_frames + int(video_rng.integers(300, 3000))
    return episodes


def make_episode(
    rng: np.random.Generator,
    config: SyntheticConfig,
    split: str,
    clip_id: int,
    video_uid: str,
    frame_offset: int,
    size: tuple[int, int],
) -> Episode:
    """One episode: scene, both hands' motion, cues, and the samples of its contacts."""
    clip_uid = _uuid(rng)
    scene = _make_scene(rng, config, *size)
    num_frames = config.episode_frames
    hand_xy = np.empty((num_frames, 2, 2))
    contacts: list[Contact] = []
    cues: list[Cue] = []
    busy: list[tuple[int, int, int]] = []  # (start, stop, target): the other hand keeps away
    for hand in (0, 1):
        planner = _HandPlanner(rng, config, scene, hand, num_frames, busy)
        hand_xy[:, hand] = planner.run()
        contacts += [c for c in planner.contacts if c.frame < num_frames]
        cues += [Cue(c.start, min(c.stop, num_frames), c.hand, c.target) for c in planner.cues]
        busy += planner.busy
    contacts.sort(key=lambda c: (c.frame, c.hand))
    hand_xy = np.round(hand_xy, 2)
    samples = _make_samples(rng, config, contacts, clip_id, frame_offset, hand_xy, scene)
    return Episode(
        split=split,
        clip_id=clip_id,
        clip_uid=clip_uid,
        video_uid=video_uid,
        frame_offset=frame_offset,
        scene=scene,
        hand_xy=hand_xy,
        contacts=tuple(contacts),
        cues=tuple(cues),
        samples=samples,
    )


def _uuid(rng: np.random.Generator) -> str:
    return str(uuid.UUID(int=int.from_bytes(rng.bytes(16), "big"), version=4))


def _make_scene(
    rng: np.random.Generator, config: SyntheticConfig, width: int, height: int
) -> Scene:
    short = min(width, height)
    half = max(3, int(round(0.07 * short)))
    targets = _place_targets(rng, config.num_targets, width, height, half)
    rest_x = np.array([rng.uniform(0.18, 0.36), rng.uniform(0.64, 0.82)]) * width
    rest = np.stack([rest_x, rng.uniform(0.8, 0.86, 2) * height], axis=1)
    anchors = np.stack([rest_x + np.array([-0.08, 0.08]) * width, np.full(2, 1.45 * height)], 1)
    pieces = _PIECE_RGB[rng.permutation(len(_PIECE_RGB))][np.arange(config.num_targets) % 8]
    return Scene(
        width=width,
        height=height,
        targets=targets,
        target_half=half,
        target_rgb=np.clip(pieces + rng.integers(-15, 16, pieces.shape), 0, 255),
        table_rgb=np.clip(_TABLE_RGB[rng.integers(4)] + rng.integers(-15, 16, 3), 0, 255),
        skin_rgb=np.clip(_SKIN_RGB[rng.integers(4)] + rng.integers(-10, 11, 3), 0, 255),
        rest=rest,
        anchors=anchors,
        palm_axes=(0.085 * short, 0.075 * short),
        arm_half_width=0.05 * short,
        texture_seed=int(rng.integers(2**31)),
    )


def _place_targets(
    rng: np.random.Generator, count: int, width: int, height: int, half: int
) -> np.ndarray:
    """Workpiece centres in the upper two thirds of the table, their cue rings never touching."""
    gap = 2 * (half + 3) + 3
    low = np.array([0.1 * width + half + 3, 0.1 * height + half + 3])
    high = np.array([0.9 * width - half - 3, 0.64 * height])
    for _ in range(50):
        centres: list[np.ndarray] = []
        for _ in range(200 * count):
            point = np.round(rng.uniform(low, high))
            if all(np.abs(point - c).max() >= gap for c in centres):
                centres.append(point)
                if len(centres) == count:
                    return np.array(centres)
    raise ValueError(f"cannot place {count} workpieces on a {width}x{height} frame")


class _HandPlanner:
    """Plans one hand's motion frame by frame: rest, reach, hold, return, leave."""

    def __init__(
        self,
        rng: np.random.Generator,
        config: SyntheticConfig,
        scene: Scene,
        hand: int,
        num_frames: int,
        other_busy: list[tuple[int, int, int]],
    ) -> None:
        self.rng, self.config, self.scene, self.hand = rng, config, scene, hand
        self.num_frames, self.other_busy = num_frames, other_busy
        self.pieces: list[np.ndarray] = []
        self.t = 0
        self.xy = self._rest_point()
        self.contacts: list[Contact] = []
        self.cues: list[Cue] = []
        self.busy: list[tuple[int, int, int]] = []

    def run(self) -> np.ndarray:
        """(T, 2) hand centres."""
        config = self.config
        if self.rng.random() < config.absent_probability:
            self.xy = self._off_point()
            self._hold(self.num_frames)
        self._hold(self._frames((0.05, 1.0)))
        while self.t < self.num_frames:
            u = self.rng.random()
            if u < config.leave_probability:
                self._leave()
            elif u < config.leave_probability + config.rest_probability:
                self._hold(self._frames((0.5, 2.0)))
            else:
                self._work()
        return np.concatenate(self.pieces)[: self.num_frames]

    def _frames(self, seconds: tuple[float, float]) -> int:
        return max(1, int(round(self.rng.uniform(*seconds) * FPS)))

    def _hold(self, n: int) -> None:
        self.pieces.append(np.repeat(self.xy[None], n, axis=0))
        self.t += n

    def _move(self, goal: np.ndarray, n: int) -> None:
        """Minimum-jerk motion to ``goal``; the hand is there at frame ``t + n``."""
        s = np.arange(n) / n
        profile = s**3 * (10 - 15 * s + 6 * s**2)
        self.pieces.append(self.xy + (goal - self.xy) * profile[:, None])
        self.xy = np.asarray(goal, dtype=float)
        self.t += n

    def _rest_point(self) -> np.ndarray:
        return self.scene.rest[self.hand] + self.rng.normal(0, 0.02 * self.scene.height, 2)

    def _off_point(self) -> np.ndarray:
        a, _ = self.scene.palm_axes
        return np.array([self.scene.rest[self.hand][0], self.scene.height + 2.5 * a + 4])

    def _leave(self) -> None:
        self._move(self._off_point(), self._frames((0.5, 1.0)))
        self._hold(self._frames((1.0, 3.0)))
        self._move(self._rest_point(), self._frames((0.5, 1.0)))

    def _work(self) -> None:
        """Reach for one workpiece or a chain of them, then return to rest."""
        config = self.config
        self._hold(self._frames((0.2, 1.0)))
        current = None
        while self.t < self.num_frames:
            hold = self._frames(config.hold_seconds)
            cue_on = max(0, self.t - self._frames(config.cue_lead_seconds))
            target = self._choose(
                current, cue_on, self.t + hold + int(config.reach_seconds[1] * FPS)
            )
            if target is None:
                break
            goal = self.scene.targets[target] + self.rng.normal(0, 0.015 * self.scene.height, 2)
            reach = self._reach_frames(goal)
            if self.rng.random() < config.abort_probability:
                fraction = self.rng.uniform(0.3, 0.7)
                partial = self.xy + (goal - self.xy) * fraction
                self._move(partial, max(1, round(reach * (0.4 + 0.6 * fraction))))
                self._light(cue_on, target)
                self._hold(self._frames((0.1, 0.3)))
                break
            self._move(goal, reach)
            self.contacts.append(Contact(self.t, self.hand, target))
            self._light(cue_on, target)
            self._hold(hold)
            self.busy[-1] = (cue_on, self.t, target)
            current = target
            if self.rng.random() >= config.chain_probability:
                break
        self._move(self._rest_point(), self._frames((0.6, 1.2)))

    def _reach_frames(self, goal: np.ndarray) -> int:
        """Fitts's law: 0.45 s + 0.25 s per bit of log2(1 + distance / size), with noise."""
        bits = np.log2(1 + np.hypot(*(goal - self.xy)) / (2 * self.scene.target_half))
        seconds = 0.45 + 0.25 * bits + self.rng.normal(0, 0.05)
        return int(round(np.clip(seconds, *self.config.reach_seconds) * FPS))

    def _light(self, start: int, target: int) -> None:
        self.cues.append(Cue(start, self.t, self.hand, target))
        self.busy.append((start, self.t, target))

    def _choose(self, current: int | None, start: int, stop: int) -> int | None:
        """A workpiece not lit or held in ``start .. stop`` (by either hand), own half preferred."""
        busy = self.other_busy + self.busy
        free = [
            i
            for i in range(len(self.scene.targets))
            if i != current and not any(b0 < stop and start < b1 and i == bt for b0, b1, bt in busy)
        ]
        if not free:
            return None
        own_half = (self.scene.targets[free, 0] < self.scene.width / 2) == (self.hand == 0)
        weights = np.where(own_half, 5.0, 1.0)
        return free[int(self.rng.choice(len(free), p=weights / weights.sum()))]


def _make_samples(
    rng: np.random.Generator,
    config: SyntheticConfig,
    contacts: list[Contact],
    clip_id: int,
    frame_offset: int,
    hand_xy: np.ndarray,
    scene: Scene,
) -> tuple[SampleSpec, ...]:
    """One sample per contact whose pre_45 has 60 frames before it; pre_45 frames are unique."""
    samples: dict[int, SampleSpec] = {}
    for contact in contacts:
        for lead in rng.permutation(MAX_CONTACT_LEAD + 1):
            pre45 = contact.frame - int(lead) - PRE_FRAME_OFFSET
            if pre45 >= CLIP_FRAMES and pre45 not in samples:
                break
        else:
            continue
        both_missing_at_contact = not _visible(hand_xy[contact.frame], scene).any()
        drop_contact = rng.random() < config.contact_dropout or (
            both_missing_at_contact and rng.random() < 1 / 3
        )
        samples[pre45] = SampleSpec(
            sample_id=sample_id(clip_id, pre45 + frame_offset),
            pre45=pre45,
            contact=contact.frame,
            hand=contact.hand,
            empty_boxes=tuple(bool(v) for v in rng.random(len(KEYFRAMES)) < 0.5),
            contact_key=not drop_contact,
        )
    return tuple(samples[key] for key in sorted(samples))


def _visible(xy: np.ndarray, scene: Scene) -> np.ndarray:
    x, y = xy[..., 0], xy[..., 1]
    return (x >= 0) & (x <= scene.width - 1) & (y >= 0) & (y <= scene.height - 1)


# ---------------------------------------------------------------------------------------------
# Rendering (numpy, vectorised within each frame's hand bounding box)


def render_episode(episode: Episode) -> np.ndarray:
    """All frames of an episode, uint8 (T, H, W, 3) RGB."""
    scene = episode.scene
    frames = np.empty((episode.num_frames, scene.height, scene.width, 3), dtype=np.uint8)
    frames[:] = render_background(scene)
    rings = [_ring(scene, i) for i in range(len(scene.targets))]
    for cue in episode.cues:
        frames[cue.start : cue.stop, rings[cue.target]] = CUE_RGB[cue.hand].astype(np.uint8)
    xs = np.arange(scene.width, dtype=np.float32)
    ys = np.arange(scene.height, dtype=np.float32)
    for t in range(episode.num_frames):
        for hand in (0, 1):
            _draw_hand(frames[t], episode.hand_xy[t, hand], scene.anchors[hand], scene, xs, ys)
    return frames


def render_background(scene: Scene) -> np.ndarray:
    """The static table with its workpieces and their shadows, uint8 (H, W, 3)."""
    rng = np.random.default_rng(scene.texture_seed)
    h, w = scene.height, scene.width
    low = _smooth_noise(rng, h, w, cell=12)
    y, x = np.mgrid[0:h, 0:w].astype(np.float32)
    angle, period = rng.uniform(-0.3, 0.3), rng.uniform(5, 9)
    grain = np.sin(2 * np.pi * (y * np.cos(angle) + x * np.sin(angle)) / period + 3 * low)
    light = 1 + 0.07 * low + 0.035 * grain + 0.02 * rng.standard_normal((h, w))
    image = scene.table_rgb.astype(np.float32) * light[..., None]
    half = scene.target_half
    for (cx, cy), rgb in zip(scene.targets, scene.target_rgb):
        shadow = (np.abs(x - cx - 2) <= half) & (np.abs(y - cy - 2) <= half)
        image[shadow] *= 0.72
        inside = (np.abs(x - cx) <= half) & (np.abs(y - cy) <= half)
        edge = inside & ((np.abs(x - cx) >= half - 0.5) | (np.abs(y - cy) >= half - 0.5))
        shade = 1.05 - 0.12 * (y - cy + half) / (2 * half)
        image[inside] = rgb * shade[inside, None]
        image[edge] *= 0.6
    return np.clip(image, 0, 255).astype(np.uint8)


def _smooth_noise(rng: np.random.Generator, h: int, w: int, cell: int) -> np.ndarray:
    """Bilinearly upsampled Gaussian noise on a ``cell``-pixel grid, (h, w) float32."""
    grid = rng.standard_normal((h // cell + 2, w // cell + 2)).astype(np.float32)
    fy, fx = np.arange(h) / cell, np.arange(w) / cell
    iy, ix = fy.astype(int), fx.astype(int)
    wy, wx = (fy - iy)[:, None], (fx - ix)[None, :]
    top = grid[iy][:, ix] * (1 - wx) + grid[iy][:, ix + 1] * wx
    bottom = grid[iy + 1][:, ix] * (1 - wx) + grid[iy + 1][:, ix + 1] * wx
    return (top * (1 - wy) + bottom * wy).astype(np.float32)


def _ring(scene: Scene, target: int) -> np.ndarray:
    """(H, W) bool: the cue ring, two pixels wide, one pixel outside the workpiece."""
    y, x = np.mgrid[0 : scene.height, 0 : scene.width]
    cx, cy = scene.targets[target]
    d = np.maximum(np.abs(x - cx), np.abs(y - cy))
    return (d > scene.target_half + 1) & (d <= scene.target_half + 3)


def _draw_hand(
    frame: np.ndarray,
    centre: np.ndarray,
    anchor: np.ndarray,
    scene: Scene,
    xs: np.ndarray,
    ys: np.ndarray,
) -> None:
    """Draw forearm band, palm and fingers (ellipses along the forearm) into ``frame``."""
    a, b = scene.palm_axes
    arm = scene.arm_half_width
    cx, cy = float(centre[0]), float(centre[1])
    h, w = scene.height, scene.width
    if cy - 2 * a > h:
        return  # the hand (and the forearm below it) is out of view
    dx, dy = cx - anchor[0], cy - anchor[1]
    length = float(np.hypot(dx, dy))
    ux, uy = dx / length, dy / length  # unit vector from the elbow towards the fingers
    # where the forearm crosses the bottom edge (the anchor is below the frame)
    s = min(1.0, max(0.0, (h + arm - cy) / (anchor[1] - cy))) if anchor[1] != cy else 0.0
    px = cx + (anchor[0] - cx) * s
    reach = 1.6 * a + arm
    x0, x1 = max(0, int(min(cx, px) - reach)), min(w, int(max(cx, px) + reach) + 2)
    y0, y1 = max(0, int(cy - reach)), min(h, int(max(cy, h)) + 1)
    if x0 >= x1 or y0 >= y1:
        return
    X = xs[None, x0:x1] - cx
    Y = ys[y0:y1, None] - cy
    along = X * ux + Y * uy  # > 0 towards the fingers
    across = Y * ux - X * uy
    r_palm = (along / a) ** 2 + (across / b) ** 2
    r_fingers = ((along - 0.9 * a) / (0.65 * a)) ** 2 + (across / (0.85 * b)) ** 2
    hand = np.minimum(r_palm, r_fingers)
    on_arm = (along < 0) & (along > -length) & (np.abs(across) < arm)
    mask = on_arm | (hand < 1)
    shade = np.where(hand < 1, 1.0 - 0.28 * hand, 0.85 - 0.25 * (across / arm) ** 2)
    region = frame[y0:y1, x0:x1]
    colour = (scene.skin_rgb.astype(np.float32) * shade[..., None]).astype(np.uint8)
    region[mask] = colour[mask]


# ---------------------------------------------------------------------------------------------
# Annotation records


def clip_record(episode: Episode, annotated: bool = True) -> dict[str, Any]:
    """The episode's entry of ``clips`` in an annotation file, Ego4D's key order.

    Unannotated (the test file): no boxes, no ``contact_frame``, and the action ends at
    ``pre_frame`` so that nothing reveals the contact time.
    """
    return {
        "clip_id": episode.clip_id,
        "clip_uid": episode.clip_uid,
        "video_uid": episode.video_uid,
        "frames": [_frame_record(episode, spec, annotated) for spec in episode.samples],
    }


def _frame_record(episode: Episode, spec: SampleSpec, annotated: bool) -> dict[str, Any]:
    keyframes = list(spec.keyframes)
    if not spec.contact_key:
        keyframes[CONTACT_KEYFRAME] = None
    visible = episode.visible

    def hands(frame: int):
        return tuple(episode.hand_xy[frame, h] if visible[frame, h] else None for h in (0, 1))

    end = spec.contact if annotated else spec.pre45 + PRE_FRAME_OFFSET
    return sample_record(
        keyframes, hands, episode.frame_offset, end, annotated, spec.empty_boxes, FPS
    )


# ---------------------------------------------------------------------------------------------
# The dataset on disk


@dataclass(frozen=True)
class SyntheticDataset:
    """A synthetic dataset on disk, laid out as Ego4D FHP (``clips/``, ``annotations/``,
    ``cropped_videos_ant/``). ``splits`` maps "train", "val", "test_unannotated" to their
    annotation files; ``test_groundtruth`` is the annotated test file; ``frame_sizes`` maps
    clip_uid to (height, width)."""

    root: Path
    splits: dict[str, Path]
    num_samples: dict[str, int]
    test_groundtruth: Path
    frame_sizes: dict[str, tuple[int, int]]

    @property
    def clips_dir(self) -> Path:
        return self.root / "clips"

    @property
    def cropped_dir(self) -> Path:
        return self.root / "cropped_videos_ant"

    @property
    def config(self) -> SyntheticConfig:
        """The settings the dataset was made with."""
        return SyntheticConfig.from_dict(json.loads((self.root / CONFIG_FILE).read_text()))


def make_synthetic_dataset(
    root: str | Path,
    config: SyntheticConfig | None = None,
    overwrite: bool = False,
    progress: bool = True,
) -> SyntheticDataset:
    """Write a synthetic FHP dataset under ``root``; refuse if it already holds one.

    Writes ``clips/<clip_uid>.mp4`` (each whole episode, 30 fps H.264),
    ``cropped_videos_ant/<sample_id>.mp4`` (each sample's 60 observed frames, cut from the
    rendered frames, not from the re-decoded clip), ``annotations/fho_hands_{train,val,
    test_unannotated}.json`` and ``annotations/fho_hands_test_groundtruth.json`` (the test
    samples, annotated), ``frame_sizes.json`` and ``synthetic_config.json``. The annotations
    are written last, so a dataset whose ``annotations/`` exists is complete. ``overwrite``
    replaces an earlier dataset, deleting its mp4 files if ``root`` was made by this function.
    """
    from tqdm.auto import tqdm

    config = config or SyntheticConfig()
    root = Path(root)
    if (root / "annotations").exists():
        if not overwrite:
            raise FileExistsError(
                f"{root} already holds a dataset (annotations/ exists); pass overwrite=True"
            )
        _remove_previous(root)
    episodes = generate_episodes(config)
    for folder in ("clips", "cropped_videos_ant"):
        (root / folder).mkdir(parents=True, exist_ok=True)
    for episode in tqdm(episodes, desc="synthetic FHP clips", unit="clip", disable=not progress):
        frames = render_episode(episode)
        write_clip(root / "clips" / f"{episode.clip_uid}.mp4", frames)
        for spec in episode.samples:
            observed = frames[spec.pre45 - CLIP_FRAMES : spec.pre45]
            write_clip(root / "cropped_videos_ant" / f"{spec.sample_id}.mp4", observed)
    frame_sizes = {e.clip_uid: (e.scene.height, e.scene.width) for e in episodes}
    (root / "frame_sizes.json").write_text(json.dumps(frame_sizes, indent=1))
    (root / CONFIG_FILE).write_text(json.dumps(config.to_dict(), indent=1))
    return _write_annotations(root, config, episodes, frame_sizes)


def _write_annotations(
    root: Path, config: SyntheticConfig, episodes: list[Episode], frame_sizes: dict
) -> SyntheticDataset:
    description = f"forehand synthetic FHP data (seed {config.seed})"
    documents = {
        "train": ("train", [clip_record(e) for e in episodes if e.split == "train"]),
        "val": ("val", [clip_record(e) for e in episodes if e.split == "val"]),
        "test_unannotated": (
            "test_unannotated",
            [clip_record(e, annotated=False) for e in episodes if e.split == "test"],
        ),
    }
    annotations = root / "annotations"
    splits, num_samples = {}, {}
    for key, (split, clips) in documents.items():
        document = annotation_document(split, clips, description=description)
        splits[key] = write_annotations(annotations / annotation_filename(key), document, True)
        num_samples[key] = sum(len(clip["frames"]) for clip in clips)
    test = [clip_record(e) for e in episodes if e.split == "test"]
    groundtruth = write_annotations(
        annotations / TEST_GROUNDTRUTH,
        annotation_document("test", test, description=description),
        overwrite=True,
    )
    return SyntheticDataset(root, splits, num_samples, groundtruth, frame_sizes)


def open_synthetic_dataset(root: str | Path) -> SyntheticDataset:
    """The :class:`SyntheticDataset` that :func:`make_synthetic_dataset` wrote under ``root``."""
    from .annotations import read_annotations

    root = Path(root)
    annotations = root / "annotations"
    if not annotations.is_dir():
        raise FileNotFoundError(f"{root}: no synthetic dataset here (annotations/ is missing)")
    splits = {key: annotations / annotation_filename(key) for key in SPLIT_FILES}
    num_samples = {key: len(read_annotations(path).samples) for key, path in splits.items()}
    sizes = json.loads((root / "frame_sizes.json").read_text())
    frame_sizes = {uid: (int(h), int(w)) for uid, (h, w) in sizes.items()}
    return SyntheticDataset(root, splits, num_samples, annotations / TEST_GROUNDTRUTH, frame_sizes)


def _remove_previous(root: Path) -> None:
    """Delete what an earlier :func:`make_synthetic_dataset` wrote (only if it was one)."""
    if not (root / CONFIG_FILE).is_file():
        return  # not ours: leave the user's files alone and just write over them
    for folder in ("clips", "cropped_videos_ant"):
        for path in (root / folder).glob("*.mp4"):
            path.unlink()
    for path in (root / "annotations").glob("fho_hands_*.json"):
        path.unlink()
