"""Recorded hand episodes on disk (the paper's pre-recorded movements) and their ground truth.

An episode file is a NumPy ``.npz`` archive (no pickles) holding:

- ``format``: the string ``"forehand-hand-episode"``; ``version``: int, currently 1;
- ``fps``: float; ``positions`` (T, 2, 3) float64 palm centres in world metres, hand 0 the
  person's left, 1 their right (see :mod:`forehand.hrc.sim.people`); ``present`` (T, 2) bool;
  ``yaw`` (T, 2) float64 rad; ``occupancy`` (T, n) bool;
  ``contacts`` (N, 3) int64 rows ``frame, hand, workpiece``;
  optional ``hand_occupancy`` (T, 2, n) bool.

npz keeps the float64 arrays bit-exact and loads without running code. Files are written
atomically (:mod:`forehand.atomic`), so an interrupted save never leaves a half file.
"""

from __future__ import annotations

import os
import zipfile
from pathlib import Path

import numpy as np

from forehand.atomic import atomic_path
from forehand.hrc.cell.camera import Camera
from forehand.hrc.sim.people import Contact, HandEpisode

FORMAT = "forehand-hand-episode"
VERSION = 1


class EpisodeFileError(ValueError):
    """An episode file that cannot be used; the message names the file and the field."""


def save_episode(
    path: str | os.PathLike[str], episode: HandEpisode, overwrite: bool = False
) -> Path:
    """Write ``episode`` to ``path`` (``.npz``) atomically; refuse to replace a file."""
    path = Path(path)
    if path.suffix != ".npz":
        raise ValueError(f"{path}: episode files end in .npz")
    if path.exists() and not overwrite:
        raise FileExistsError(f"{path} already exists; pass overwrite=True to replace it")
    arrays = {
        "format": np.array(FORMAT),
        "version": np.array(VERSION),
        "fps": np.array(float(episode.fps)),
        "positions": np.asarray(episode.positions, dtype=np.float64),
        "present": np.asarray(episode.present, dtype=bool),
        "yaw": np.asarray(episode.yaw, dtype=np.float64),
        "occupancy": np.asarray(episode.occupancy, dtype=bool),
        "contacts": np.array(
            [(c.frame, c.hand, c.workpiece) for c in episode.contacts], dtype=np.int64
        ).reshape(-1, 3),
    }
    if episode.hand_occupancy is not None:
        arrays["hand_occupancy"] = np.asarray(episode.hand_occupancy, dtype=bool)
    _check(arrays, path)
    path.parent.mkdir(parents=True, exist_ok=True)
    with atomic_path(path, overwrite=overwrite) as temporary, temporary.open("wb") as stream:
        np.savez_compressed(stream, **arrays)
    return path


def load_episode(path: str | os.PathLike[str]) -> HandEpisode:
    """Read an episode file; raise :class:`EpisodeFileError` naming the file and bad field."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"{path}: episode file not found")
    try:
        with np.load(path, allow_pickle=False) as archive:
            arrays = {key: archive[key] for key in archive.files}
    except (OSError, ValueError, zipfile.BadZipFile, EOFError) as error:
        raise EpisodeFileError(f"{path}: not a readable .npz episode file ({error})") from None
    _check(arrays, path)
    contacts = tuple(Contact(int(f), int(h), int(w)) for f, h, w in arrays["contacts"])
    return HandEpisode(
        positions=arrays["positions"].astype(np.float64),
        present=arrays["present"].astype(bool),
        yaw=arrays["yaw"].astype(np.float64),
        contacts=contacts,
        occupancy=arrays["occupancy"].astype(bool),
        fps=float(arrays["fps"]),
        hand_occupancy=arrays.get("hand_occupancy"),
    )


_REQUIRED = ("format", "version", "fps", "positions", "present", "yaw", "occupancy", "contacts")


def _check(arrays: dict[str, np.ndarray], path: Path) -> None:
    """Validate keys, version, dtypes, shapes and values; the error names the field."""
    for key in _REQUIRED:
        if key not in arrays:
            raise EpisodeFileError(f"{path}: missing field '{key}'")
    if arrays["format"].shape != () or str(arrays["format"]) != FORMAT:
        raise EpisodeFileError(f"{path}: format: expected {FORMAT!r}, got {arrays['format']!r}")
    version = arrays["version"]
    if version.shape != () or version.dtype.kind not in "iu" or int(version) != VERSION:
        raise EpisodeFileError(f"{path}: version: expected {VERSION}, got {version!r}")
    fps = arrays["fps"]
    if fps.shape != () or fps.dtype.kind not in "fiu" or not float(fps) > 0:
        raise EpisodeFileError(f"{path}: fps: expected a positive number, got {fps!r}")
    positions = arrays["positions"]
    frames = _shape(positions, "positions", (None, 2, 3), "f", path)[0]
    if not np.isfinite(positions).all():
        raise EpisodeFileError(f"{path}: positions: values must be finite (NaN or inf found)")
    _shape(arrays["present"], "present", (frames, 2), "b", path)
    yaw = arrays["yaw"]
    _shape(yaw, "yaw", (frames, 2), "f", path)
    if not np.isfinite(yaw).all():
        raise EpisodeFileError(f"{path}: yaw: values must be finite (NaN or inf found)")
    pieces = _shape(arrays["occupancy"], "occupancy", (frames, None), "b", path)[1]
    if "hand_occupancy" in arrays:
        _shape(arrays["hand_occupancy"], "hand_occupancy", (frames, 2, pieces), "b", path)
    contacts = arrays["contacts"]
    _shape(contacts, "contacts", (None, 3), "iu", path)
    for i, (frame, hand, piece) in enumerate(contacts):
        if not (0 <= frame < frames and hand in (0, 1) and 0 <= piece < pieces):
            raise EpisodeFileError(
                f"{path}: contacts[{i}]: ({frame}, {hand}, {piece}) is not a frame in 0..{frames - 1}"
                f", hand 0/1 and workpiece in 0..{pieces - 1}"
            )


def _shape(
    array: np.ndarray, name: str, shape: tuple[int | None, ...], kinds: str, path: Path
) -> tuple[int, ...]:
    ok = array.ndim == len(shape) and all(s is None or s == a for s, a in zip(shape, array.shape))
    if not ok:
        expected = "(" + ", ".join("any" if s is None else str(s) for s in shape) + ")"
        raise EpisodeFileError(f"{path}: {name}: expected shape {expected}, got {array.shape}")
    if array.dtype.kind not in kinds:
        raise EpisodeFileError(f"{path}: {name}: wrong data type {array.dtype}")
    return array.shape


# ---------------------------------------------------------------------------------------------
# Ground truth in the image


def pixels(episode: HandEpisode, camera: Camera) -> np.ndarray:
    """(T, 2, 2) image positions of both palm centres (NaN behind the camera)."""
    return camera.project(episode.positions)


def visible(episode: HandEpisode, camera: Camera) -> np.ndarray:
    """(T, 2) bool: the hand is present and its palm centre projects inside the image."""
    return episode.present & camera.in_image(pixels(episode, camera))
