"""Read and write Ego4D FHP annotation files (``fho_hands_<split>.json``) exactly.

A file is ``{"version", "date", "description", "manifest", "split", "clips": [...]}`` in that
key order (the public loaders skip the first five items, so order matters to them). Each clip
has ``clip_id``, ``clip_uid``, ``video_uid`` and ``frames``; each frame record is one sample with
keyframe objects ``pre_45``, ``pre_30``, ``pre_15``, ``pre_frame``, ``contact_frame``, each
``{"frame", "clip_frame", "boxes": [{"left_hand": [x, y]}, {"right_hand": [x, y]}, ...]}``.

A hand is missing in three ways, all handled: absent from ``boxes``; the keyframe object has no
``boxes``; the keyframe key itself is absent. If ``boxes`` names a hand twice the last one wins.
Every malformed field raises :class:`FHPFormatError` naming the file and the JSON path.
"""

from __future__ import annotations

import json
import os
import warnings
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from forehand.atomic import write_atomic

from .fhp_format import (
    CLIP_KEYS,
    CONTACT_DELAY_INDEX,
    CONTACT_KEYFRAME,
    HANDS,
    KEYFRAMES,
    NUM_TARGETS,
    TOP_LEVEL_KEYS,
    coordinate_index,
    sample_id,
)


class FHPFormatError(ValueError):
    """An FHP annotation file that does not follow the format; the message names file and field."""


class FHPFormatWarning(UserWarning):
    """Something the public Ego4D loaders would trip on but forehand can read."""


@dataclass(frozen=True, eq=False)
class FHPSample:
    """One FHP sample: where its clip comes from and its 21 targets with their masks.

    ``target`` and ``mask`` are float32 arrays of shape (21,); a missing hand has target 0 and
    mask 0 (x and y share a mask); entry 20 is the contact delay in 30 fps frames.
    """

    sample_id: str
    clip_id: int
    clip_uid: str
    video_uid: str
    pre45_frame: int  # index of pre_45 in the canonical *video*
    pre45_clip_frame: int  # index of pre_45 in the canonical *clip* (clips/<clip_uid>.mp4)
    target: np.ndarray
    mask: np.ndarray

    @property
    def clip_name(self) -> str:
        """File name of the cut 60-frame clip under ``cropped_videos_ant/``."""
        return f"{self.sample_id}.mp4"

    @property
    def contact_delay(self) -> float | None:
        """Frames from pre_45 to the contact frame, or None when the contact frame is missing."""
        return float(self.target[CONTACT_DELAY_INDEX]) if self.mask[CONTACT_DELAY_INDEX] else None


@dataclass(frozen=True)
class FHPAnnotations:
    """A whole annotation file: its header and its samples in file order."""

    path: Path
    header: dict[str, Any]
    samples: tuple[FHPSample, ...]

    @property
    def split(self) -> str:
        return str(self.header.get("split", ""))

    @property
    def annotated(self) -> bool:
        """False for the test file, which has no boxes and no contact frames."""
        return any(sample.mask.any() for sample in self.samples)

    def by_id(self) -> dict[str, FHPSample]:
        return {sample.sample_id: sample for sample in self.samples}


def read_annotations(path: str | os.PathLike[str]) -> FHPAnnotations:
    """Read an FHP annotation file; raise :class:`FHPFormatError` naming the bad field."""
    path = Path(path)
    try:
        with path.open(encoding="utf-8") as handle:
            document = json.load(handle)
    except FileNotFoundError:
        raise FileNotFoundError(f"{path}: annotation file not found") from None
    except json.JSONDecodeError as error:
        raise FHPFormatError(f"{path}: line {error.lineno}: not valid JSON ({error.msg})") from None
    except UnicodeDecodeError as error:
        raise FHPFormatError(f"{path}: not UTF-8 text (byte {error.start})") from None
    return parse_annotations(document, path)


def parse_annotations(document: Any, path: str | os.PathLike[str] = "<memory>") -> FHPAnnotations:
    """Parse an already-loaded annotation document (see :func:`read_annotations`)."""
    path = Path(path)
    if not isinstance(document, dict):
        raise FHPFormatError(f"{path}: top level must be a JSON object, got {_kind(document)}")
    if "clips" not in document:
        raise FHPFormatError(f"{path}: missing top-level key 'clips'")
    _check_top_level_order(document, path)
    clips = document["clips"]
    if not isinstance(clips, list):
        raise FHPFormatError(f"{path}: clips must be a list, got {_kind(clips)}")
    samples: list[FHPSample] = []
    seen: dict[str, str] = {}
    for i, clip in enumerate(clips):
        for j, sample in enumerate(_parse_clip(clip, f"clips[{i}]", path)):
            where = f"clips[{i}].frames[{j}]"
            if sample.sample_id in seen:
                raise FHPFormatError(
                    f"{path}: {where}: sample id {sample.sample_id} already used at "
                    f"{seen[sample.sample_id]}"
                )
            seen[sample.sample_id] = where
            samples.append(sample)
    header = {key: value for key, value in document.items() if key != "clips"}
    return FHPAnnotations(path=path, header=header, samples=tuple(samples))


