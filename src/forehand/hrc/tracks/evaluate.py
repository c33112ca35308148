"""``forehand tracks evaluate``: the track forecaster against its baselines on recorded shifts.

On every snapshot of the given shift files (record held-out shifts with ``--routine`` for the
routine baseline):

- **FHP displacement in pixels** through the cell's camera, the official rules (per hand, pooled
  over every (sample, key frame) with the hand in view; C.Disp at the contact key frame), per
  key frame too; the truth projected at its true height, forecasts at the hand's last seen
  height. Baselines: *no motion* (the hand stays where it was last seen), *constant velocity*
  (the tracked velocity over 0.3 s for up to 1 s, then stays) and the *routine* model (the
  next-step model of the routine, :mod:`forehand.hrc.scenario.shift_forecasts`). The baselines'
  contact point is taken at the true contact time (which favours them); the forecaster's at
  the contact time it predicts.
- **Occupancy**: Brier score of the per-workpiece 0.25 s bins to 8 s, against the base rate
  and the no-motion and routine tracks made into occupancy by the same rule as the labels; the
  reliability table (and plot).
- **Busy-interval overlap** at the planner's horizon: intersection over union of the busy bins
  (probability >= the risk threshold) with the true ones, pooled over a shift's samples and
  workpieces, then averaged over shifts.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from forehand.forecasting.track_model import GRID, KEY_SECONDS, MAX_CONTACT, OCCUPANCY_BIN
from forehand.hrc.cell.layouts import LayoutFamily, make_layout
from forehand.hrc.tracks.features import TrackObservation
from forehand.hrc.tracks.labels import occupied_frames, shift_files

CV_SECONDS = 1.0
METHODS = ("track", "no-motion", "constant-velocity", "routine")


def _key_truth(records: dict) -> np.ndarray:
    """(S, 2, 5, 3) the true points at the five key times."""
    truth = records["truth"][:, :, :4]
    return np.concatenate([truth, records["contact_truth"][:, :, None]], axis=2)


def constant_velocity(history: np.ndarray, anchors: np.ndarray, times: np.ndarray) -> np.ndarray:
    """(S, 2, K, 2) the constant-velocity baseline at ``times`` (S, K) s after each snapshot:
    the velocity features of the newest history row (zero for a hand unseen now) for up to
    ``CV_SECONDS``, from the anchors (S, 2, 3)."""
    last = history[:, -1].astype(np.float64)
    ahead = np.minimum(np.asarray(times, dtype=np.float64), CV_SECONDS)  # (S, K)
    out = np.empty((len(last), 2, ahead.shape[1], 2))
    for h in range(2):
        v = last[:, 7 * h + 4 : 7 * h + 6]
        out[:, h] = anchors[:, h, None, :2] + ahead[:, :, None] * v[:, None, :]
    return out


def _project(camera, xy: np.ndarray, z: np.ndarray) -> np.ndarray:
    return camera.project(np.concatenate([xy, z], axis=-1))


def displacement_table(camera, truth_key: np.ndarray, methods: dict) -> dict:
    """Per method: L/R M.Disp and C.Disp (px) and M.Disp per key (both hands pooled)."""
    truth_px = camera.project(truth_key)
    valid = np.isfinite(truth_px).all(axis=-1)
    out = {}
    for name, (xy, z) in methods.items():
        px = _project(camera, xy, np.broadcast_to(z, (*xy.shape[:-1], 1)))
        d = np.linalg.norm(px - truth_px, axis=-1)  # (S, 2, 5)
        ok = valid & np.isfinite(d)
        row = {}
        for h, side in enumerate("LR"):
            row[f"{side}_MDisp"] = float(d[:, h][ok[:, h]].mean())
            row[f"{side}_CDisp"] = float(d[:, h, 4][ok[:, h, 4]].mean())
        row["MDisp"] = float(d[ok].mean())
        row["per_key"] = [float(d[:, :, k][ok[:, :, k]].mean()) for k in range(5)]
        out[name] = row
    return out


def occupancy_of_tracks(workcell, xy: np.ndarray, fps: float = 30.0) -> np.ndarray:
    """(S, W, BINS) 0/1 occupancy of forecast tracks ``xy`` (S, 2, G, 2) by the labels' rule
    (linear between grid times, held before the first)."""
    from forehand.forecasting.track_model import OCCUPANCY_BINS

    frames = (np.arange(1, int(OCCUPANCY_BINS * OCCUPANCY_BIN * fps) + 1)) / fps
    knots = np.asarray(GRID)
    s = xy.shape[0]
    dense = np.empty((s, len(frames), 2, 3))
    for h in range(2):
        for k in range(2):
            dense[:, :, h, k] = np.stack([np.interp(frames, knots, xy[i, h, :, k])
                                          for i in range(s)])  # fmt: skip
    dense[..., 2] = 0.03
    near = occupied_frames(workcell, dense.reshape(-1, 2, 3)).reshape(-1, s, len(frames))
    bins = (np.arange(len(frames)) * 1.0 / fps // OCCUPANCY_BIN).astype(int)
    out = np.zeros((s, near.shape[0], OCCUPANCY_BINS))
    for b in range(OCCUPANCY_BINS):
        out[:, :, b] = near[:, :, bins == b].any(axis=-1).T
    return out


def brier(p: np.ndarray, y: np.ndarray, mask: np.ndarray) -> float:
    m = np.broadcast_to(mask[..., None], p.shape)
    return float(((p - y) ** 2)[m].mean())


def overlap(p: np.ndarray, y: np.ndarray, mask: np.ndarray, threshold: float) -> float:
    """Pooled intersection over union of busy bins (p >= threshold) with the true ones."""
    m = np.broadcast_to(mask[..., None], p.shape)
    busy, true = (p >= threshold) & m, (y > 0.5) & m
    union = (busy | true).sum()
    return float((busy & true).sum() / union) if union else math.nan


def reliability(p: np.ndarray, y: np.ndarray, bins: int = 10) -> list[dict]:
    """Per bin of predicted probability (flat ``p``, outcomes ``y``): its mean prediction, the
    observed frequency and the count."""
    edges = np.linspace(0, 1, bins + 1)
    which = np.clip(np.digitize(p, edges) - 1, 0, bins - 1)
    rows = []
    for b in range(bins):
        sel = which == b
        if sel.any():
            rows.append({"low": float(edges[b]), "high": float(edges[b + 1]),
                         "predicted": float(p[sel].mean()), "observed": float(y[sel].mean()),
                         "count": int(sel.sum())})  # fmt: skip
    return rows


def observations_of(records: dict, workpieces: int) -> list[TrackObservation]:
    """The forecaster's observations of stacked shift records (one layout's, ``workpieces``
    real rows; the padding dropped)."""
    return [
        TrackObservation(
            float(records["t0"][i]),
            records["history"][i],
            records["context"][i],
            records["workpieces"][i, :workpieces],
            records["anchors"][i],
        )  # fmt: skip
        for i in range(len(records["history"]))
    ]


def evaluate_records(forecaster, records: dict, workcell, threshold: float = 0.5) -> dict:
    """Every metric of the module docstring on ``records`` (one layout's stacked samples;
    see :func:`evaluate_folder` for many)."""
    n = len(records["history"])
    w = len(workcell.workpieces)
    mask = records["mask"][:, :w]
    observations = observations_of(records, w)
    predictions = []
    for i in range(0, n, 512):
        predictions += forecaster.predict_batch(observations[i : i + 512])
    truth_key = _key_truth(records)
    anchors = records["anchors"]
    z = anchors[:, :, None, 2:]
    track_xy = np.stack([p.forecast.positions_m for p in predictions])
    key_offsets = np.asarray(KEY_SECONDS)
    true_contact = np.minimum(records["contact"], MAX_CONTACT)
    key_no_motion = np.repeat(anchors[:, :, None, :2], 5, axis=2)
    times = np.concatenate([np.repeat(key_offsets[None], n, 0), true_contact[:, None]], axis=1)
    cv = constant_velocity(records["history"], anchors, times)
    methods = {"track": (track_xy, z), "no-motion": (key_no_motion, z),
               "constant-velocity": (cv, z)}  # fmt: skip
    grid = np.asarray(GRID)
    if "routine" in records:
        routine = records["routine"]
        key_routine = np.empty((n, 2, 5, 2))
        for i in range(n):
            for h in range(2):
                for k in range(2):
                    key_routine[i, h, :, k] = np.interp(times[i], grid, routine[i, h, :, k])
        key_routine = np.where(np.isfinite(key_routine), key_routine, key_no_motion)
        methods["routine"] = (key_routine, z)
    if "video" in records:  # the video forecaster (UniFormer) on the same samples, anchored
        video = records["video"]
        methods["video"] = (np.where(np.isfinite(video), video, key_no_motion), z)
    table = displacement_table(forecaster.camera, truth_key, methods)
    y = records["occupied"][:, :w].astype(np.float64)
    p_track = np.stack([p.forecast.occupancy.probabilities for p in predictions])
    rate = float(y[np.broadcast_to(mask[..., None], y.shape)].mean())
    occupancy = {"track": p_track, "base rate": np.full_like(y, rate)}
    nm_grid = np.repeat(anchors[:, :, None, :2], len(grid), axis=2)
    occupancy["no-motion"] = occupancy_of_tracks(workcell, nm_grid)
    if "routine" in records:
        r = np.where(np.isfinite(records["routine"][..., :2]), records["routine"][..., :2],
                     nm_grid)  # fmt: skip
        occupancy["routine"] = occupancy_of_tracks(workcell, r)
    return {
        "samples": n,
        "displacement_px": table,
        "brier": {k: brier(v, y, mask) for k, v in occupancy.items()},
        "overlap": {
            k: overlap(v, y, mask, threshold) for k, v in occupancy.items() if k != "base rate"
        },
        # the real workpieces' bins, flat, for the pooled reliability table
        "_occupancy": (
            p_track[np.broadcast_to(mask[..., None], y.shape)],
            y[np.broadcast_to(mask[..., None], y.shape)],
        ),  # fmt: skip
    }


def evaluate_folder(checkpoint, folder, family: LayoutFamily | None = None,
                    threshold: float = 0.5, progress: bool = True) -> dict:  # fmt: skip
    """:func:`evaluate_records` over every shift file of ``folder`` (each on its own layout),
    pooled: displacements and Brier scores averaged over shifts weighted by their samples, the
    busy-bin overlap the mean of the shifts', the reliability table over every bin."""
    from tqdm import tqdm

    from forehand.forecasting.track_data import load_records
    from forehand.hrc.tracks.forecaster import TrackForecaster

    family = family or LayoutFamily()
    files = shift_files(folder)
    loaded = None  # the network, loaded once and checked against each shift's workcell
    results = []
    for seed, path in tqdm(sorted(files.items()), desc="evaluating", disable=not progress):
        workcell = make_layout(seed, family)
        loaded = (TrackForecaster(checkpoint, workcell) if loaded is None
                  else loaded.for_workcell(workcell))  # fmt: skip
        records = load_records([path], loaded.config)
        results.append(evaluate_records(loaded, records, workcell, threshold))
    pooled: dict = {"shifts": len(files), "samples": sum(r["samples"] for r in results)}
    pooled["displacement_px"] = _pool_displacement(results)
    p = np.concatenate([r["_occupancy"][0] for r in results])
    y = np.concatenate([r["_occupancy"][1] for r in results])
    pooled["brier"] = {k: float(np.average([r["brier"][k] for r in results],
                                           weights=[r["samples"] for r in results]))
                       for k in results[0]["brier"]}  # fmt: skip
    pooled["overlap"] = {k: float(np.nanmean([r["overlap"][k] for r in results]))
                         for k in results[0]["overlap"]}  # fmt: skip
    pooled["reliability"] = reliability(p, y)
    return pooled


