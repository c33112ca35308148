"""``forehand models``: install MediaPipe's hand models (out of the mediapipe wheel) and check them.

``install --photos`` also caches two sample photographs with hands out of the ultralytics wheel
(:mod:`forehand.hrc.perception.sample_photos`); they are optional, so failing to get them is only
a warning.
"""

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
    i.add_argument("--photos", action="store_true",
                   help="also cache two photographs with hands (zidane.jpg, bus.jpg) out of the "
                   "ultralytics 8.4.190 wheel, for trying `forehand hands detect` and for the "
                   "tests (a failure is only a warning)")  # fmt: skip
    i.add_argument("--photos-wheel", type=Path, default=None, metavar="WHL",
                   help="with --photos: a downloaded ultralytics 8.4.190 wheel")  # fmt: skip
    i.add_argument("--photos-dir", type=Path, default=None, metavar="DIR",
                   help="with --photos: where to cache them (default: $FOREHAND_PHOTOS or "
                   "~/.cache/forehand/photos/ultralytics-8.4.190)")  # fmt: skip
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
    if args.photos:
        _install_photos(args)
    return 0


def _install_photos(args: argparse.Namespace) -> None:
    import sys

    from forehand.hrc.perception.sample_photos import ULTRALYTICS_VERSION, install_photos

    try:
        result = install_photos(args.photos_dir, wheel=args.photos_wheel, overwrite=args.overwrite)
    except (ValueError, FileNotFoundError, FileExistsError, OSError) as error:
        print(f"warning: sample photos not installed (optional): {error}", file=sys.stderr)
        return
    if not result.written:
        print(f"sample photos already cached and verified in {result.folder}")
    else:
        source = f"ultralytics {ULTRALYTICS_VERSION}, downloaded" if result.downloaded else (
            result.wheel
        )  # fmt: skip
        print(f"cached {', '.join(result.written)} into {result.folder} (from {source})")


def run_status(args: argparse.Namespace) -> int:
    from forehand.hrc.perception.hand_models import INSTALL_COMMAND, model_status
    from forehand.hrc.perception.sample_photos import INSTALL_COMMAND as PHOTOS_COMMAND
    from forehand.hrc.perception.sample_photos import photo_status

    statuses = model_status(args.dir)
    for status in statuses:
        print(status.describe())
    photos = photo_status()  # optional: reported, never the exit status
    where = photos[0].path.parent
    if all(p.verified for p in photos):
        print(f"sample photos: cached ({where})")
    else:
        print(f"sample photos: not cached in {where} (optional: `{PHOTOS_COMMAND}`)")
    if all(s.verified for s in statuses):
        print("hand models: installed and verified")
        return 0
    print(f"hand models: not installed; run `{INSTALL_COMMAND}`")
    return 1
