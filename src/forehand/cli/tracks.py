"""``forehand tracks``: record shifts, train and evaluate the track forecaster, and LASA."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from forehand.atomic import write_atomic


def add_parser(commands: argparse._SubParsersAction) -> None:
    p = commands.add_parser("tracks", help="the track forecaster: record, train, evaluate, lasa")
    kinds = p.add_subparsers(dest="tracks_command", metavar="STEP", required=True)

    r = kinds.add_parser("record", help="record simulated shifts (no rendering) as training data",
                         description="Runs shifts of people with a routine on the layout family "
                         "and writes one shift_SEED.npz per shift (atomically; an interrupted run "
                         "resumes, finished shifts are kept).")  # fmt: skip
    r.add_argument("--out", type=Path, required=True, metavar="DIR")
    r.add_argument("--split", choices=("dev", "heldout"), default="dev")
    r.add_argument("--seeds", default=None, metavar="A-B", help="explicit seeds (A-B or a list)")
    r.add_argument("--episodes", type=int, default=300, metavar="N", help="shifts (default 300)")
    r.add_argument(
        "--history",
        type=float,
        default=4.0,
        metavar="S",
        help="seconds of hand history the forecaster sees (2-30, default 4)",
    )
    r.add_argument(
        "--routine",
        action="store_true",
        help="also record the routine model's forecasts (the evaluation's baseline)",
    )
    r.add_argument(
        "--video",
        action="store_true",
        help="also the shipped video forecaster on the shift's rendered frames (slow)",
    )
    r.add_argument(
        "--every",
        type=float,
        default=0.5,
        metavar="S",
        help="seconds between snapshots (default 0.5)",
    )
    r.add_argument("--workers", type=int, default=2)
    r.set_defaults(run=run_record)

    t = kinds.add_parser("train", help="train on recorded development shifts",
                         description="Every tenth shift (seed % 10 == 9) validates; held-out "
                         "seeds are refused. RUN/best.pt is the checkpoint to use.")  # fmt: skip
    t.add_argument("--data", type=Path, required=True, metavar="DIR")
    t.add_argument("--out", type=Path, required=True, metavar="RUN")
    t.add_argument(
        "--config",
        type=Path,
        default=None,
        metavar="TOML",
        help="training settings (default: configs/tracks.toml's values)",
    )
    t.add_argument("--resume", action="store_true", help="continue the run in --out")
    t.add_argument("--workcell", type=Path, default=None, metavar="TOML",
                   help="the cell the shifts come from (recorded sessions: your cell.toml); "
                        "default: the simulated layouts")  # fmt: skip
    t.add_argument("--init", default=None, metavar="CKPT",
                   help="fine-tune from this track checkpoint ('track': the shipped one)")  # fmt: skip
    t.set_defaults(run=run_train)

    e = kinds.add_parser("evaluate", help="FHP pixels, occupancy Brier and overlap vs baselines")
    e.add_argument(
        "--checkpoint",
        default="track",
        metavar="PT",
        help="a track checkpoint (default: the shipped one)",
    )
    e.add_argument(
        "--data",
        type=Path,
        required=True,
        metavar="DIR",
        help="recorded held-out shifts (forehand tracks record --split heldout --routine)",
    )
    e.add_argument("--risk", type=float, default=0.5, help="busy at this probability (default 0.5)")
    e.add_argument("--json", type=Path, default=None, metavar="FILE")
    e.add_argument("--plot", type=Path, default=None, metavar="PNG", help="reliability diagram")
    e.set_defaults(run=run_evaluate)

    la = kinds.add_parser("lasa", help="forecast real pen motion (LASA), held-out shapes vs CV")
    la.add_argument("--epochs", type=int, default=20)
    la.add_argument("--seed", type=int, default=0)
    la.add_argument("--json", type=Path, default=None, metavar="FILE")
    la.set_defaults(run=run_lasa)


def _seeds(args) -> tuple[int, ...]:
    from forehand.cli.bench import _seed_list
    from forehand.hrc.scenario.splits import split_seeds

    if args.episodes < 1:
        raise ValueError(f"--episodes must be at least 1, got {args.episodes}")
    return _seed_list(args.seeds) if args.seeds else split_seeds(args.split, args.episodes)


def run_record(args: argparse.Namespace) -> int:
    from forehand.hrc.tracks.record import record_dataset

    if not 2.0 <= args.history <= 30.0:
        raise ValueError(f"--history must be within 2-30 s, got {args.history}")
    if not args.every > 0:
        raise ValueError(f"--every must be positive, got {args.every}")
    paths = record_dataset(args.out, _seeds(args), history_seconds=args.history,
                           workers=args.workers, routine=args.routine, video=args.video,
                           every=args.every)  # fmt: skip
    print(f"{len(paths)} shift files in {args.out}")
    return 0


def run_train(args: argparse.Namespace) -> int:
    from forehand.forecasting.track_train import TrackTrainConfig
    from forehand.hrc.tracks.train import train_from_folder

    config = TrackTrainConfig.from_toml(args.config) if args.config else TrackTrainConfig()
    workcell = None
    if args.workcell is not None:
        from forehand.hrc.cell.workcell import Workcell

        workcell = Workcell.from_toml(args.workcell)
    best = train_from_folder(args.data, args.out, config, resume=args.resume,
                             workcell=workcell, init=args.init)  # fmt: skip
    print(
        f"best epoch {best.get('epoch')}: validation loss {best.get('val_total'):.4f}, "
        f"{best.get('parameters')} parameters; checkpoint {args.out / 'best.pt'}"
    )
    return 0


def _checkpoint(spec: str) -> str:
    from forehand.hrc.runtime.specs import track_checkpoint

    path = track_checkpoint(spec)
    if not Path(path).is_file():
        raise FileNotFoundError(f"{path}: checkpoint not found")
    return path


def run_evaluate(args: argparse.Namespace) -> int:
    from forehand.hrc.tracks.evaluate import evaluate_folder, format_evaluation, reliability_plot

    result = evaluate_folder(_checkpoint(args.checkpoint), args.data, threshold=args.risk)
    print(format_evaluation(result))
    if args.json:
        write_atomic(args.json, json.dumps(result, indent=1))
        print(f"written to {args.json}")
    if args.plot:
        reliability_plot(result, args.plot)
        print(f"reliability diagram written to {args.plot}")
    return 0


def run_lasa(args: argparse.Namespace) -> int:
    from forehand.forecasting.lasa import format_lasa
    from forehand.forecasting.lasa import run_lasa as lasa

    result = lasa(epochs=args.epochs, seed=args.seed)
    print(format_lasa(result))
    if args.json:
        write_atomic(args.json, json.dumps(result, indent=1))
    return 0
