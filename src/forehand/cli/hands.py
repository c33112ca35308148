"""``forehand hands detect``: the hands in still images, the first thing to run on one's own camera.

For each image: every hand MediaPipe's models find (palm box and score, the 21 landmarks in
pixels, the person's hand with its score, the landmark model's presence), optionally drawn into
a PNG, and with a calibrated ``--workcell`` where each palm is over the table and how high.
OpenCV, LiteRT and the models are loaded only when the command runs.
"""

from __future__ import annotations

import argparse
from pathlib import Path

DRAW_STEM = "{stem}"  # in --draw's name with several images: replaced by each image's stem


def add_parser(commands: argparse._SubParsersAction) -> None:
    p = commands.add_parser("hands", help="find hands in images (MediaPipe's models on LiteRT)")
    steps = p.add_subparsers(dest="hands_command", metavar="STEP", required=True)
    d = steps.add_parser(
        "detect",
        help="palms, 21 landmarks, handedness and scores of the hands in images",
        description="Runs MediaPipe's palm detector on the whole image (and on overlapping "
        "tiles with --tiles), the hand landmark model on every palm, and prints each hand: "
        "palm box and score, the person's hand (left/right) with its score, presence, the 21 "
        "landmarks in pixels; with --workcell, where the palm is in the table frame and its "
        "height above the table. Needs `forehand models install`.",
    )
    d.add_argument("images", type=Path, nargs="+", metavar="IMAGE",
                   help="image files (anything OpenCV decodes: PNG, JPEG, ...)")  # fmt: skip
    d.add_argument("--tiles", metavar="RxC", default=None,
                   help="also search R rows x C columns of overlapping tiles (e.g. 3x3): a hand "
                   "under about a tenth of the image is found only so (default: the whole image "
                   "only; with --workcell, tiles about 4 hand lengths on a side)")  # fmt: skip
    d.add_argument("--max-hands", type=int, default=10, metavar="N",
                   help="at most N hands per image, most present first (default 10)")  # fmt: skip
    d.add_argument("--mirrored", action="store_true",
                   help="the images are mirrored (a selfie view): MediaPipe's labels are then the "
                   "person's own (default: an ordinary camera, labels swapped)")  # fmt: skip
    d.add_argument("--workcell", type=Path, default=None, metavar="TOML",
                   help="a calibrated workcell whose camera took the images: adds each palm's "
                   "table position and height")  # fmt: skip
    d.add_argument("--json", action="store_true", help="print one JSON document")
    d.add_argument("--draw", type=Path, default=None, metavar="OUT.png",
                   help="write the image with boxes, landmarks and labels as a PNG (several "
                   f"images: put {DRAW_STEM} in the name, e.g. out-{DRAW_STEM}.png)")  # fmt: skip
    d.add_argument("--overwrite", action="store_true", help="replace --draw files already there")
    d.add_argument("--models", type=Path, default=None, metavar="DIR",
                   help="the hand models' folder (default: forehand models install's)")  # fmt: skip
    d.set_defaults(run=run_detect)


def parse_tiles(text: str) -> tuple[int, int]:
    """``"RxC"`` -> (rows, columns), both positive; a ValueError naming the option otherwise."""
    rows, sep, columns = text.strip().lower().partition("x")
    if not (sep and rows.isdigit() and columns.isdigit() and min(int(rows), int(columns)) >= 1):
        raise ValueError(
            f"--tiles: expected RxC, rows x columns of at least 1 each such as 3x3, got {text!r}"
        )
    return int(rows), int(columns)


def draw_paths(images: list[Path], draw: Path | None, overwrite: bool) -> list[Path | None]:
    """Where each image's drawing goes; refused before any work when one exists (without
    ``overwrite``), its folder does not, or several images would share one file."""
    if draw is None:
        return [None] * len(images)
    if draw.suffix.lower() != ".png":
        raise ValueError(f"--draw {draw}: writes a PNG, name it .png")
    if len(images) == 1:
        paths = [Path(str(draw).replace(DRAW_STEM, images[0].stem))]
    elif DRAW_STEM not in draw.name:
        raise ValueError(
            f"--draw {draw}: with {len(images)} images put {DRAW_STEM} in the name (each "
            f"image's stem replaces it), e.g. {draw.with_name(draw.stem + '-' + DRAW_STEM)}.png"
        )
    else:
        paths = [draw.with_name(draw.name.replace(DRAW_STEM, i.stem)) for i in images]
        if len(set(paths)) < len(paths):
            raise ValueError(f"--draw {draw}: two images have the same stem; draw them apart")
    for path in paths:
        if not path.parent.is_dir():
            raise FileNotFoundError(f"--draw {path}: no folder {path.parent}")
        if path.exists() and not overwrite:
            raise FileExistsError(f"--draw {path}: exists; pass --overwrite to replace it")
    return paths


