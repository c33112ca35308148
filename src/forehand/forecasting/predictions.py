"""forehand's predictions file, challenge submissions, and the existence gate.

forehand writes its predictions as one JSON object::

    {"format": "forehand.fhp_predictions/1", "num_views": V,
     "predictions": {"<sample id>": {"regression": [21 floats], "existence": [21 floats]}}}

``regression`` is the FHP target layout in source-frame pixels with entry 20 the contact delay
in 30 fps frames (already averaged over the V test views); ``existence`` holds one probability
per entry that the point exists.

:func:`read_predictions` also reads a challenge submission ``{"<sample id>": [20 floats]}``.
The Ego4D server divides every value by 30 (its number of test views), so a submission holds
30 x the mean prediction; ``submission_scale`` (default 30) undoes that. A plain
``{"<sample id>": [20 or 21 floats]}`` already in pixels reads with ``submission_scale=1``.
The kind of file is told from its content: an object with a ``"format"`` key is forehand's.
"""

from __future__ import annotations

import json
import math
import os
import warnings
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from .annotations import write_json_atomic
from .fhp_format import CONTACT_DELAY_INDEX, NUM_COORDINATES, NUM_TARGETS
from .metric import PredictionWarning

PREDICTIONS_FORMAT = "forehand.fhp_predictions/1"
SUBMISSION_SCALE = 30.0  # the Ego4D server divides submitted values by 30


class PredictionFormatError(ValueError):
    """A predictions or submission file that cannot be read; the message names file and field."""


@dataclass(frozen=True, eq=False)
class PredictionRecord:
    """One sample's prediction: ``regression`` (20 or 21 floats, pixels; entry 20 the contact
    delay in frames) and ``existence`` (21 probabilities, None when the file had none)."""

    regression: np.ndarray
    existence: np.ndarray | None = None

    @property
    def contact_delay(self) -> float | None:
        """Predicted frames from pre_45 to the contact frame, None when not predicted."""
        if self.regression.shape[0] <= CONTACT_DELAY_INDEX:
            return None
        return float(self.regression[CONTACT_DELAY_INDEX])


# ---------------------------------------------------------------------------------------------
# Writing and reading forehand's format


def write_predictions(
    path: str | os.PathLike[str],
    preds: Mapping[str, Any],
    num_views: int,
    overwrite: bool = False,
) -> Path:
    """Write forehand's predictions file atomically; refuse to replace a file unless ``overwrite``.

    Each value is a record with ``regression`` and ``existence`` attributes (a
    :class:`PredictionRecord` or a forecaster's own record) or a ``(regression, existence)``
    pair; both must hold 21 finite numbers and existence must lie in [0, 1].
    """
    path = Path(path)
    if isinstance(num_views, bool) or not isinstance(num_views, int) or num_views < 1:
        raise ValueError(f"num_views must be a positive integer, got {num_views!r}")
    if path.exists() and not overwrite:
        raise FileExistsError(f"{path} already exists; pass overwrite=True to replace it")
    body: dict[str, dict[str, list[float]]] = {}
    for sample_id, value in preds.items():
        regression, existence = _pair(value, sample_id)
        if existence is None:
            raise ValueError(f"sample {sample_id}: an existence vector is required")
        where = f"sample {sample_id}"
        _check_vector(regression, f"{where}: regression", (NUM_TARGETS,), ValueError)
        _check_vector(existence, f"{where}: existence", (NUM_TARGETS,), ValueError)
        _check_probabilities(existence, f"{where}: existence", ValueError)
        body[str(sample_id)] = {"regression": regression.tolist(), "existence": existence.tolist()}
    document = {"format": PREDICTIONS_FORMAT, "num_views": num_views, "predictions": body}
    write_json_atomic(path, document)
    return path


