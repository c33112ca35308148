"""Make the default forecaster the collaboration loop ships with, from scratch, in one command.

    python scripts/train_default_forecaster.py [--episodes 80] [--minutes 12] [--work DIR]

1. exports ``--episodes`` simulated episodes (``forehand sim export-fhp``, 160 x 120, seed 0);
2. trains ``configs/fhp_sim.toml`` (UniFormer XXS) on the planning-loop samples (``DIR/loop``);
3. scores the held-out test episodes against the mean-position and no-motion baselines;
4. writes the weights (no optimizer state) to ``src/forehand/data/forecaster_sim_xxs.pt``, the
   training log to ``benchmarks/results/default_forecaster_metrics.jsonl`` and the evaluation
   to ``benchmarks/results/default_forecaster.md``.
Refuses to replace the shipped checkpoint unless --overwrite.
"""

from __future__ import annotations

import argparse
import shutil
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "benchmarks"))

SHIPPED = ROOT / "src" / "forehand" / "data" / "forecaster_sim_xxs.pt"


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=int, default=80)
    parser.add_argument("--minutes", type=float, default=12.0, help="training wall-time cap")
    parser.add_argument("--work", type=Path, default=Path("/tmp/forehand_default_forecaster"))
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--overwrite", action="store_true")
    args = parser.parse_args()
    if SHIPPED.exists() and not args.overwrite:
        print(f"{SHIPPED} exists; pass --overwrite to replace it", file=sys.stderr)
        return 2

    import torch
    from _results import write_report

    from forehand.forecasting.baselines import evaluate_baselines
    from forehand.forecasting.evaluate import predict_split, split_annotations
    from forehand.forecasting.metric import evaluate_predictions
    from forehand.forecasting.predictions import read_predictions
    from forehand.forecasting.train import load_checkpoint, train, with_overrides
    from forehand.forecasting.train_config import TrainConfig
    from forehand.hrc.export import ExportConfig, export_fhp

    data = args.work / f"sim_{args.episodes}_s{args.seed}"
    if not (data / "annotations").exists():
        report = export_fhp(
            data, args.episodes, seed=args.seed,
            config=ExportConfig(width=160, height=120, episode_seconds=20.0),
        )  # fmt: skip
        print(f"exported {report.frames_rendered} frames at {report.frames_per_second:.1f}/s")
    loop = data / "loop"
    config = with_overrides(
        TrainConfig.from_toml(ROOT / "configs" / "fhp_sim.toml"),
        data={"root": str(loop)},
        run={"seed": args.seed, "max_minutes": args.minutes},
    )
    run = args.work / f"run_{time.strftime('%Y%m%d_%H%M%S')}"
    started = time.monotonic()
    result = train(config, run)
    minutes = (time.monotonic() - started) / 60
    predictions = run / "test_predictions.json"
    predict_split(run / "best.pt", loop, "test", predictions, views=2)

    test = split_annotations(loop, "test")
    rows = evaluate_baselines(split_annotations(loop, "train"), test)
    rows["forehand XXS (shipped)"] = evaluate_predictions(test, read_predictions(predictions))
    mean = 0.5 * (rows["mean_position"].l_mdisp + rows["mean_position"].r_mdisp)
    lines = [
        "| method | L M.Disp | L C.Disp | R M.Disp | R C.Disp | M.Disp (L+R)/2 | vs mean |",
        "| --- | --- | --- | --- | --- | --- | --- |",
    ]
    for name, m in rows.items():
        mdisp = 0.5 * (m.l_mdisp + m.r_mdisp)
        lines.append(
            f"| {name} | {m.l_mdisp:.2f} | {m.l_cdisp:.2f} | {m.r_mdisp:.2f} | {m.r_cdisp:.2f} "
            f"| {mdisp:.2f} | {1 - mdisp / mean:+.1%} |"
        )
    state = load_checkpoint(run / "best.pt")
    SHIPPED.parent.mkdir(parents=True, exist_ok=True)
    shipped = {k: state[k] for k in ("format", "config", "model", "epoch", "val")}
    torch.save(shipped, SHIPPED)
    shutil.copyfile(
        run / "metrics.jsonl", ROOT / "benchmarks" / "results" / "default_forecaster_metrics.jsonl"
    )
    body = "\n".join(
        [
            f"Data: {args.episodes} simulated episodes of 20 s (160x120, seed {args.seed}), "
            f"planning-loop samples: {len(split_annotations(loop, 'train').samples)} train / "
            f"{len(test.samples)} test. Model: UniFormer XXS, input 8x112^2, "
            f"{result.epochs_run} epochs in {minutes:.1f} min on this machine, best val epoch "
            f"{result.best_epoch}; test with 2 temporal views. Shipped: "
            f"`src/forehand/data/{SHIPPED.name}` ({SHIPPED.stat().st_size / 1e6:.1f} MB).",
            "",
            *lines,
            "",
            "Training log: `default_forecaster_metrics.jsonl`. Reproduce: "
            "`python scripts/train_default_forecaster.py --overwrite`.",
        ]
    )
    print(body)
    write_report("default_forecaster", "Default forecaster (simulated workcell)", body)
    return 0


if __name__ == "__main__":
    sys.exit(main())