def _check_top_level_order(document: dict[str, Any], path: Path) -> None:
    keys = tuple(document)
    unknown = [key for key in keys if key not in TOP_LEVEL_KEYS]
    if unknown:
        warnings.warn(
            f"{path}: unknown top-level keys {unknown}; they are ignored",
            FHPFormatWarning,
            stacklevel=3,
        )
    known = tuple(key for key in keys if key in TOP_LEVEL_KEYS)
    if known != TOP_LEVEL_KEYS:
        warnings.warn(
            f"{path}: top-level keys are {list(known)}, expected {list(TOP_LEVEL_KEYS)} in that "
            "order; forehand reads it, but the public Ego4D loaders skip the first five items "
            "and would misread it",
            FHPFormatWarning,
            stacklevel=3,
        )


def _parse_clip(clip: Any, where: str, path: Path) -> Iterable[FHPSample]:
    if not isinstance(clip, dict):
        raise FHPFormatError(f"{path}: {where}: a clip must be an object, got {_kind(clip)}")
    for key in CLIP_KEYS:
        if key not in clip:
            raise FHPFormatError(f"{path}: {where}: missing key '{key}'")
    clip_id = _integer(clip["clip_id"], f"{where}.clip_id", path)
    for key in ("clip_uid", "video_uid"):
        if not isinstance(clip[key], str):
            raise FHPFormatError(
                f"{path}: {where}.{key}: expected a string, got {_kind(clip[key])}"
            )
    frames = clip["frames"]
    if not isinstance(frames, list):
        raise FHPFormatError(f"{path}: {where}.frames: expected a list, got {_kind(frames)}")
    for j, record in enumerate(frames):
        yield _parse_sample(record, clip, clip_id, f"{where}.frames[{j}]", path)


def _parse_sample(record: Any, clip: dict, clip_id: int, where: str, path: Path) -> FHPSample:
    if not isinstance(record, dict):
        raise FHPFormatError(f"{path}: {where}: a frame record must be an object")
    if "pre_45" not in record:
        raise FHPFormatError(f"{path}: {where}: missing keyframe 'pre_45' (it is always present)")
    target = np.zeros(NUM_TARGETS, dtype=np.float32)
    mask = np.zeros(NUM_TARGETS, dtype=np.float32)
    frames: dict[str, int] = {}
    for k, name in enumerate(KEYFRAMES):
        if name not in record:
            continue  # the third way a hand is missing: the keyframe itself is absent
        keyframe = _keyframe_object(record[name], f"{where}.{name}", path)
        frames[name] = _integer(keyframe["frame"], f"{where}.{name}.frame", path)
        hands = _hands(keyframe.get("boxes"), f"{where}.{name}.boxes", path)
        for h, hand in enumerate(HANDS):
            if hand in hands:
                ix = coordinate_index(k, h, 0)
                target[ix : ix + 2] = hands[hand]
                mask[ix : ix + 2] = 1.0
        if k == CONTACT_KEYFRAME and keyframe.get("boxes"):
            target[CONTACT_DELAY_INDEX] = frames[name] - frames["pre_45"]
            mask[CONTACT_DELAY_INDEX] = 1.0
    pre45 = _keyframe_object(record["pre_45"], f"{where}.pre_45", path)
    return FHPSample(
        sample_id=sample_id(clip_id, frames["pre_45"]),
        clip_id=clip_id,
        clip_uid=clip["clip_uid"],
        video_uid=clip["video_uid"],
        pre45_frame=frames["pre_45"],
        pre45_clip_frame=_integer(pre45["clip_frame"], f"{where}.pre_45.clip_frame", path),
        target=target,
        mask=mask,
    )


def _keyframe_object(value: Any, where: str, path: Path) -> dict[str, Any]:
    if not isinstance(value, dict):
        raise FHPFormatError(f"{path}: {where}: a keyframe must be an object, got {_kind(value)}")
    for key in ("frame", "clip_frame"):
        if key not in value:
            raise FHPFormatError(f"{path}: {where}: missing key '{key}'")
    return value


def _hands(boxes: Any, where: str, path: Path) -> dict[str, tuple[float, float]]:
    """Hand centres named in ``boxes``; a hand named twice keeps its last position."""
    if boxes is None:
        return {}
    if not isinstance(boxes, list):
        raise FHPFormatError(f"{path}: {where}: expected a list, got {_kind(boxes)}")
    hands: dict[str, tuple[float, float]] = {}
    for b, box in enumerate(boxes):
        if not isinstance(box, dict):
            raise FHPFormatError(f"{path}: {where}[{b}]: expected an object, got {_kind(box)}")
        for hand, point in box.items():
            if hand not in HANDS:
                raise FHPFormatError(
                    f"{path}: {where}[{b}]: unknown key {hand!r}; expected left_hand or right_hand"
                )
            hands[hand] = _point(point, f"{where}[{b}].{hand}", path)
    return hands