def read_predictions(
    path: str | os.PathLike[str], submission_scale: float = SUBMISSION_SCALE
) -> dict[str, PredictionRecord]:
    """Read forehand's predictions file, a challenge submission or a plain list file.

    ``submission_scale`` divides the values of a ``{sid: [numbers]}`` file (30 for a
    challenge submission, 1 for one already in pixels); it does not apply to forehand's format.
    Raises :class:`PredictionFormatError` naming the file and the sample id or field.
    """
    path = Path(path)
    if not (math.isfinite(submission_scale) and submission_scale > 0):
        raise ValueError(f"submission_scale must be positive, got {submission_scale!r}")
    try:
        with path.open(encoding="utf-8") as stream:
            # NaN / Infinity literals parse to floats here and are refused below by sample id.
            document = json.load(stream)
    except FileNotFoundError:
        raise FileNotFoundError(f"{path}: predictions file not found") from None
    except json.JSONDecodeError as error:
        raise PredictionFormatError(
            f"{path}: line {error.lineno}: not valid JSON ({error.msg})"
        ) from None
    if not isinstance(document, dict):
        raise PredictionFormatError(
            f"{path}: top level must be a JSON object, got {type(document).__name__}"
        )
    if "format" in document:
        return _read_forehand(document, path)
    return _read_lists(document, path, submission_scale)


def _read_forehand(document: dict[str, Any], path: Path) -> dict[str, PredictionRecord]:
    tag = document["format"]
    if tag != PREDICTIONS_FORMAT:
        raise PredictionFormatError(
            f"{path}: format: unknown format tag {tag!r}; expected {PREDICTIONS_FORMAT!r}"
        )
    views = document.get("num_views")
    if isinstance(views, bool) or not isinstance(views, int) or views < 1:
        raise PredictionFormatError(
            f"{path}: num_views: expected a positive integer, got {views!r}"
        )
    body = document.get("predictions")
    if not isinstance(body, dict):
        raise PredictionFormatError(f"{path}: predictions: expected an object")
    records: dict[str, PredictionRecord] = {}
    for sample_id, entry in body.items():
        where = f"{path}: predictions[{sample_id!r}]"
        if not isinstance(entry, dict):
            raise PredictionFormatError(f"{where}: expected an object")
        vectors = {}
        for field in ("regression", "existence"):
            if field not in entry:
                raise PredictionFormatError(f"{where}: missing field '{field}'")
            vectors[field] = _numbers(entry[field], f"{where}.{field}", (NUM_TARGETS,))
        _check_probabilities(vectors["existence"], f"{where}.existence", PredictionFormatError)
        records[sample_id] = PredictionRecord(vectors["regression"], vectors["existence"])
    return records


def _read_lists(document: dict[str, Any], path: Path, scale: float) -> dict[str, PredictionRecord]:
    records: dict[str, PredictionRecord] = {}
    for sample_id, values in document.items():
        where = f"{path}: sample {sample_id!r}"
        regression = _numbers(values, where, (NUM_COORDINATES, NUM_TARGETS))
        records[sample_id] = PredictionRecord(regression / scale)
    return records


def _numbers(values: Any, where: str, lengths: tuple[int, ...]) -> np.ndarray:
    """A list of finite JSON numbers of one of ``lengths``, as float64."""
    expected = " or ".join(str(n) for n in lengths)
    if not isinstance(values, list):
        raise PredictionFormatError(
            f"{where}: expected a list of {expected} numbers, got {type(values).__name__}"
        )
    for i, v in enumerate(values):
        if isinstance(v, bool) or not isinstance(v, int | float):
            raise PredictionFormatError(f"{where}[{i}]: expected a number, got {v!r}")
    array = np.asarray(values, dtype=np.float64)
    _check_vector(array, where, lengths, PredictionFormatError)
    return array


def _check_vector(
    array: np.ndarray, where: str, lengths: tuple[int, ...], error: type[Exception]
) -> None:
    if array.ndim != 1 or array.shape[0] not in lengths:
        expected = " or ".join(str(n) for n in lengths)
        raise error(f"{where}: expected {expected} numbers, got shape {array.shape}")
    bad = np.flatnonzero(~np.isfinite(array))
    if bad.size:
        raise error(f"{where}[{int(bad[0])}]: value is {array[bad[0]]}, not a finite number")


def _check_probabilities(array: np.ndarray, where: str, error: type[Exception]) -> None:
    bad = np.flatnonzero((array < 0.0) | (array > 1.0))
    if bad.size:
        raise error(f"{where}[{int(bad[0])}]: probability {array[bad[0]]} is outside [0, 1]")


def _pair(value: Any, sample_id: str) -> tuple[np.ndarray, np.ndarray | None]:
    """``(regression, existence or None)`` from a record, a pair, or a bare regression vector."""
    if hasattr(value, "regression"):
        regression, existence = value.regression, getattr(value, "existence", None)
    elif isinstance(value, tuple) and len(value) == 2:
        regression, existence = value
    else:
        regression, existence = value, None
    try:
        regression = np.asarray(regression, dtype=np.float64)
        existence = None if existence is None else np.asarray(existence, dtype=np.float64)
    except (TypeError, ValueError):
        raise ValueError(f"sample {sample_id}: prediction is not made of numbers") from None
    return regression, existence


