"""The track forecaster in a cell: a checkpoint, a camera and a workcell in, forecasts out.

:meth:`TrackForecaster.predict` takes a :class:`~forehand.hrc.tracks.features.TrackObservation`
and returns a :class:`TrackPrediction`: the futures (modes) of both hands on the table at the
forecast grid, their probabilities, the hands' existence, and a
:class:`~forehand.forecasting.forecast.HandForecast` at the five FHP key times (the most likely
mode; pixels through the cell's camera; a spread per key point; per-workpiece occupancy in 0.25
s bins out to 8 s).

A checkpoint made for another camera is refused (its features, in the person's frame, fit any
table; a checkpoint of the old table-normalised features is refused, naming its table), and so are observations whose
arrays do not have the sizes the network was trained on (a message saying which).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np
import torch

from forehand.forecasting.forecast import HandForecast, WorkpieceOccupancy
from forehand.forecasting.track_model import GRID, KEY_SECONDS, MAX_CONTACT, OCCUPANCY_BIN
from forehand.forecasting.track_train import check_cell, load_track_checkpoint
from forehand.hrc.cell.workcell import Workcell
from forehand.hrc.tracks.features import TrackObservation

DEFAULT_TRACK_CHECKPOINT = Path(__file__).resolve().parents[2] / "data" / "track_forecaster.pt"
GRID_SECONDS = np.asarray(GRID)


def camera_record(workcell: Workcell) -> dict:
    """The camera settings a checkpoint is checked against (a calibration's intrinsics and
    distortion only when set, so checkpoints written before cameras had them still match)."""
    record = asdict(workcell.camera)
    for key, unset in (("intrinsics", None), ("distortion", ())):
        if record.get(key) == unset:
            record.pop(key)
    return {k: list(v) if isinstance(v, tuple) else v for k, v in record.items()}


def table_size(workcell: Workcell) -> tuple[float, float]:
    return float(workcell.table.length), float(workcell.table.width)


@dataclass(frozen=True, eq=False)
class TrackPrediction:
    """One forecast: ``modes`` (M, 2, G, 2) table-plane points at ``t0 + GRID``; ``weights``
    (M,) their probabilities; ``heights`` (2,) m (the anchors'); ``exist`` (2, G);
    ``forecast``: the :class:`HandForecast` (the most likely mode at the key times)."""

    t0: float
    modes: np.ndarray
    weights: np.ndarray
    heights: np.ndarray
    exist: np.ndarray
    forecast: HandForecast

    def dense(self, mode: int | None = None, step: float = 0.1,
              threshold: float = 0.5) -> tuple[np.ndarray, np.ndarray]:  # fmt: skip
        """(K, 2, 3) points every ``step`` s from t0 to t0 + 8 s along ``mode`` (default: the
        most likely), linear between grid times, and their (K,) times; NaN rows where a hand
        is not expected in view (existence below ``threshold``)."""
        mode = int(np.argmax(self.weights)) if mode is None else mode
        offsets = np.arange(step, GRID_SECONDS[-1] + 1e-9, step)
        knots = np.concatenate([[0.0], GRID_SECONDS])
        points = np.empty((len(offsets), 2, 3))
        for h in range(2):
            track = np.concatenate([self.modes[mode, h, :1], self.modes[mode, h]])
            for k in range(2):
                points[:, h, k] = np.interp(offsets, knots, track[:, k])
            points[:, h, 2] = self.heights[h]
            seen = np.interp(offsets, GRID_SECONDS, self.exist[h]) >= threshold
            points[~seen, h] = np.nan
        return points, self.t0 + offsets


class TrackForecaster:
    """A trained track forecaster for ``workcell`` (module docstring)."""

    def __init__(self, checkpoint: str | Path, workcell: Workcell, threads: int | None = 1,
                 _loaded=None, camera_must_match: bool = True) -> None:  # fmt: skip
        self.path = Path(checkpoint)
        self.model, self.state = _loaded or load_track_checkpoint(self.path)
        differ = check_cell(self.state, table_size(workcell), camera_record(workcell),
                            self.path, camera_must_match)  # fmt: skip
        self.same_camera = not differ
        self.workcell = workcell
        self.camera = workcell.make_camera()
        self.config = self.model.config
        if threads is not None:
            torch.set_num_threads(threads)

    def for_workcell(self, workcell: Workcell) -> TrackForecaster:
        """The same network for another workcell (checked like a fresh load)."""
        return TrackForecaster(self.path, workcell, None, _loaded=(self.model, self.state))

    @property
    def history_seconds(self) -> float:
        return float(self.config.history_seconds)

    def _check(self, obs: TrackObservation) -> None:
        c = self.config
        n = len(self.workcell.workpieces)
        expected = {
            "history": (c.history_steps, c.history_features),
            "context": (c.context_features,),
            "workpieces": (n, c.workpiece_features),
            "anchors": (2, 3),
        }
        for name, shape in expected.items():
            got = np.shape(getattr(obs, name))
            if tuple(got) != shape:
                raise ValueError(
                    f"track observation {name} has shape {tuple(got)}, the forecaster "
                    f"{self.path.name} takes {shape}"
                )

    def predict_batch(self, observations: list[TrackObservation]) -> list[TrackPrediction]:
        for obs in observations:
            self._check(obs)
        with torch.no_grad():
            out = self.model(
                torch.from_numpy(np.stack([o.history for o in observations])),
                torch.from_numpy(np.stack([o.context for o in observations])),
                torch.from_numpy(np.stack([o.workpieces for o in observations])),
                torch.ones((len(observations), len(self.workcell.workpieces)), dtype=torch.bool),
            )
        offsets = out.offsets.numpy().astype(np.float64)
        scales = out.log_scale.exp().numpy().astype(np.float64)
        weights = torch.softmax(out.mode_logits, -1).numpy().astype(np.float64)
        exist = torch.sigmoid(out.exist_logits).numpy().astype(np.float64)
        contact = np.clip(out.log_contact.exp().numpy(), KEY_SECONDS[-1], MAX_CONTACT)
        occupancy = torch.sigmoid(out.occupancy_logits).numpy().astype(np.float64)
        return [self._prediction(o, offsets[i], scales[i], weights[i], exist[i],
                                 float(contact[i]), occupancy[i])
                for i, o in enumerate(observations)]  # fmt: skip

    def predict(self, obs: TrackObservation) -> TrackPrediction:
        return self.predict_batch([obs])[0]

    def _prediction(self, obs, offsets, scales, weights, exist, contact, occupancy):
        anchors = np.asarray(obs.anchors, dtype=np.float64)
        modes = offsets + anchors[None, :, None, :2]  # (M, 2, G, 2)
        best = int(np.argmax(weights))
        key_times = np.array([*KEY_SECONDS, contact])
        points = np.empty((2, 5, 2))
        spread = np.empty((2, 5))
        existence = np.empty((2, 5))
        for h in range(2):
            for k in range(2):
                points[h, :, k] = np.interp(key_times, GRID_SECONDS, modes[best, h, :, k])
            spread[h] = math.sqrt(2) * np.interp(key_times, GRID_SECONDS, scales[best, h])
            existence[h] = np.interp(key_times, GRID_SECONDS, exist[h])
        world = np.concatenate([points, np.repeat(anchors[:, None, 2:], 5, axis=1)], axis=-1)
        pixels = self.camera.project(world)
        forecast = HandForecast(
            t0=float(obs.t0), key_offsets=key_times, positions_px=pixels, existence=existence,
            contact_probability=float(contact < MAX_CONTACT - 1e-6),
            frame_size=self.camera.size, positions_m=points, uncertainty_m=spread,
            occupancy=WorkpieceOccupancy(occupancy, OCCUPANCY_BIN),
        )  # fmt: skip
        return TrackPrediction(float(obs.t0), modes, weights, anchors[:, 2].copy(), exist,
                               forecast)  # fmt: skip


@dataclass(frozen=True, eq=False)
class PlannerForecast:
    """What :class:`~forehand.hrc.planning.probabilistic.ProbabilisticPlanner` plans on: the
    occupancy and the futures (probability, points (K, 2, 3), times (K,)) of a prediction."""

    t0: float
    occupancy: WorkpieceOccupancy
    futures: list
    prediction: TrackPrediction

    @classmethod
    def of(cls, prediction: TrackPrediction) -> PlannerForecast:
        futures = [(float(w), *prediction.dense(m)) for m, w in enumerate(prediction.weights)]
        return cls(prediction.t0, prediction.forecast.occupancy, futures, prediction)


class LiveTrackForecast:
    """The track forecaster fed by a running shift: ``observer`` (a
    :class:`~forehand.hrc.scenario.track_observer.ShiftObserver` registered with the shift) keeps the
    history; calling it at ``now`` forecasts from what has been observed up to now."""

    def __init__(self, forecaster: TrackForecaster, observer) -> None:
        self.forecaster, self.observer = forecaster, observer
        self.seconds: list[float] = []  # wall time of each forecast

    def __call__(self, now: float) -> PlannerForecast:
        import time

        tic = time.perf_counter()
        prediction = self.forecaster.predict(self.observer.observation(now))
        self.seconds.append(time.perf_counter() - tic)
        return PlannerForecast.of(prediction)
