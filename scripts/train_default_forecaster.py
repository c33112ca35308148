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


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=int, default=80)
    parser.add_argument("--minutes", type=float, default=10.0, help="training wall-time cap")
    parser.add_argument("--work", type=Path, default=Path("/tmp/forehand_default_forecaster"))
    parser.add_argument("--workers", type=int, default=2, help="rendering processes")
    parser.add_argument("--threads", type=int, default=1, help="torch CPU threads")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--overwrite", action="store_true")
    args = parser.parse_args()
    if SHIPPED.exists() and not args.overwrite:
        print(f"{SHIPPED} exists; pass --overwrite to replace it", file=sys.stderr)
        return 2

    import torch
    from _results import write_report

    # One thread: with another job on the 2 cores, two torch threads wait on each other at
    # every parallel region (measured: a training step 2.6 s with 2 threads, 0.24 s with 1).
    torch.set_num_threads(args.threads)

    from forehand.forecasting.baselines import evaluate_baselines
    from forehand.forecasting.evaluate import predict_split, split_annotations
    from forehand.forecasting.metric import FHPMetrics, evaluate_predictions
    from forehand.forecasting.predictions import read_predictions
    from forehand.forecasting.train import load_checkpoint, train, with_overrides
    from forehand.forecasting.train_config import TrainConfig
    from forehand.hrc.export import CONFIG_FILE, ExportConfig, export_fhp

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

    test = split_annotations(loop, "test")
    rows = evaluate_baselines(split_annotations(loop, "train"), test)
    model = evaluate_predictions(test, read_predictions(predictions))

    def mdisp(m: FHPMetrics) -> float:
        return 0.5 * (m.l_mdisp + m.r_mdisp)

    # The rule: ship only a model that beats BOTH baselines on the held-out test M.Disp.
    ship = all(mdisp(model) < mdisp(rows[name]) for name in BASELINES)
    rows["forehand XXS"] = model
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
    train_samples = len(split_annotations(loop, "train").samples)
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
            _decision(ship, model, rows, mdisp, size_mb),
            "",
            "Shipping rule (in the script): the checkpoint is written to "
            f"`src/forehand/data/{SHIPPED.name}` only if its test M.Disp ((L+R)/2) is below "
            "both the mean-position and the no-motion baseline's; otherwise the shipped file is "
            "left as it was and the candidate stays in the run folder. No-motion reads the "
            "pre_45 ground truth of each sample (an oracle for that keyframe), so it is the "
            "harder of the two.",
            "",
            f"Without the cue (the previous run of this recipe) the model got {WITHOUT_CUE}: "
            "in the simulation nothing visible precedes a reach, so the future was "
            "unobservable from the 2 s of frames before it.",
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


def _cue_text(config) -> str:
    cue = config.cue
    low, high = cue.lead_seconds
    return (
        "Pick-to-light cue (on): for every contact of an episode, the workpiece the hand will "
        f"touch lights up {low:g}-{high:g} s before the contact (drawn per contact, seed "
        f"{cue.seed}) and goes dark at the contact; the piece and a lamp plate around it turn "
        "self-lit cyan for the left hand, magenta for the right "
        "(`forehand.hrc.people.cue_schedule`, `SimScene.set_cue`). As in real assembly cells "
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