def read_image(path: Path):
    """(H, W, 3) uint8 RGB, or an error naming the file."""
    import cv2
    import numpy as np

    if not path.is_file():
        raise FileNotFoundError(f"{path}: no such image file")
    data = np.frombuffer(path.read_bytes(), dtype=np.uint8)
    image = cv2.imdecode(data, cv2.IMREAD_COLOR) if data.size else None
    if image is None:
        raise ValueError(f"{path}: not an image OpenCV can decode")
    return np.ascontiguousarray(image[:, :, ::-1])


def run_detect(args: argparse.Namespace) -> int:
    import json

    tiles = parse_tiles(args.tiles) if args.tiles is not None else None
    if args.max_hands < 1:
        raise ValueError(f"--max-hands must be at least 1, got {args.max_hands}")
    outputs = draw_paths(args.images, args.draw, args.overwrite)
    images = [read_image(path) for path in args.images]  # every file checked before the models
    locator = None
    if args.workcell is not None:
        locator = TableLocator(args.workcell)
        for path, image in zip(args.images, images):
            locator.check_size(path, image)
        if tiles is None:
            tiles = locator.tiles()
    tiles = tiles or (1, 1)

    from forehand.hrc.perception.image_hands import ImageHands, ImageHandsConfig

    config = ImageHandsConfig(
        palm_tiles=(tiles[1], tiles[0]), max_hands=args.max_hands,
        models=None if args.models is None else str(args.models),
    )  # fmt: skip
    detector = ImageHands(config)
    results = []
    for path, image, output in zip(args.images, images, outputs):
        hands = [hand_record(found, args.mirrored, locator) for found in detector.find(image)]
        results.append({"image": str(path), "width": int(image.shape[1]),
                        "height": int(image.shape[0]), "hands": hands})  # fmt: skip
        if output is not None:
            write_drawing(output, image, hands, args.overwrite)
    document = {
        "tiles": list(tiles),  # rows, columns searched besides the whole image
        "mirrored": bool(args.mirrored),
        "workcell": None if locator is None else locator.describe(),
        "images": results,
    }
    if args.json:
        print(json.dumps(document, indent=2))
    else:
        print(as_text(document, outputs))
    return 0


def hand_record(found, mirrored: bool, locator: TableLocator | None) -> dict:
    """One hand as the JSON document has it (pixels to 0.01, scores to 0.001, metres to 0.1 mm)."""
    hand, palm = found.hand, found.palm
    # MediaPipe labels a hand as if the image were mirrored (a selfie): for an ordinary camera
    # its "Left" is the person's right hand.
    own = hand.handedness.lower()
    if not mirrored:
        own = "right" if own == "left" else "left"
    record = {
        "hand": own,
        "hand_score": round(hand.handedness_score, 3),
        "mediapipe_label": hand.handedness,
        "presence": round(hand.presence, 3),
        "palm_box": [round(float(v), 2) for v in palm.box],
        "palm_score": round(float(palm.score), 3),
        "palm_centre": [round(float(v), 2) for v in hand.palm_centre],
        "landmarks": [[round(float(x), 2), round(float(y), 2)] for x, y in hand.landmarks],
    }
    if locator is not None:
        record["table"] = locator.locate(hand)
    return record


