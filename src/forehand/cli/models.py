"""``forehand models``: install MediaPipe's hand models (out of the mediapipe wheel) and check them."""

from __future__ import annotations

import argparse
from pathlib import Path


def add_parser(commands: argparse._SubParsersAction) -> None:
    p = commands.add_parser("models", help="the hand tracker's models: install, status")
    steps = p.add_subparsers(dest="models_command", metavar="STEP", required=True)

    i = steps.add_parser("install", help="take the hand models out of the mediapipe 0.10.21 wheel",
                         description="Downloads the mediapipe 0.10.21 wheel with pip (nothing is "
                         "installed from it), extracts palm_detection_full.tflite, "
                         "hand_landmark_full.tflite and the licence, checks their SHA-256 and "
                         "writes them to the models folder. Already installed: says so.")  # fmt: skip
    _folder_argument(i)
    i.add_argument("--wheel", type=Path, default=None, metavar="WHL",
                   help="an already downloaded mediapipe 0.10.21 wheel (no download)")  # fmt: skip
    i.add_argument("--overwrite", action="store_true",
                   help="replace files in the folder that do not verify")  # fmt: skip
    i.set_defaults(run=run_install)

    s = steps.add_parser("status", help="where the hand models are and whether they verify "
                         "(exit 1 when not installed)")  # fmt: skip
    _folder_argument(s)
    s.set_defaults(run=run_status)


def _folder_argument(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--dir", type=Path, default=None, metavar="DIR",
                        help="the models folder (default: $FOREHAND_MODELS or "
                        "~/.cache/forehand/models/mediapipe-0.10.21)")  # fmt: skip


def run_install(args: argparse.Namespace) -> int:
    from forehand.hrc.perception.hand_models import MEDIAPIPE_VERSION, install_models

    result = install_models(args.dir, wheel=args.wheel, overwrite=args.overwrite)
    if not result.written:
        print(f"hand models already installed and verified in {result.folder}")
    else:
        source = f"mediapipe {MEDIAPIPE_VERSION}, downloaded" if result.downloaded else result.wheel
        print(f"installed {', '.join(result.written)} into {result.folder} (from {source})")
    return 0


def run_status(args: argparse.Namespace) -> int:
    from forehand.hrc.perception.hand_models import INSTALL_COMMAND, model_status

    statuses = model_status(args.dir)
    for status in statuses:
        print(status.describe())
    if all(s.verified for s in statuses):
        print("hand models: installed and verified")
        return 0
    print(f"hand models: not installed; run `{INSTALL_COMMAND}`")
    return 1
