"""The official Ego4D FHP evaluation: mean and contact displacement per hand, in pixels.

The rules, exactly as the official evaluation applies them:

- a ground-truth point ``(x, y)`` is missing iff ``x == 0 and y == 0``; the prediction for a
  missing point is ignored, whatever it is;
- per hand, M.Disp is the Euclidean distance between prediction and ground truth averaged over
  all ``(sample, keyframe)`` pairs with a valid ground-truth point, pooled over the whole set
  (no per-sample averaging first, no resolution normalisation);
- C.Disp is the same average over the contact keyframe (k = 4) only;
- the challenge server reports ``L_MDisp, R_MDisp, L_CDisp, R_CDisp`` and ``Total``, their sum.

A prediction of ``(0, 0)`` where the ground truth exists is *not* missing: it counts its full
distance. Entry 20 (the contact delay) is not part of the metric and is ignored.

A hand with no valid ground-truth point for a metric gets NaN for that metric (and a count of
0); ``total`` is then NaN too. Everything is computed in float64.
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from .annotations import FHPAnnotations
from .fhp_format import CONTACT_KEYFRAME, NUM_COORDINATES, NUM_TARGETS

_WIDTHS = (NUM_COORDINATES, NUM_TARGETS)
_SHOW_IDS = 5  # how many sample ids an error or warning message lists


class PredictionWarning(UserWarning):
    """Predictions that do not match the annotations exactly but can still be evaluated."""


@dataclass(frozen=True)
class FHPMetrics:
    """The four FHP displacements (pixels), their sum and how many points each one averages.

    A metric whose hand has no valid ground-truth point is NaN, with a count of 0.
    """

    l_mdisp: float
    r_mdisp: float
    l_cdisp: float
    r_cdisp: float
    l_mdisp_count: int
    r_mdisp_count: int
    l_cdisp_count: int
    r_cdisp_count: int
    num_samples: int

    @property
    def total(self) -> float:
        """``L_MDisp + R_MDisp + L_CDisp + R_CDisp`` (NaN when any of them is NaN)."""
        return self.l_mdisp + self.r_mdisp + self.l_cdisp + self.r_cdisp

    def as_challenge_dict(self) -> dict[str, float]:
        """The five numbers under the names and in the order the challenge server uses."""
        return {
            "L_MDisp": self.l_mdisp,
            "R_MDisp": self.r_mdisp,
            "L_CDisp": self.l_cdisp,
            "R_CDisp": self.r_cdisp,
            "Total": self.total,
        }

    def format_table(self) -> str:
        """A small text table: one row per hand, M.Disp and C.Disp with their point counts."""
        lines = [f"{'hand':<6}{'M.Disp':>10}{'C.Disp':>10}{'M.points':>10}{'C.points':>10}"]
        rows = (
            ("left", self.l_mdisp, self.l_cdisp, self.l_mdisp_count, self.l_cdisp_count),
            ("right", self.r_mdisp, self.r_cdisp, self.r_mdisp_count, self.r_cdisp_count),
        )
        for hand, mdisp, cdisp, mcount, ccount in rows:
            lines.append(f"{hand:<6}{_number(mdisp)}{_number(cdisp)}{mcount:>10}{ccount:>10}")
        lines.append(f"{'Total':<6}{_number(self.total)}   ({self.num_samples} samples)")
        return "\n".join(lines)


def _number(value: float) -> str:
    return f"{'n/a':>10}" if math.isnan(value) else f"{value:>10.3f}"


def fhp_metrics(predictions: np.ndarray, ground_truth: np.ndarray) -> FHPMetrics:
    """Evaluate ``predictions`` against ``ground_truth``, both (N, 20) or (N, 21) in pixels.

    Row i of each array is one sample, laid out as the FHP target (keyframe-major,
    ``x_left, y_left, x_right, y_right`` per keyframe). The two widths may differ; only the first
    20 entries are used. Raises ValueError on a wrong shape or a non-finite value.
    """
    predicted = _matrix(predictions, "predictions")
    truth = _matrix(ground_truth, "ground_truth")
    if predicted.shape[0] != truth.shape[0]:
        raise ValueError(
            f"predictions has {predicted.shape[0]} rows but ground_truth has {truth.shape[0]}"
        )
    n = truth.shape[0]
    predicted = predicted[:, :NUM_COORDINATES].reshape(n, 5, 2, 2)  # sample, keyframe, hand, xy
    truth = truth[:, :NUM_COORDINATES].reshape(n, 5, 2, 2)
    valid = ~((truth[..., 0] == 0.0) & (truth[..., 1] == 0.0))  # (N, 5, 2)
    distance = np.hypot(*np.moveaxis(predicted - truth, -1, 0))  # (N, 5, 2)
    (l_m, l_mc), (r_m, r_mc) = (_pooled(distance[:, :, h], valid[:, :, h]) for h in (0, 1))
    contact = (distance[:, CONTACT_KEYFRAME], valid[:, CONTACT_KEYFRAME])  # (N, 2) each
    (l_c, l_cc), (r_c, r_cc) = (_pooled(contact[0][:, h], contact[1][:, h]) for h in (0, 1))
    return FHPMetrics(
        l_mdisp=l_m,
        r_mdisp=r_m,
        l_cdisp=l_c,
        r_cdisp=r_c,
        l_mdisp_count=l_mc,
        r_mdisp_count=r_mc,
        l_cdisp_count=l_cc,
        r_cdisp_count=r_cc,
        num_samples=n,
    )


def _pooled(distance: np.ndarray, valid: np.ndarray) -> tuple[float, int]:
    """Mean of ``distance`` over the ``valid`` entries, pooled; NaN when there are none."""
    count = int(valid.sum())
    return (float(distance[valid].mean()) if count else math.nan), count


def _matrix(values: Any, name: str) -> np.ndarray:
    array = np.asarray(values, dtype=np.float64)
    if array.ndim != 2 or array.shape[1] not in _WIDTHS:
        raise ValueError(f"{name} must have shape (N, 20) or (N, 21), got {array.shape}")
    bad = np.flatnonzero(~np.isfinite(array).all(axis=1))
    if bad.size:
        raise ValueError(f"{name} row {int(bad[0])} holds a NaN or infinite value")
    return array


def evaluate_predictions(annotations: FHPAnnotations, predictions: Mapping[str, Any]) -> FHPMetrics:
    """Evaluate per-sample predictions (pixels) against an annotation file, matched by sample id.

    Each value is a (20,) or (21,) array, a ``(regression, existence)`` pair, or any record with
    a ``regression`` attribute (such as ``predictions.PredictionRecord``). Ground truth comes from
    each sample's target with the official rule (a point at (0, 0) is missing).

    Raises ValueError when a sample has no prediction (naming how many and the first few ids),
    or a prediction has a wrong length or a non-finite value (naming the sample id). Predictions
    for ids not in the annotations are ignored with a :class:`PredictionWarning`.
    """
    samples = annotations.samples
    missing = [s.sample_id for s in samples if s.sample_id not in predictions]
    if missing:
        raise ValueError(
            f"{annotations.path}: {len(missing)} of {len(samples)} samples have no prediction, "
            f"e.g. {_some(missing)}"
        )
    known = {s.sample_id for s in samples}
    extra = [sample_id for sample_id in predictions if sample_id not in known]
    if extra:
        warnings.warn(
            f"{len(extra)} predictions are for sample ids not in {annotations.path} and are "
            f"ignored, e.g. {_some(extra)}",
            PredictionWarning,
            stacklevel=2,
        )
    rows = [_prediction_row(predictions[s.sample_id], s.sample_id) for s in samples]
    predicted = np.stack(rows) if rows else np.zeros((0, NUM_COORDINATES))
    truth = np.stack([s.target * s.mask for s in samples]) if samples else predicted
    return fhp_metrics(predicted, truth)


def _prediction_row(value: Any, sample_id: str) -> np.ndarray:
    if isinstance(value, tuple) and len(value) == 2:
        value = value[0]  # a (regression, existence) pair
    value = getattr(value, "regression", value)
    try:
        row = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError):
        raise ValueError(f"sample {sample_id}: prediction is not a list of numbers") from None
    if row.ndim != 1 or row.shape[0] not in _WIDTHS:
        raise ValueError(
            f"sample {sample_id}: prediction must hold 20 or 21 numbers, got shape {row.shape}"
        )
    if not np.isfinite(row).all():
        raise ValueError(f"sample {sample_id}: prediction holds a NaN or infinite value")
    return row[:NUM_COORDINATES]


def _some(ids: list[str]) -> str:
    shown = ", ".join(ids[:_SHOW_IDS])
    return shown + (", ..." if len(ids) > _SHOW_IDS else "")