def _pool_displacement(results: list[dict]) -> dict:
    methods = [k for k in results[0]["displacement_px"] if all(k in r["displacement_px"]
                                                               for r in results)]  # fmt: skip
    weights = [r["samples"] for r in results]
    out = {}
    for name in methods:
        rows = [r["displacement_px"][name] for r in results]
        out[name] = {k: float(np.average([row[k] for row in rows], weights=weights))
                     for k in rows[0] if k != "per_key"}  # fmt: skip
        out[name]["per_key"] = [float(np.average([row["per_key"][k] for row in rows],
                                                 weights=weights)) for k in range(5)]  # fmt: skip
    return out


def format_evaluation(result: dict) -> str:
    """Markdown tables of :func:`evaluate_folder`'s result."""
    table = result["displacement_px"]
    lines = [f"{result['shifts']} shifts, {result['samples']} samples", "",
             "| forecast | M.Disp (px) | L M.Disp | R M.Disp | L C.Disp | R C.Disp | p3 | p2 | p1 "
             "| p | c |", "|---|---|---|---|---|---|---|---|---|---|---|"]  # fmt: skip
    for name, row in table.items():
        keys = " | ".join(f"{v:.2f}" for v in row["per_key"])
        lines.append(f"| {name} | {row['MDisp']:.2f} | {row['L_MDisp']:.2f} | "
                     f"{row['R_MDisp']:.2f} | {row['L_CDisp']:.2f} | {row['R_CDisp']:.2f} | "
                     f"{keys} |")  # fmt: skip
    if "track" in table:
        ours = table["track"]["MDisp"]
        for name in ("no-motion", "constant-velocity", "routine", "video"):
            if name in table:
                change = 100 * (ours / table[name]["MDisp"] - 1)
                lines.append(f"\ntrack forecaster M.Disp vs {name}: {change:+.1f} %")
    lines += ["", "| occupancy | Brier | busy-bin IoU |", "|---|---|---|"]
    for name, value in result["brier"].items():
        iou = result["overlap"].get(name)
        lines.append(f"| {name} | {value:.4f} | {'' if iou is None else f'{iou:.3f}'} |")
    lines += ["", "| predicted | observed | count |", "|---|---|---|"]
    for row in result["reliability"]:
        lines.append(f"| {row['predicted']:.3f} | {row['observed']:.3f} | {row['count']} |")
    return "\n".join(lines)


def reliability_plot(result: dict, path: str | Path) -> Path:
    """The reliability diagram of the occupancy (predicted vs observed frequency)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    rows = result["reliability"]
    fig, ax = plt.subplots(figsize=(4.2, 4))
    ax.plot([0, 1], [0, 1], color="0.6", lw=1, ls="--", label="calibrated")
    ax.plot([r["predicted"] for r in rows], [r["observed"] for r in rows], "o-",
            label="track forecaster")  # fmt: skip
    ax.set_xlabel("predicted occupancy probability")
    ax.set_ylabel("observed frequency")
    ax.set_title("workpiece occupancy, 0.25 s bins to 8 s")
    ax.legend(loc="upper left")
    fig.tight_layout()
    path = Path(path)
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path
