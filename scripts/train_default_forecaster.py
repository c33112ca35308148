"""Make the default forecaster the collaboration loop ships with, from scratch, in one command.

    python scripts/train_default_forecaster.py [--episodes 80] [--minutes 8.5] [--work DIR]
                                               [--workers 2] [--overwrite]

1. exports ``--episodes`` simulated episodes (``export_fhp``, 160 x 120, seed 0) with the
   pick-to-light cue on (``ExportConfig.cue``, the default: before every contact the workpiece
   the hand will touch lights up in that hand's colour about 2 s ahead; without it nothing in
   the frames precedes a reach and the future is unobservable), rendering in ``--workers``
   processes;
2. trains ``configs/fhp_sim.toml`` (UniFormer XXS) on the planning-loop samples (``DIR/loop``);
3. scores the held-out test episodes against the mean-position and no-motion baselines;
4. ships the weights (no optimizer state) to ``src/forehand/data/forecaster_sim_xxs.pt`` **only
   if** the model's test M.Disp ((L + R) / 2) is below both baselines' (otherwise the shipped
   file is left as it is), and writes the training log to
   ``benchmarks/results/default_forecaster_metrics.jsonl`` and the evaluation and decision to
   ``benchmarks/results/default_forecaster.md``.

The export is reused when ``DIR/<data>/export_config.json`` matches the settings asked for
(the data folder's name carries a version, so exports of an older recipe are never reused).
Refuses to run while a shipped checkpoint exists unless --overwrite. The whole run is meant to
take under 15 minutes on 2 CPU cores.
"""

from __future__ import annotations

import argparse
import json
import shutil
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "benchmarks"))

