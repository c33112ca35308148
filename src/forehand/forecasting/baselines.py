"""Reference baselines for FHP, scored by the same metric code as the models.

- :class:`MeanPositionBaseline` predicts the training set's mean of every target entry.
- :class:`NoMotionBaseline` predicts "no hand motion": each hand stays where it was last seen.

Both predict pixels in the FHP target layout (21 entries, entry 20 the contact delay).
"""

from __future__ import annotations

from collections.abc import Iterable
from typing import Protocol

import numpy as np

from .annotations import FHPAnnotations, FHPSample
from .fhp_format import (
    CONTACT_DELAY_INDEX,
    KEYFRAME_OFFSETS_FRAMES,
    KEYFRAMES,
    NUM_TARGETS,
    coordinate_index,
)
from .metric import FHPMetrics, evaluate_predictions

# Used for the contact delay when no training sample has a contact frame: the delay of the
# pre_frame keyframe, the earliest the contact frame can come.
DEFAULT_CONTACT_DELAY = float(KEYFRAME_OFFSETS_FRAMES[-1])


class Baseline(Protocol):
    """Fitted on training annotations, then predicts 21 pixel values per sample id."""

    def fit(self, train: FHPAnnotations) -> Baseline: ...

    def predict(self, samples: FHPAnnotations | Iterable[FHPSample]) -> dict[str, np.ndarray]: ...


class MeanPositionBaseline:
    """The per-entry mean of the 21 targets over the training set, counting only valid entries.

    An entry no training sample has falls back to the mean of all valid values of the same hand
    and axis at the other keyframes, then to 0 (the contact delay falls back to
    :data:`DEFAULT_CONTACT_DELAY`).
    """

    def __init__(self) -> None:
        self.mean_: np.ndarray | None = None  # (21,) float64 once fitted

    def fit(self, train: FHPAnnotations) -> MeanPositionBaseline:
        if not train.samples:
            raise ValueError(f"{train.path}: no training samples")
        targets = np.stack([s.target for s in train.samples]).astype(np.float64)  # (N, 21)
        masks = np.stack([s.mask for s in train.samples]).astype(np.float64)  # (N, 21)
        if not masks.any():
            raise ValueError(f"{train.path}: the training set has no ground truth")
        sums, counts = (targets * masks).sum(axis=0), masks.sum(axis=0)  # (21,) each
        mean = np.divide(sums, counts, out=np.zeros(NUM_TARGETS), where=counts > 0)
        for hand in (0, 1):
            for axis in (0, 1):
                entries = [coordinate_index(k, hand, axis) for k in range(len(KEYFRAMES))]
                pooled_count = counts[entries].sum()
                pooled = sums[entries].sum() / pooled_count if pooled_count else 0.0
                for entry in entries:
                    if counts[entry] == 0:
                        mean[entry] = pooled  # the other keyframes' values (this one has none)
        if counts[CONTACT_DELAY_INDEX] == 0:
            mean[CONTACT_DELAY_INDEX] = DEFAULT_CONTACT_DELAY
        self.mean_ = mean
        return self

    def predict(self, samples: FHPAnnotations | Iterable[FHPSample]) -> dict[str, np.ndarray]:
        mean = self._fitted()
        return {s.sample_id: mean.copy() for s in _samples(samples)}

    def _fitted(self) -> np.ndarray:
        if self.mean_ is None:
            raise RuntimeError(f"{type(self).__name__} is not fitted; call fit(train) first")
        return self.mean_


class NoMotionBaseline:
    """No hand motion: each hand stays where it was last seen, at all five keyframes.

    Ego4D gives no hand positions inside the observed clip, so the last position seen is the
    **p3 (pre_45) label of the sample being predicted**, one frame after the last observed
    frame. This baseline therefore reads the p3 ground truth: it is an oracle for p3 (its p3
    displacement is 0 wherever p3 exists), a strong baseline there and a fair one for the later
    keyframes. Where p3 is missing for a hand, that hand's entries come from the mean-position
    baseline, as does the contact delay. On the test file (no boxes) it equals the mean baseline.
    """

    def __init__(self) -> None:
        self.mean = MeanPositionBaseline()

    def fit(self, train: FHPAnnotations) -> NoMotionBaseline:
        self.mean.fit(train)
        return self

    def predict(self, samples: FHPAnnotations | Iterable[FHPSample]) -> dict[str, np.ndarray]:
        mean = self.mean._fitted()
        return {s.sample_id: self._predict_one(s, mean) for s in _samples(samples)}

    @staticmethod
    def _predict_one(sample: FHPSample, mean: np.ndarray) -> np.ndarray:
        prediction = mean.copy()
        for hand in (0, 1):
            p3 = coordinate_index(0, hand, 0)
            if not sample.mask[p3]:
                continue  # p3 unseen for this hand: keep the mean position at every keyframe
            for k in range(len(KEYFRAMES)):
                ix = coordinate_index(k, hand, 0)
                prediction[ix : ix + 2] = sample.target[p3 : p3 + 2]
        return prediction


BASELINES: dict[str, type] = {"mean_position": MeanPositionBaseline, "no_motion": NoMotionBaseline}


def evaluate_baselines(train: FHPAnnotations, evaluation: FHPAnnotations) -> dict[str, FHPMetrics]:
    """Fit every baseline in :data:`BASELINES` on ``train`` and score it on ``evaluation``."""
    results: dict[str, FHPMetrics] = {}
    for name, make in BASELINES.items():
        baseline: Baseline = make().fit(train)
        results[name] = evaluate_predictions(evaluation, baseline.predict(evaluation))
    return results


def _samples(samples: FHPAnnotations | Iterable[FHPSample]) -> Iterable[FHPSample]:
    return samples.samples if isinstance(samples, FHPAnnotations) else samples
