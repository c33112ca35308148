"""Constants of the Ego4D Future Hand Prediction (FHP) format, in one place.

The five FHP keyframes, in target order, are p3, p2, p1, p, c = ``pre_45``, ``pre_30``,
``pre_15``, ``pre_frame``, ``contact_frame``. The observed clip is the 60 frames (2 s at 30 fps)
that end just before ``pre_45``. The regression target has 21 entries: for keyframe k entries
4k..4k+3 are ``x_left, y_left, x_right, y_right`` (pixels of the source frame), and entry 20 is
the contact delay ``contact_frame.frame - pre_45.frame`` in 30 fps frames.
"""

from __future__ import annotations

KEYFRAMES: tuple[str, ...] = ("pre_45", "pre_30", "pre_15", "pre_frame", "contact_frame")
KEYFRAME_NAMES: tuple[str, ...] = ("p3", "p2", "p1", "p", "c")
HANDS: tuple[str, ...] = ("left_hand", "right_hand")
FPS = 30.0
CLIP_FRAMES = 60  # observed frames per sample (2 s)
NUM_COORDINATES = 20  # 5 keyframes x 2 hands x (x, y)
CONTACT_DELAY_INDEX = 20
NUM_TARGETS = 21
CONTACT_KEYFRAME = 4
# Frames from pre_45 to each keyframe except the contact frame (whose offset is the delay).
KEYFRAME_OFFSETS_FRAMES: tuple[int, ...] = (0, 15, 30, 45)
PRE_FRAME_OFFSET = KEYFRAME_OFFSETS_FRAMES[-1]  # pre_frame - pre_45, in frames
# Ego4D's pre_frame lies up to 1 s before the contact; forehand's exported contact samples draw
# contact_frame - pre_frame from 0..MAX_CONTACT_LEAD frames.
MAX_CONTACT_LEAD = 30
# Ego4D scores its test split on its server; datasets forehand makes also ship the annotated
# test split under this name (forehand.forecasting.evaluate scores "test" against it).
TEST_GROUNDTRUTH = "fho_hands_test_groundtruth.json"

TOP_LEVEL_KEYS: tuple[str, ...] = ("version", "date", "description", "manifest", "split", "clips")
CLIP_KEYS: tuple[str, ...] = ("clip_id", "clip_uid", "video_uid", "frames")
SPLITS: tuple[str, ...] = ("train", "val", "test_unannotated", "trainval")


def coordinate_index(keyframe: int, hand: int, axis: int) -> int:
    """Index in the 21-vector of keyframe ``keyframe`` (0..4), hand (0 left, 1 right), axis (0 x)."""
    return 4 * keyframe + 2 * hand + axis


def annotation_filename(split: str) -> str:
    """``fho_hands_<split>.json``, the name Ego4D gives a split's annotation file."""
    if split not in SPLITS:
        raise ValueError(f"unknown FHP split {split!r}; expected one of {', '.join(SPLITS)}")
    return f"fho_hands_{split}.json"


def sample_id(clip_id: int, pre45_frame: int) -> str:
    """The sample id ``"<clip_id>_<pre_45.frame - 1>"``, also the clip's file stem."""
    return f"{clip_id}_{pre45_frame - 1}"


def pick_pre45(contact_frame: int, rng, taken) -> int | None:
    """The ``pre_45`` frame of a contact sample: ``contact_frame - lead - PRE_FRAME_OFFSET`` for
    the first lead (0..``MAX_CONTACT_LEAD`` in the random order of ``rng``, a numpy Generator)
    that leaves the 60 observed frames before it and is not in ``taken``; None if none does."""
    for lead in rng.permutation(MAX_CONTACT_LEAD + 1):
        pre45 = contact_frame - int(lead) - PRE_FRAME_OFFSET
        if pre45 >= CLIP_FRAMES and pre45 not in taken:
            return pre45
    return None