SHIPPED = ROOT / "src" / "forehand" / "data" / "forecaster_sim_xxs.pt"
DATA_VERSION = "cue1"  # bump when the export recipe changes, so an old export is not reused
EXPORT_TIMING = "export_timing.json"  # how long the export took, for a later run that reuses it
BASELINES = ("mean_position", "no_motion")
# The last run before the cue existed (same recipe otherwise), for the report.
WITHOUT_CUE = "16.83 px M.Disp vs 18.39 mean-position and 12.21 no-motion"
KEYFRAME_NAMES = ("pre_45", "pre_30", "pre_15", "pre_frame", "contact")


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=int, default=80)
    parser.add_argument("--minutes", type=float, default=10.0, help="training wall-time cap")
    parser.add_argument("--work", type=Path, default=Path("/tmp/forehand_default_forecaster"))
    parser.add_argument("--workers", type=int, default=2, help="rendering processes")
    parser.add_argument("--threads", type=int, default=1, help="torch CPU threads")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--overwrite", action="store_true")
    from _results import parse_args

    args = parse_args(parser)
    if SHIPPED.exists() and not args.overwrite:
        print(f"{SHIPPED} exists; pass --overwrite to replace it", file=sys.stderr)
        return 2

    import torch
    from _results import write_report

    # One thread: with another job on the 2 cores, two torch threads wait on each other at
    # every parallel region (measured: a training step 2.6 s with 2 threads, 0.24 s with 1).
    torch.set_num_threads(args.threads)

    from forehand.forecasting.baselines import NoMotionBaseline, evaluate_baselines
    from forehand.forecasting.evaluate import predict_split, split_annotations
    from forehand.forecasting.metric import FHPMetrics, evaluate_predictions
    from forehand.forecasting.predictions import read_predictions
    from forehand.forecasting.train import load_checkpoint, train, with_overrides
    from forehand.forecasting.train_config import TrainConfig
    from forehand.hrc.sim.export import CONFIG_FILE, ExportConfig, export_fhp

    started_all = time.monotonic()
    export_config = ExportConfig(width=160, height=120, episode_seconds=20.0)
    data = args.work / f"sim_{DATA_VERSION}_{args.episodes}_s{args.seed}"
    reused = _same_export(data, export_config.to_dict(), CONFIG_FILE)
    if not reused:
        tick = time.monotonic()
        report = export_fhp(data, args.episodes, seed=args.seed, config=export_config,
                            overwrite=True, workers=args.workers)  # fmt: skip
        timing = {"minutes": (time.monotonic() - tick) / 60, "workers": args.workers}
        (data / EXPORT_TIMING).write_text(json.dumps(timing))
        print(f"exported {report.frames_rendered} frames in {timing['minutes']:.1f} min "
              f"({args.workers} workers)")  # fmt: skip
    timing_path = data / EXPORT_TIMING
    export_timing = json.loads(timing_path.read_text()) if timing_path.is_file() else None
    loop = data / "loop"
    config = with_overrides(
        TrainConfig.from_toml(ROOT / "configs" / "fhp_sim.toml"),
        data={"root": str(loop)},
        run={"seed": args.seed, "max_minutes": args.minutes},
    )
    run = args.work / f"run_{time.strftime('%Y%m%d_%H%M%S')}"
    tick = time.monotonic()
    result = train(config, run)
    train_minutes = (time.monotonic() - tick) / 60
    predictions = run / "test_predictions.json"
    predict_split(run / "best.pt", loop, "test", predictions, views=2)

    test, train_split = split_annotations(loop, "test"), split_annotations(loop, "train")
    rows = evaluate_baselines(train_split, test)
    predicted = read_predictions(predictions)
    model = evaluate_predictions(test, predicted)
    still = NoMotionBaseline().fit(train_split).predict(test)
    regressions = {k: r.regression for k, r in predicted.items()}
    anchored = anchored_predictions(test, regressions)
    keyframes, per_keyframe = _keyframe_table(
        test, {"no_motion": still, "forehand XXS": regressions, ANCHORED: anchored}
    )

    def mdisp(m: FHPMetrics) -> float:
        return 0.5 * (m.l_mdisp + m.r_mdisp)

    # The rule: ship only a model that beats BOTH baselines on the held-out test M.Disp, as
    # the collaboration loop uses it: anchored on the hand seen at the end of the window (the
    # loop's perception; no-motion reads the same observation).
    anchored_model = evaluate_predictions(test, anchored)
    ship = all(mdisp(anchored_model) < mdisp(rows[name]) for name in BASELINES)
    rows["forehand XXS"] = model
    rows[ANCHORED] = anchored_model
    table = _table(rows, mdisp)

    state = load_checkpoint(run / "best.pt")
    weights = {k: state[k] for k in ("format", "config", "model", "epoch", "val")}
    candidate = run / SHIPPED.name
    torch.save(weights, candidate)
    size_mb = candidate.stat().st_size / 1e6
    if ship:
        SHIPPED.parent.mkdir(parents=True, exist_ok=True)
        shutil.copyfile(candidate, SHIPPED)
    shutil.copyfile(
        run / "metrics.jsonl", ROOT / "benchmarks" / "results" / "default_forecaster_metrics.jsonl"
    )
    total_minutes = (time.monotonic() - started_all) / 60
    train_samples = len(train_split.samples)
    body = "\n".join(
        [
            _cue_text(export_config),
            "",
            f"Data: {args.episodes} simulated episodes of 20 s (160x120, seed {args.seed}, "
            f"cue on), planning-loop samples: {train_samples} train / {len(test.samples)} test "
            f"(held-out episodes). Model: UniFormer XXS from scratch, input 8x112^2, "
            f"{result.epochs_run} epochs in {train_minutes:.1f} min on this machine, best val "
            f"epoch {result.best_epoch}; test with 2 temporal views. "
            + _times(export_timing, reused, train_minutes, total_minutes),
            "",
            *table,
            "",
            _decision(ship, anchored_model, rows, mdisp, size_mb),
            "",
            "Displacement per keyframe (pixels, both hands pooled; pre_45 is the frame right "
            "after the observed window):",
            "",
            *keyframes,
            "",
            _keyframe_text(per_keyframe["forehand XXS"], per_keyframe["no_motion"]),
            "",
            "Shipping rule (in the script): the checkpoint is written to "
            f"`src/forehand/data/{SHIPPED.name}` only if its test M.Disp ((L+R)/2), *anchored* "
            "as the collaboration loop uses it, is below both the mean-position and the "
            "no-motion baseline's; otherwise the shipped file is left as it was and the "
            "candidate stays in the run folder. Anchored: each hand's five predicted points "
            "are shifted so that its pre_45 point lies on the hand seen there (the loop's "
            "perception, `forehand.hrc.planning.occupancy.anchor_to_observed`); no-motion reads the same "
            "pre_45 ground truth (an oracle for that keyframe) and keeps the hand there, so the "
            "anchored model beats it only where its predicted *motion* is right. The plain "
            "model's row shows how well it also locates the hands.",
            "",
            f"Without the cue (the previous run of this recipe) the model got {WITHOUT_CUE}: "
            "in the simulation nothing visible precedes a reach, so the future was "
            "unobservable from the 2 s of frames before it.",
            "",
            "Recipe note: square training crops matching the test crop's geometry "
            "(train_scale [0.7, 0.75], train_ratio [1, 1]) were tried with the cue and scored "
            "14.91 px test M.Disp (13.51 with the crops kept here); see configs/fhp_sim.toml.",
            "",
            "Training log: `default_forecaster_metrics.jsonl`. Reproduce: "
            "`python scripts/train_default_forecaster.py --overwrite`.",
        ]
    )
    print(body)
    write_report("default_forecaster", "Default forecaster (simulated workcell)", body)
    return 0


