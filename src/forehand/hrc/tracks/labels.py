"""Labels of the track forecaster's snapshots from a shift's truth, and a shift file's arrays.

:func:`label_snapshots` labels snapshots taken at shift frames with what happened: both hands at
the forecast grid times, whether each was in view, the next contact (a hand arriving at a place
after the pre-contact key frame) and, per workpiece and 0.25 s bin, whether it was occupied (a
hand where the supervisor would stop the arm serving it,
:class:`~forehand.hrc.safety.clearance.ArmClearance`, with the occupancy's clearance margin).
:func:`shift_arrays` is what one shift file holds (:func:`shift_files` finds them in a folder),
whoever made it: a simulated shift
(:mod:`forehand.hrc.tracks.record`) or a recording of a real cell
(:mod:`forehand.hrc.recording.tracks_from_recording`).
"""

from __future__ import annotations

import re
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from forehand.forecasting.track_model import GRID, MAX_CONTACT, OCCUPANCY_BIN, OCCUPANCY_BINS
from forehand.hrc.planning.occupancy_config import OccupancyConfig
from forehand.hrc.safety.clearance import ArmClearance
from forehand.hrc.tracks.features import TrackObservation

PRE_CONTACT_FRAMES = 46  # the FHP pre-contact key frame p, 46 frames after the observation


def grid_points(points: np.ndarray, times: np.ndarray, t0: float) -> np.ndarray:
    """(2, G, 3) a dense forecast (points (K, 2, 3) at times (K,)) at the grid times after
    ``t0`` (linear; held before the first and after the last sample; NaN where a hand is not
    expected)."""
    at = t0 + np.asarray(GRID)
    out = np.empty((2, len(at), 3))
    for h in range(2):
        for k in range(3):
            out[h, :, k] = np.interp(at, times, points[:, h, k])
    return out


def occupied_frames(workcell, positions: np.ndarray, margin: float | None = None) -> np.ndarray:
    """(W, T) bool: at frame t some hand (positions (T, 2, 3), NaN = not there) is where the
    supervisor would stop the arm serving workpiece w (margin below ``margin``, by default the
    occupancy's clearance margin)."""
    margin = OccupancyConfig().clearance_margin if margin is None else margin
    clearance = ArmClearance(workcell)
    t = len(positions)
    points = positions[..., :2].reshape(-1, 2)
    finite = np.isfinite(points).all(axis=1)
    near = np.zeros((len(workcell.workpieces), len(points)), dtype=bool)
    if finite.any():
        near[:, finite] = clearance.serving_all(points[finite]) <= margin
    return near.reshape(len(workcell.workpieces), t, 2).any(axis=-1)


@dataclass
class Labels:
    """What happened after each snapshot (arrays stacked over snapshots)."""

    truth: np.ndarray  # (S, 2, G, 3) m, NaN = not in view
    contact: np.ndarray  # (S,) s
    contact_truth: np.ndarray  # (S, 2, 3)
    occupied: np.ndarray  # (S, W, BINS) bool


def label_snapshots(workcell, history: np.ndarray, frames: Sequence[int], arrivals: np.ndarray,
                    fps: float = 30.0) -> Labels:  # fmt: skip
    """Labels of snapshots taken at shift ``frames`` from the shift's truth ``history`` (T, 2,
    3) and the frames hands arrived at places (``arrivals``, sorted)."""
    T = len(history)
    offsets = np.round(np.asarray(GRID) * fps).astype(int)
    near = occupied_frames(workcell, history)
    # frame f + j (j = 1, 2, ...) lies j / fps s after the snapshot: in bin floor(j / 7.5)
    ahead_frames = np.arange(1, int(round(OCCUPANCY_BIN * OCCUPANCY_BINS * fps)) + 1)
    bins = np.minimum((ahead_frames / (OCCUPANCY_BIN * fps) + 1e-9).astype(int),
                      OCCUPANCY_BINS - 1)  # fmt: skip
    truth, contact, contact_truth, occupied = [], [], [], []
    nan = np.full((2, 3), np.nan)
    for f in frames:
        at = f + offsets
        truth.append(np.stack([history[a] if a < T else nan for a in at], axis=1))
        k = np.searchsorted(arrivals, f + PRE_CONTACT_FRAMES)
        if k < len(arrivals) and (arrivals[k] - f) / fps <= MAX_CONTACT:
            contact.append((arrivals[k] - f) / fps)
            contact_truth.append(history[min(arrivals[k], T - 1)])
        else:
            contact.append(MAX_CONTACT)
            contact_truth.append(history[min(f + int(MAX_CONTACT * fps), T - 1)])
        ahead = near[:, f + 1 : f + 1 + len(bins)]
        occ = np.zeros((near.shape[0], OCCUPANCY_BINS), dtype=bool)
        if ahead.shape[1]:
            np.logical_or.at(occ, (slice(None), bins[: ahead.shape[1]]), ahead)
        occupied.append(occ)
    return Labels(np.array(truth), np.array(contact), np.array(contact_truth), np.array(occupied))


def shift_arrays(seed: int, planner: str, observations: Sequence[TrackObservation],
                 labels: Labels, shift_truth: np.ndarray, arrivals: np.ndarray,
                 frames: Sequence[int]) -> dict[str, np.ndarray]:  # fmt: skip
    """The arrays of one shift file (what ``load_records`` reads): the snapshots' inputs, their
    labels, and the shift's truth and arrivals, so labels can be made again by another rule."""
    return {
        "seed": np.array(seed), "planner": np.array(planner),
        "t0": np.array([o.t0 for o in observations]),
        "history": np.stack([o.history for o in observations]).astype(np.float32),
        "context": np.stack([o.context for o in observations]).astype(np.float32),
        "workpieces": np.stack([o.workpieces for o in observations]).astype(np.float32),
        "anchors": np.stack([o.anchors for o in observations]),
        "truth": labels.truth, "contact": labels.contact, "contact_truth": labels.contact_truth,
        "occupied": labels.occupied,
        "shift_truth": shift_truth.astype(np.float32), "arrivals": arrivals,
        "snapshot_frames": np.array(frames, dtype=int),
    }  # fmt: skip


def shift_files(folder: str | Path) -> dict[int, Path]:
    """seed -> file of the ``shift_SEED.npz`` files in ``folder`` (FileNotFoundError if none)."""
    folder = Path(folder)
    files = {}
    for path in sorted(folder.glob("shift_*.npz")):
        match = re.fullmatch(r"shift_(\d+)\.npz", path.name)
        if match:
            files[int(match.group(1))] = path
    if not files:
        raise FileNotFoundError(
            f"{folder}: no shift_SEED.npz files (record them with " "forehand tracks record)"
        )
    return files