class TableLocator:
    """Palms into the workcell's table frame: :func:`~forehand.hrc.perception.camera_hands.
    locate_hand` (the hand's height from its landmarks) where this version has it, else the
    palm on the plane ``palm_height`` above the table, through the calibrated camera."""

    def __init__(self, workcell_path: Path) -> None:
        from forehand.hrc.cell.workcell import Workcell
        from forehand.hrc.perception.camera_hands import CameraHandsConfig

        if not workcell_path.is_file():
            raise FileNotFoundError(f"--workcell {workcell_path}: no such file")
        self.path = workcell_path
        self.workcell = Workcell.from_toml(workcell_path)
        self.camera = self.workcell.make_camera()
        self.config = CameraHandsConfig()
        try:
            from forehand.hrc.perception.camera_hands import locate_hand
        except ImportError:  # a version without the height estimate
            locate_hand = None
        self.locate_hand = locate_hand
        # This version's CameraHandsConfig says whether locate_hand estimates the height.
        self.estimates_height = locate_hand is not None and getattr(
            self.config, "estimate_height", True
        )

    def check_size(self, path: Path, image) -> None:
        height, width = self.camera.size
        if image.shape[:2] != (height, width):
            raise ValueError(
                f"{path}: {image.shape[1]}x{image.shape[0]} but the camera of {self.path} is "
                f"{width}x{height}: calibrate at this resolution or capture at that one"
            )

    def tiles(self) -> tuple[int, int]:
        """(rows, columns): tiles about 4 hand lengths (at the table's centre) on a side."""
        from forehand.hrc.perception.camera_hands import tiles_for

        height, width = self.camera.size
        columns, rows = tiles_for(self.workcell, (0, 0, width, height))
        return rows, columns

    def describe(self) -> dict:
        calibrated = self.workcell.camera.intrinsics is not None
        if self.estimates_height:
            method = ("height from the hand's size in the image (camera_hands.locate_hand, an "
                      "adult's knuckle span assumed)")  # fmt: skip
        else:
            method = f"palm on the plane {self.config.palm_height} m above the table"
        return {"path": str(self.path), "calibrated": calibrated, "method": method}

    def locate(self, hand) -> dict | None:
        """x, y, z in the table frame (m; z: the height above the table top), with the bounds
        on the errors where the estimate gives them; None where the ray misses the table."""
        import math

        uncertainty = height_uncertainty = None
        if self.locate_hand is not None:
            location = self.locate_hand(hand, self.camera, self.config)
            position = location.position_m
            uncertainty, height_uncertainty = location.uncertainty_m, location.height_uncertainty_m
            method = "hand size" if self.estimates_height else "table plane"
        else:
            position = self.camera.pixel_to_plane(hand.palm_centre, self.config.palm_height)
            method = "table plane"
        if not all(math.isfinite(float(v)) for v in position):
            return None
        x, y, z = (round(float(v), 4) for v in position)
        record = {"x": x, "y": y, "z": z, "height": z, "method": method}
        if uncertainty is not None:
            record["uncertainty"] = round(float(uncertainty), 4)
            record["height_uncertainty"] = round(float(height_uncertainty), 4)
        return record


def write_drawing(path: Path, image, hands: list[dict], overwrite: bool) -> None:
    import cv2
    import numpy as np

    from forehand.atomic import write_atomic
    from forehand.hrc.perception.hand_drawing import draw_hands

    labels = [f"{i}: {h['hand']} {h['hand_score']:.2f}" for i, h in enumerate(hands, 1)]
    drawn = draw_hands(
        image, [np.array(h["landmarks"]) for h in hands], [np.array(h["palm_box"]) for h in hands],
        labels, [h["hand"] == "left" for h in hands],
    )  # fmt: skip
    ok, png = cv2.imencode(".png", np.ascontiguousarray(drawn[:, :, ::-1]))
    if not ok:
        raise ValueError(f"--draw {path}: OpenCV could not encode the PNG")
    write_atomic(path, png.tobytes(), overwrite=overwrite)


def as_text(document: dict, outputs: list[Path | None]) -> str:
    rows, columns = document["tiles"]
    tiled = (rows, columns) != (1, 1)
    search = "the whole image" + (f" and {rows}x{columns} tiles" if tiled else "")
    side = "mirrored image" if document["mirrored"] else "ordinary (unmirrored) camera"
    lines = [f"palms searched in {search}; left/right: the person's own hand for an {side}"]
    workcell = document["workcell"]
    if workcell is not None:
        note = "" if workcell["calibrated"] else " (camera not calibrated: nominal field of view)"
        lines.append(f"table positions from {workcell['path']}{note}: {workcell['method']}")
    for result, output in zip(document["images"], outputs):
        count = len(result["hands"])
        lines.append(f"{result['image']} ({result['width']}x{result['height']}): "
                     f"{count} hand{'' if count == 1 else 's'}")  # fmt: skip
        for i, hand in enumerate(result["hands"], 1):
            x0, y0, x1, y1 = hand["palm_box"]
            cx, cy = hand["palm_centre"]
            lines.append(
                f"  {i}. {hand['hand']} hand {hand['hand_score']:.2f} (MediaPipe: "
                f"{hand['mediapipe_label']}), presence {hand['presence']:.2f}; palm box "
                f"({x0:.0f}, {y0:.0f})-({x1:.0f}, {y1:.0f}) score {hand['palm_score']:.2f}, "
                f"centre ({cx:.0f}, {cy:.0f}) px"
            )
            if "table" in hand:
                lines.append("     " + _table_text(hand["table"]))
        if count == 0 and not tiled:
            lines.append("  (a hand under about a tenth of the image is found only with tiles: "
                         "try --tiles 3x3)")  # fmt: skip
        if output is not None:
            lines.append(f"  drawn: {output}")
    return "\n".join(lines)


def _table_text(table: dict | None) -> str:
    if table is None:
        return "table: the palm's ray does not meet the table plane"
    text = f"table: x {table['x']:+.3f} m, y {table['y']:+.3f} m"
    text += f", {table['height']:.3f} m above the table"
    if "uncertainty" in table:
        text += f" (within {table['uncertainty']:.3f} m, height {table['height_uncertainty']:.3f})"
    return text + f" [{table['method']}]"
