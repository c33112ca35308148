"""Track-forecaster samples: recorded shift files (``shift_SEED.npz``) as training tensors.

A shift file (written by :mod:`forehand.hrc.tracks.record`) holds, per snapshot S: ``history``
(S, N, F_h), ``context`` (S, F_c), ``workpieces`` (S, W, F_w), ``anchors`` (S, 2, 3) m,
``truth`` (S, 2, G, 3) m (NaN: the hand is not in view), ``contact`` (S,) s,
``contact_truth`` (S, 2, 3) and ``occupied`` (S, W, BINS). :func:`load_records` checks every
file's arrays against each other and against the model's sizes (a message naming the file and
the array) and stacks them, padding the workpieces to the most any file has (``mask`` says which
rows are real).
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from pathlib import Path

import numpy as np
import torch

from .track_model import GRID, OCCUPANCY_BINS, TrackModelConfig

KEYS = ("history", "context", "workpieces", "anchors", "truth", "contact", "contact_truth",
        "occupied")  # fmt: skip


class TrackDataError(ValueError):
    """A shift file that does not hold what the track forecaster trains on."""


def _check(path: Path, data: dict, config: TrackModelConfig | None) -> None:
    missing = [k for k in KEYS if k not in data]
    if missing:
        raise TrackDataError(
            f"{path}: missing arrays {missing} (record with forehand tracks record)"
        )
    s = len(data["history"])
    g = len(GRID)
    w = data["workpieces"].shape[1] if data["workpieces"].ndim == 3 else -1
    expected = {
        "history": (s, None, None), "context": (s, None), "workpieces": (s, w, None),
        "anchors": (s, 2, 3), "truth": (s, 2, g, 3), "contact": (s,),
        "contact_truth": (s, 2, 3), "occupied": (s, w, OCCUPANCY_BINS),
    }  # fmt: skip
    if config is not None:
        expected["history"] = (s, config.history_steps, config.history_features)
        expected["context"] = (s, config.context_features)
        expected["workpieces"] = (s, w, config.workpiece_features)
    for key, shape in expected.items():
        got = data[key].shape
        if len(got) != len(shape) or any(e is not None and e != v for e, v in zip(shape, got)):
            want = "x".join("*" if e is None else str(e) for e in shape)
            raise TrackDataError(f"{path}: array {key!r} has shape {got}, expected {want}")


def load_records(
    paths: Sequence[str | os.PathLike], config: TrackModelConfig | None = None
) -> dict[str, np.ndarray]:
    """Stacked samples of the shift files ``paths`` (module docstring); ``seed`` (S,) says
    which shift each sample came from."""
    parts: list[dict[str, np.ndarray]] = []
    for p in paths:
        path = Path(p)
        try:
            with np.load(path, allow_pickle=False) as f:
                data = {k: f[k] for k in f.files}
        except (OSError, ValueError) as error:
            raise TrackDataError(f"{path}: not a readable shift file ({error})") from None
        _check(path, data, config)
        data["seed"] = np.full(len(data["history"]), int(data.get("seed", -1)))
        parts.append(data)
    if not parts:
        raise TrackDataError("no shift files given")
    width = max(d["workpieces"].shape[1] for d in parts)
    out: dict[str, list] = {k: [] for k in (*KEYS, "mask", "seed", "routine", "video", "t0")}
    for d in parts:
        s, w = d["workpieces"].shape[:2]
        pad = width - w
        d = dict(d)
        d["mask"] = np.concatenate([np.ones((s, w), bool), np.zeros((s, pad), bool)], axis=1)
        d["workpieces"] = np.pad(d["workpieces"], ((0, 0), (0, pad), (0, 0)))
        d["occupied"] = np.pad(d["occupied"], ((0, 0), (0, pad), (0, 0)))
        for k in out:
            if k in d:
                out[k].append(d[k])
    stacked = {k: np.concatenate(v) for k, v in out.items() if v and len(v) == len(parts)}
    return stacked


def training_tensors(records: dict[str, np.ndarray]) -> dict[str, torch.Tensor]:
    """The tensors :func:`~forehand.forecasting.track_model.track_loss` and the network take."""
    truth = records["truth"]
    anchors = records["anchors"]
    present = np.isfinite(truth).all(axis=-1)
    target = np.where(present[..., None], truth[..., :2] - anchors[:, :, None, :2], 0.0)
    return {
        "history": torch.from_numpy(records["history"].astype(np.float32)),
        "context": torch.from_numpy(records["context"].astype(np.float32)),
        "workpieces": torch.from_numpy(records["workpieces"].astype(np.float32)),
        "mask": torch.from_numpy(records["mask"]),
        "target": torch.from_numpy(target.astype(np.float32)),
        "target_valid": torch.from_numpy(present),
        "present": torch.from_numpy(present.astype(np.float32)),
        "contact": torch.from_numpy(records["contact"].astype(np.float32)),
        "occupied": torch.from_numpy(records["occupied"].astype(np.float32)),
    }