def _same_export(data: Path, wanted: dict, config_file: str) -> bool:
    """Whether ``data`` holds a complete export made with exactly the ``wanted`` settings."""
    path = data / config_file
    if not (data / "annotations").is_dir() or not path.is_file():
        return False
    return json.loads(path.read_text()) == wanted


def _table(rows: dict, mdisp) -> list[str]:
    mean, still = mdisp(rows["mean_position"]), mdisp(rows["no_motion"])
    lines = [
        "| method | L M.Disp | L C.Disp | R M.Disp | R C.Disp | M.Disp (L+R)/2 | C.Disp (L+R)/2 "
        "| vs mean | vs no-motion |",
        "| --- | --- | --- | --- | --- | --- | --- | --- | --- |",
    ]
    for name, m in rows.items():
        lines.append(
            f"| {name} | {m.l_mdisp:.2f} | {m.l_cdisp:.2f} | {m.r_mdisp:.2f} | {m.r_cdisp:.2f} "
            f"| {mdisp(m):.2f} | {0.5 * (m.l_cdisp + m.r_cdisp):.2f} "
            f"| {1 - mdisp(m) / mean:+.1%} | {1 - mdisp(m) / still:+.1%} |"
        )
    lines.append("")
    lines.append("M.Disp / C.Disp in pixels of the 160x120 frames; vs: how much lower (+) or "
                 "higher (-) than the baseline's M.Disp.")  # fmt: skip
    return lines


ANCHORED = "forehand XXS, anchored"


def anchored_predictions(test, regressions: dict) -> dict:
    """Each hand's predicted points shifted by (pre_45 ground truth - predicted pre_45), where
    that hand is annotated at pre_45 (the hand seen at the end of the window); else as
    predicted. The contact delay is kept."""
    import numpy as np

    from forehand.forecasting.fhp_format import coordinate_index

    out = {}
    for sample in test.samples:
        prediction = np.array(regressions[sample.sample_id], dtype=np.float64, copy=True)
        for hand in (0, 1):
            p3 = coordinate_index(0, hand, 0)
            if not sample.mask[p3]:
                continue
            shift = sample.target[p3 : p3 + 2] - prediction[p3 : p3 + 2]
            for k in range(len(KEYFRAME_NAMES)):
                i = coordinate_index(k, hand, 0)
                prediction[i : i + 2] += shift
        out[sample.sample_id] = prediction
    return out


