"""Does a small UniFormer trained for minutes on 2 CPU cores beat the baselines? (synthetic FHP)

    python benchmarks/forecaster_synthetic.py [--minutes 10] [--train-clips N]

Makes a synthetic FHP-format dataset from ``configs/fhp_synthetic_data.toml`` (kept in --work
and reused),
trains ``configs/fhp_synthetic.toml`` until --minutes of wall time have passed (checked at the
end of each epoch), predicts the held-out test split with multi-view testing and scores it
and the two baselines (mean position, no motion) with the official metric. The target
(issue 3): the model's M.Disp (mean of left and right) at least 50 % below the mean-position
baseline's.
"""

from __future__ import annotations

import argparse
import json
import time
from dataclasses import replace
from pathlib import Path

from _results import write_report

from forehand.forecasting.baselines import evaluate_baselines
from forehand.forecasting.evaluate import predict_split, split_annotations
from forehand.forecasting.metric import evaluate_predictions
from forehand.forecasting.predictions import read_predictions
from forehand.forecasting.synthetic import SyntheticConfig, make_synthetic_dataset
from forehand.forecasting.train import train, with_overrides
from forehand.forecasting.train_config import TrainConfig

ROOT = Path(__file__).resolve().parents[1]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--config", type=Path, default=ROOT / "configs" / "fhp_synthetic.toml")
    parser.add_argument("--work", type=Path, default=Path("/tmp/forehand_fhp_bench"))
    parser.add_argument(
        "--data-config", type=Path, default=ROOT / "configs" / "fhp_synthetic_data.toml"
    )
    parser.add_argument("--train-clips", type=int, help="override the data config's count")
    parser.add_argument("--minutes", type=float, default=10.0)
    parser.add_argument("--views", type=int, default=2)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()

    synthetic = SyntheticConfig.from_toml(args.data_config)
    if args.train_clips is not None:
        synthetic = replace(synthetic, train_clips=args.train_clips)
    synthetic = replace(synthetic, seed=args.seed)
    data_root = args.work / f"data_{args.data_config.stem}_{synthetic.train_clips}_s{args.seed}"
    if (data_root / "synthetic_config.json").exists():
        saved = SyntheticConfig.from_dict(json.loads((data_root / "synthetic_config.json").read_text()))
        if saved != synthetic:
            raise SystemExit(f"{data_root} holds a dataset made with other settings; remove it")
    else:
        make_synthetic_dataset(data_root, synthetic)
    config = with_overrides(
        TrainConfig.from_toml(args.config),
        data={"root": str(data_root)},
        run={"max_minutes": args.minutes},
    )
    run_dir = args.work / f"run_{time.strftime('%Y%m%d_%H%M%S')}"
    started = time.monotonic()
    result = train(config, run_dir)
    train_seconds = time.monotonic() - started
    predictions_path = run_dir / "test_predictions.json"
    predict_split(run_dir / "best.pt", data_root, "test", predictions_path, views=args.views)

    train_split = split_annotations(data_root, "train")
    test_split = split_annotations(data_root, "test")
    rows = evaluate_baselines(train_split, test_split)
    rows["forehand " + config.model.preset] = evaluate_predictions(
        test_split, read_predictions(predictions_path)
    )
    mean_baseline = _mdisp(rows["mean_position"])
    lines = [
        "| method | L M.Disp | L C.Disp | R M.Disp | R C.Disp | M.Disp (L+R)/2 | vs mean baseline |",
        "| --- | --- | --- | --- | --- | --- | --- |",
    ]
    for name, m in rows.items():
        gain = 1.0 - _mdisp(m) / mean_baseline
        lines.append(
            f"| {name} | {m.l_mdisp:.2f} | {m.l_cdisp:.2f} | {m.r_mdisp:.2f} | {m.r_cdisp:.2f} "
            f"| {_mdisp(m):.2f} | {gain:+.1%} |"
        )
    epochs = [json.loads(line) for line in (run_dir / "metrics.jsonl").read_text().splitlines()]
    clips_per_s = sorted(e["clips_per_s"] for e in epochs)[len(epochs) // 2]
    body = "\n".join(
        [
            f"Dataset: {len(train_split.samples)} train / {len(test_split.samples)} test samples "
            f"({synthetic.train_clips} train clips, frame {synthetic.sizes[0][0]}x"
            f"{synthetic.sizes[0][1]}, {args.data_config.name}, seed {args.seed}). Model: preset {config.model.preset}, input "
            f"{config.data.num_frames}x{config.transform.input_size}^2, trained "
            f"{result.epochs_run} epochs in {train_seconds / 60:.1f} min "
            f"(median {clips_per_s:.1f} clips/s), best val epoch {result.best_epoch}; test with "
            f"{args.views} temporal views x 1 crop. Config: {args.config.name}.",
            "",
            *lines,
            "",
            f"Target: M.Disp at least 50 % below the mean-position baseline: "
            f"{'met' if _mdisp(rows['forehand ' + config.model.preset]) <= 0.5 * mean_baseline else 'NOT met'}.",
        ]
    )
    print(body)
    write_report("forecaster_synthetic", "Hand forecaster on synthetic FHP data (2 CPU cores)", body)


def _mdisp(metrics) -> float:
    return 0.5 * (metrics.l_mdisp + metrics.r_mdisp)


if __name__ == "__main__":
    main()