def _point(value: Any, where: str, path: Path) -> tuple[float, float]:
    if (
        not isinstance(value, list)
        or len(value) != 2
        or not all(isinstance(v, int | float) and not isinstance(v, bool) for v in value)
    ):
        raise FHPFormatError(f"{path}: {where}: expected [x, y] (two numbers), got {value!r}")
    x, y = float(value[0]), float(value[1])
    if not (np.isfinite(x) and np.isfinite(y)):
        raise FHPFormatError(f"{path}: {where}: coordinates must be finite, got {value!r}")
    return x, y


def _integer(value: Any, where: str, path: Path) -> int:
    if isinstance(value, bool) or not isinstance(value, int):
        raise FHPFormatError(f"{path}: {where}: expected an integer, got {value!r}")
    return value


def _kind(value: Any) -> str:
    return type(value).__name__


# ---------------------------------------------------------------------------------------------
# Writing


def keyframe_record(
    frame: int,
    clip_frame: int,
    left: Sequence[float] | None = None,
    right: Sequence[float] | None = None,
    boxes_when_empty: bool = False,
) -> dict[str, Any]:
    """A keyframe object as Ego4D writes it: one box object per visible hand.

    With no visible hand the ``boxes`` key is left out (one of Ego4D's ways), or written as an
    empty list when ``boxes_when_empty``.
    """
    record: dict[str, Any] = {"frame": int(frame), "clip_frame": int(clip_frame)}
    boxes = []
    if left is not None:
        boxes.append({"left_hand": [float(left[0]), float(left[1])]})
    if right is not None:
        boxes.append({"right_hand": [float(right[0]), float(right[1])]})
    if boxes or boxes_when_empty:
        record["boxes"] = boxes
    return record


ACTION_SCALARS: tuple[str, ...] = (
    "action_start_sec",
    "action_end_sec",
    "action_start_frame",
    "action_end_frame",
    "action_clip_start_sec",
    "action_clip_end_sec",
    "action_clip_start_frame",
    "action_clip_end_frame",
)


def sample_record(
    keyframes: Sequence[int | None],
    hands: Callable[[int], tuple[Sequence[float] | None, Sequence[float] | None]],
    frame_offset: int,
    action_end: int,
    annotated: bool = True,
    empty_boxes: Sequence[bool] = (False,) * len(KEYFRAMES),
    fps: float = 30.0,
) -> dict[str, Any]:
    """One frame record (sample) as Ego4D writes it, from clip-level keyframe indices.

    ``keyframes`` are the clip frames of pre_45 .. contact_frame (None: the key is left out);
    ``hands(frame)`` gives the (left, right) pixel centres there, None for a missing hand. The
    action spans pre_45 .. ``action_end`` (clip frames); video frames add ``frame_offset``.
    Unannotated (the test file): keyframes carry only ``frame`` and ``clip_frame``, and there is
    no ``contact_frame``.
    """
    start = int(keyframes[0])
    video, clip = (start + frame_offset, action_end + frame_offset), (start, action_end)
    seconds = [round(frame / fps, 6) for frame in (*video, *clip)]
    values = (*seconds[:2], *video, *seconds[2:], *clip)
    record: dict[str, Any] = dict(zip(ACTION_SCALARS, values))
    for k, (name, frame) in enumerate(zip(KEYFRAMES, keyframes)):
        if frame is None or (k == CONTACT_KEYFRAME and not annotated):
            continue
        if not annotated:
            record[name] = {"frame": int(frame) + frame_offset, "clip_frame": int(frame)}
            continue
        left, right = hands(int(frame))
        record[name] = keyframe_record(frame + frame_offset, frame, left, right, empty_boxes[k])
    return record


def annotation_document(
    split: str,
    clips: list[dict[str, Any]],
    description: str = "forehand FHP-format annotations",
    version: str = "v1",
    date: str = "",
    manifest: str = "",
) -> dict[str, Any]:
    """A full annotation document with the top-level keys in Ego4D's order."""
    return {
        "version": version,
        "date": date,
        "description": description,
        "manifest": manifest,
        "split": split,
        "clips": clips,
    }


def write_annotations(
    path: str | os.PathLike[str], document: dict[str, Any], overwrite: bool = False
) -> Path:
    """Write ``document`` atomically; refuse to replace an existing file unless ``overwrite``."""
    path = Path(path)
    if path.exists() and not overwrite:
        raise FileExistsError(f"{path} already exists; pass overwrite=True to replace it")
    parse_annotations(document, path)  # never write a file we could not read back
    write_json_atomic(path, document)
    return path


def write_json_atomic(path: Path, document: Any) -> None:
    """Write JSON atomically (:func:`forehand.atomic.write_atomic`), creating the folder."""
    text = json.dumps(document, allow_nan=False)  # a value JSON cannot hold fails before any file
    path.parent.mkdir(parents=True, exist_ok=True)
    write_atomic(path, text)