def _keyframe_table(test, predictions: dict[str, dict]) -> tuple[list[str], dict]:
    """Mean displacement per keyframe over the valid points of both hands, per method: the
    table's lines and {method: [mean per keyframe]}."""
    import numpy as np

    from forehand.forecasting.fhp_format import coordinate_index

    lines = [
        "| method | " + " | ".join(KEYFRAME_NAMES) + " |",
        "| --- |" + " --- |" * len(KEYFRAME_NAMES),
    ]
    table = {}
    for name, predicted in predictions.items():
        means = []
        for k in range(len(KEYFRAME_NAMES)):
            errors = [
                float(np.hypot(*(predicted[s.sample_id][i : i + 2] - s.target[i : i + 2])))
                for s in test.samples
                for i in (coordinate_index(k, 0, 0), coordinate_index(k, 1, 0))
                if s.mask[i]
            ]
            means.append(float(np.mean(errors)) if errors else float("nan"))
        table[name] = means
        lines.append(f"| {name} | " + " | ".join(f"{m:.2f}" for m in means) + " |")
    return lines, table


def _keyframe_text(model: list[float], still: list[float]) -> str:
    better = [name for name, m, s in zip(KEYFRAME_NAMES, model, still) if m < s]
    worse = [name for name in KEYFRAME_NAMES if name not in better]
    return (
        f"The model is closer than no-motion at {', '.join(better) or 'no keyframe'} and "
        f"farther at {', '.join(worse) or 'none'}. No-motion copies the pre_45 ground truth, "
        "so its pre_45 error is 0 by construction: its lead at the early keyframes measures "
        "how well the hands are localised at the end of the observed window, not how well "
        "their motion is forecast."
    )


def _cue_text(config) -> str:
    cue = config.cue
    low, high = cue.lead_seconds
    return (
        "Pick-to-light cue (on): for every contact of an episode, the workpiece the hand will "
        f"touch lights up {low:g}-{high:g} s before the contact (drawn per contact, seed "
        f"{cue.seed}) and goes dark at the contact; the piece and a lamp plate around it turn "
        "self-lit cyan for the left hand, magenta for the right "
        "(`forehand.hrc.sim.people.cue_schedule`, `SimScene.set_cue`). As in real assembly cells "
        "the light tells the person what to pick next; here it also makes the reach visible "
        "in the 2 s of frames before it. The planning loop renders the same cue."
    )


def _times(export: dict | None, reused: bool, train_minutes: float, total: float) -> str:
    if export is None:
        made = "export reused (its time was not recorded)"
    else:
        made = f"export {export['minutes']:.1f} min ({export['workers']} rendering processes"
        made += ", by an earlier invocation, reused)" if reused else ")"
    whole = f"this invocation {total:.1f} min" if reused else f"whole script {total:.1f} min"
    return f"Times: {made}, training {train_minutes:.1f} min, {whole}."


def _decision(ship: bool, model, rows: dict, mdisp, size_mb: float) -> str:
    mine = mdisp(model)
    versus = ", ".join(f"{name} {mdisp(rows[name]):.2f}" for name in BASELINES)
    if ship:
        return (
            f"**Shipped**: `src/forehand/data/{SHIPPED.name}` ({size_mb:.1f} MB, weights only): "
            f"test M.Disp {mine:.2f} px beats both baselines ({versus})."
        )
    beaten = [name for name in BASELINES if mine < mdisp(rows[name])]
    failed = [name for name in BASELINES if name not in beaten]
    return (
        f"**NOT shipped** (candidate {size_mb:.1f} MB kept in the run folder): test M.Disp "
        f"{mine:.2f} px ({versus}) does not beat {' and '.join(failed)}"
        + (f" (it beats {' and '.join(beaten)})." if beaten else ".")
    )


if __name__ == "__main__":
    sys.exit(main())