# ---------------------------------------------------------------------------------------------
# Existence gate and challenge submissions


def gate_by_existence(
    regression: np.ndarray, existence: np.ndarray, threshold: float
) -> np.ndarray:
    """Set to (0, 0), "predicted missing", every point whose existence probability is too low.

    ``regression`` and ``existence`` have the same shape, (N, 21), (N, 20) or one row. A point's
    probability is the mean of its x and y entries' probabilities (they are trained against the
    same mask, so they are close); the point is gated off when that mean is below ``threshold``.
    Entry 20 (the contact delay) is never gated. Returns a float64 copy.

    ``threshold`` is a probability in [0, 1]. The paper's public code compared the *raw logits*
    with 0.4 or 0.7 (a quirk); a logit threshold t is the probability threshold sigmoid(t).
    """
    if not 0.0 <= threshold <= 1.0:
        raise ValueError(f"threshold must be a probability in [0, 1], got {threshold!r}")
    gated = np.array(regression, dtype=np.float64)
    probability = np.asarray(existence, dtype=np.float64)
    if gated.shape != probability.shape or gated.shape[-1] not in (NUM_COORDINATES, NUM_TARGETS):
        raise ValueError(
            f"regression {gated.shape} and existence {probability.shape} must have the same "
            "shape, (..., 20) or (..., 21)"
        )
    pairs = probability[..., :NUM_COORDINATES].reshape(*probability.shape[:-1], 10, 2)
    off = pairs.mean(axis=-1) < threshold  # (..., 10): one flag per (keyframe, hand) point
    coordinates = gated[..., :NUM_COORDINATES]  # a view into gated
    coordinates[np.repeat(off, 2, axis=-1)] = 0.0
    return gated


def make_submission(
    predictions: Mapping[str, Any],
    sample_ids: Sequence[str],
    path: str | os.PathLike[str],
    scale: float = SUBMISSION_SCALE,
    threshold: float | None = None,
    overwrite: bool = False,
) -> Path:
    """Write a challenge submission ``{sid: [20 floats]}``: pixels x ``scale``, in sample order.

    ``predictions`` maps sample ids to records, ``(regression, existence)`` pairs or bare
    regression vectors (pixels). With a ``threshold``, points are first gated by
    :func:`gate_by_existence` (which needs existence). Raises ValueError when a sample id has no
    prediction or a value is not finite; predictions for other ids are left out with a
    :class:`PredictionWarning`.
    """
    path = Path(path)
    if not (math.isfinite(scale) and scale > 0):
        raise ValueError(f"scale must be positive, got {scale!r}")
    if path.exists() and not overwrite:
        raise FileExistsError(f"{path} already exists; pass overwrite=True to replace it")
    _check_ids(predictions, sample_ids)
    submission: dict[str, list[float]] = {}
    for sample_id in sample_ids:
        regression, existence = _pair(predictions[sample_id], sample_id)
        where = f"sample {sample_id}: regression"
        _check_vector(regression, where, (NUM_COORDINATES, NUM_TARGETS), ValueError)
        if threshold is not None:
            if existence is None:
                raise ValueError(f"sample {sample_id}: gating needs an existence vector")
            regression = gate_by_existence(regression, existence, threshold)
        submission[sample_id] = (regression[:NUM_COORDINATES] * scale).tolist()
    write_json_atomic(path, submission)
    return path


def _check_ids(predictions: Mapping[str, Any], sample_ids: Sequence[str]) -> None:
    if len(set(sample_ids)) != len(sample_ids):
        raise ValueError("sample_ids holds the same id twice")
    missing = [sample_id for sample_id in sample_ids if sample_id not in predictions]
    if missing:
        raise ValueError(
            f"{len(missing)} of {len(sample_ids)} samples have no prediction, e.g. "
            + ", ".join(missing[:5])
        )
    wanted = set(sample_ids)
    extra = [sample_id for sample_id in predictions if sample_id not in wanted]
    if extra:
        warnings.warn(
            f"{len(extra)} predictions are not among the submitted sample ids and are left "
            f"out, e.g. {', '.join(extra[:5])}",
            PredictionWarning,
            stacklevel=3,
        )
