"""``forehand fhp``: the hand forecaster on Ego4D FHP-format data.

Each command is a thin wrapper over a library function in ``forehand.forecasting``; torch and
PyAV are imported only when a command runs. Simulated FHP data comes from the workcell
simulator: ``forehand sim export-fhp``.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
from pathlib import Path


def add_parser(commands: argparse._SubParsersAction) -> None:
    fhp = commands.add_parser(
        "fhp",
        help="hand forecasting on Ego4D FHP-format data",
        description="Future Hand Prediction: prepare data, train, predict, evaluate "
        "(simulated data: forehand sim export-fhp).",
    )
    sub = fhp.add_subparsers(dest="fhp_command", metavar="COMMAND", required=True)

    p = sub.add_parser("prepare", help="cut the 60-frame sample clips from canonical Ego4D clips")
    p.add_argument("--annotations", type=Path, nargs="+", required=True, metavar="JSON")
    p.add_argument("--clips", type=Path, required=True, help="folder of clips/<clip_uid>.mp4")
    p.add_argument("--out", type=Path, required=True, help="cropped_videos_ant folder to fill")
    p.add_argument("--workers", type=int, default=1)
    p.add_argument("--overwrite", action="store_true", help="re-cut clips that already exist")
    p.set_defaults(run=run_prepare)

    p = sub.add_parser("train", help="train a forecaster (resumable; torchrun for several GPUs)")
    p.add_argument("--config", type=Path, help="TOML training config (default: paper recipe)")
    p.add_argument("--data", type=Path, help="dataset root (overrides data.root)")
    p.add_argument("--out", type=Path, required=True, help="run folder")
    p.add_argument("--resume", action="store_true", help="continue the run in --out")
    p.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="SECTION.KEY=VALUE",
        help="override one setting, value in TOML syntax (repeatable)",
    )
    p.set_defaults(run=run_train)

    p = sub.add_parser("predict", help="multi-view predictions for a split (+ submission JSON)")
    p.add_argument("--checkpoint", type=Path, required=True)
    p.add_argument("--data", type=Path, required=True, help="dataset root")
    p.add_argument("--split", default="val")
    p.add_argument("--views", type=int, default=2, help="temporal views (paper: 30)")
    p.add_argument("--crops", type=int, choices=(1, 3), default=1, help="spatial crops")
    p.add_argument("--out", type=Path, required=True, help="predictions JSON to write")
    p.add_argument("--submission", type=Path, help="also write the challenge submission JSON")
    p.add_argument("--threshold", type=float, help="existence probability gate for the submission")
    p.add_argument("--batch-size", type=int, default=8)
    p.add_argument("--device", default="auto")
    p.set_defaults(run=run_predict)

    p = sub.add_parser("evaluate", help="score a predictions file with the official metric")
    p.add_argument("--annotations", type=Path, required=True)
    p.add_argument("--predictions", type=Path, required=True)
    p.add_argument(
        "--scale",
        type=float,
        default=30.0,
        help="divisor of a challenge submission's values (default 30)",
    )
    p.add_argument("--json", action="store_true")
    p.set_defaults(run=run_evaluate)

    p = sub.add_parser("baselines", help="mean-position and no-motion baselines on a split")
    p.add_argument("--data", type=Path, required=True, help="dataset root")
    p.add_argument("--split", default="val", help="split to score (test: its groundtruth file)")
    p.add_argument("--json", action="store_true")
    p.set_defaults(run=run_baselines)
    _add_from_recording(sub)


def run_prepare(args: argparse.Namespace) -> int:
    from forehand.forecasting.prepare import prepare_clips

    report = prepare_clips(args.annotations, args.clips, args.out, args.workers, args.overwrite)
    print(report.summary())
    return 1 if report.failed else 0


def run_train(args: argparse.Namespace) -> int:
    import tomllib

    from forehand.forecasting.train import train
    from forehand.forecasting.train_config import TrainConfig
    from forehand.settings import from_mapping, to_toml

    config = TrainConfig.from_toml(args.config) if args.config else TrainConfig()
    table = tomllib.loads(to_toml(config))
    for assignment in args.set:
        key, _, value = assignment.partition("=")
        section, _, field = key.strip().partition(".")
        if not field or section not in table:
            raise ValueError(f"--set {assignment!r}: expected SECTION.KEY=VALUE")
        table[section][field] = tomllib.loads(f"v = {value}")["v"] if value else ""
    if args.data:
        table["data"]["root"] = str(args.data)
    config = from_mapping(TrainConfig, table)
    result = train(config, args.out, resume=args.resume)
    if os.environ.get("RANK", "0") != "0":  # under torchrun only the first process reports
        return 0
    print(
        f"{result.run_dir}: {result.epochs_run} epochs, best val M.Disp {result.best_mdisp:.2f} "
        f"at epoch {result.best_epoch}{' (early stop)' if result.stopped_early else ''}"
    )
    return 0


def run_predict(args: argparse.Namespace) -> int:
    from forehand.forecasting.evaluate import predict_split

    summary = predict_split(
        args.checkpoint,
        args.data,
        args.split,
        args.out,
        views=args.views,
        crops=args.crops,
        submission=args.submission,
        threshold=args.threshold,
        batch_size=args.batch_size,
        device=args.device,
    )
    print(summary)
    return 0


def run_evaluate(args: argparse.Namespace) -> int:
    from forehand.forecasting.annotations import read_annotations
    from forehand.forecasting.metric import evaluate_predictions
    from forehand.forecasting.predictions import read_predictions

    annotations = read_annotations(args.annotations)
    if not annotations.annotated:
        raise ValueError(f"{args.annotations}: has no ground truth (a test_unannotated file?)")
    predictions = read_predictions(args.predictions, submission_scale=args.scale)
    metrics = evaluate_predictions(annotations, predictions)
    if args.json:
        json.dump(metrics.as_challenge_dict(), sys.stdout, indent=2)
        print()
    else:
        print(metrics.format_table())
    return 0


def run_baselines(args: argparse.Namespace) -> int:
    from forehand.forecasting.baselines import evaluate_baselines
    from forehand.forecasting.evaluate import split_annotations

    train = split_annotations(args.data, "train")
    results = evaluate_baselines(train, split_annotations(args.data, args.split))
    if args.json:
        json.dump({k: m.as_challenge_dict() for k, m in results.items()}, sys.stdout, indent=2)
        print()
        return 0
    for name, metrics in results.items():
        print(f"{name}\n{metrics.format_table()}\n")
    return 0


# ---------------------------------------------------------------------------------------------
# from-recording


def _add_from_recording(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "from-recording",
        help="an FHP dataset (and track data) from a session recording (.mcap)",
        description="Contacts are a tracked palm's dwells in a workpiece's footprint; the session "
        "is put on a 30 fps grid and written in the layout of forehand sim export-fhp (contact "
        "samples under DIR, loop samples under DIR/loop), with the track forecaster's data in "
        "DIR/tracks/shift_CLIP.npz.",
    )
    p.add_argument("recording", type=Path, help="session recording (forehand run writes them)")
    p.add_argument("--out", type=Path, required=True, metavar="DIR", help="dataset folder")
    p.add_argument("--split", choices=("train", "val", "test"), default="train",
                   help="the split the whole session goes to (default train)")  # fmt: skip
    p.add_argument("--clip-id", type=int, default=0, metavar="N",
                   help="the session's clip id (distinct per session to merge datasets)")  # fmt: skip
    p.add_argument("--seed", type=int, default=0, help="draws the contact samples' leads")
    p.add_argument("--dwell-seconds", type=float, default=None, metavar="S",
                   help="shortest dwell that counts as a contact (default 0.3)")  # fmt: skip
    p.add_argument("--margin", type=float, default=None, metavar="M",
                   help="metres the footprints are grown by (default 0.02)")  # fmt: skip
    p.add_argument("--tracks-dir", type=Path, default=None, metavar="DIR",
                   help="where the track data goes (default OUT/tracks); one folder can collect "
                        "the sessions to train on (distinct --clip-id each; ids ending in 9 "
                        "validate)")  # fmt: skip
    p.add_argument("--no-tracks", action="store_true", help="skip the track forecaster's data")
    p.add_argument("--overwrite", action="store_true", help="replace a dataset already there")
    p.set_defaults(run=run_from_recording)


def run_from_recording(args: argparse.Namespace) -> int:
    import dataclasses

    from forehand.hrc.recording.dwell import DwellConfig
    from forehand.hrc.recording.fhp_from_recording import FromRecordingConfig, fhp_from_recording

    dwell = DwellConfig()
    if args.dwell_seconds is not None:
        dwell = dataclasses.replace(dwell, min_seconds=args.dwell_seconds)
    if args.margin is not None:
        dwell = dataclasses.replace(dwell, margin=args.margin)
    config = FromRecordingConfig(dwell=dwell, split=args.split, clip_id=args.clip_id,
                                 seed=args.seed, tracks=not args.no_tracks)  # fmt: skip
    report = fhp_from_recording(args.recording, args.out, config, overwrite=args.overwrite,
                                tracks_dir=args.tracks_dir)  # fmt: skip
    samples = ", ".join(f"{k} {v}" for k, v in report.samples.items())
    loop = ", ".join(f"{k} {v}" for k, v in report.loop_samples.items())
    print(f"wrote {report.out_dir}: {len(report.contacts)} contacts in "
          f"{report.grid_frames / 30:.1f} s; contact samples: {samples}; loop samples: {loop}")  # fmt: skip
    if report.track_file is not None:
        print(f"track data: {report.track_file}")
    return 0
