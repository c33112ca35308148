"""``forehand calibrate``: the real cell's camera and robot from a ChArUco board.

board (print it) -> camera (intrinsics, several photos) -> table (the camera's pose, one photo of
the board lying on the table) -> robot (the base's pose, the TCP touching board corners). Each
step writes into the workcell TOML (atomically; the previous file kept as ``<name>.bak``, or
``--out``). OpenCV is imported only when a command runs.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path


def add_parser(commands: argparse._SubParsersAction) -> None:
    p = commands.add_parser(
        "calibrate",
        help="calibrate the real cell (ChArUco): board, camera, table, robot",
        description="Print the board, calibrate the camera's intrinsics from several photos of "
        "it, pose the camera from one photo of the board on the table, and locate the robot "
        "base by touching board corners with the TCP. Each step updates the workcell TOML.",
    )
    steps = p.add_subparsers(dest="calibrate_command", metavar="STEP", required=True)

    b = steps.add_parser("board", help="write the printable board image (PNG)",
                         description="Writes the ChArUco board as a PNG whose pixels print at "
                         "--dpi to the board's square size (measure the print; pass the measured "
                         "--square and --marker to the other steps).")  # fmt: skip
    b.add_argument("--out", type=Path, required=True, help="PNG to write")
    b.add_argument("--dpi", type=float, default=300.0, help="print resolution (default 300)")
    b.add_argument("--margin", type=float, default=0.01, metavar="M",
                   help="white margin around the squares, metres (default 0.01)")  # fmt: skip
    b.add_argument("--overwrite", action="store_true", help="replace a file already there")
    _board_options(b)
    b.set_defaults(run=run_board)

    c = steps.add_parser("camera", help="intrinsics and lens distortion from board photos",
                         description="Detects the board in each image (sub-pixel corners), "
                         "fits OpenCV's pinhole + 5-coefficient distortion model and writes "
                         "camera.intrinsics, distortion, width and height. Images with too few "
                         "corners are skipped with a warning while enough others remain.")  # fmt: skip
    _workcell_options(c)
    c.add_argument("images", type=Path, nargs="+", metavar="IMAGE", help="photos of the board")
    c.add_argument("--min-corners", type=int, default=8, metavar="N",
                   help="fewest corners for an image to be used (default 8)")  # fmt: skip
    c.add_argument("--min-images", type=int, default=3, metavar="N",
                   help="fewest usable images (default 3)")  # fmt: skip
    _board_options(c)
    c.set_defaults(run=run_camera)

    t = steps.add_parser("table", help="the camera's pose from one photo of the board on the table",
                         description="solvePnP of the board corners (their table positions from "
                         "the placement options) with the calibrated intrinsics; writes "
                         "camera.position, look_at and up (an exact representation of the "
                         "rotation).")  # fmt: skip
    _workcell_options(t)
    t.add_argument("image", type=Path, metavar="IMAGE", help="photo of the board on the table")
    _placement_options(t)
    _board_options(t)
    t.set_defaults(run=run_table)

    r = steps.add_parser("robot", help="the robot base's pose from TCP-touched board corners",
                         description="Kabsch fit of the TCP positions (robot base frame) onto "
                         "the touched corners' table positions (the same placement options as "
                         "`calibrate table`); writes robot.base_position and base_yaw (level "
                         "base, within 0.1 degree) or base_rotation.")  # fmt: skip
    _workcell_options(r)
    source = r.add_mutually_exclusive_group(required=True)
    source.add_argument("--points", type=Path, metavar="FILE",
                        help="lines 'corner_id, x, y, z': TCP positions in metres, base frame")  # fmt: skip
    source.add_argument("--point", action="append", metavar="ID:X,Y,Z",
                        help="one touched corner and the TCP position there (repeat)")  # fmt: skip
    source.add_argument("--robot", metavar="ur://HOST",
                        help="read each TCP position over RTDE (press Enter at each corner)")  # fmt: skip
    r.add_argument("--corners", metavar="ID,ID,...",
                   help="with --robot: the corner ids to touch, in order")  # fmt: skip
    r.add_argument("--max-residual", type=float, default=10.0, metavar="MM",
                   help="refuse a fit whose RMS residual exceeds this (default 10 mm)")  # fmt: skip
    _placement_options(r)
    _board_options(r)
    r.set_defaults(run=run_robot)


def _workcell_options(p: argparse.ArgumentParser) -> None:
    p.add_argument("--workcell", type=Path, required=True, metavar="TOML", help="workcell file")
    p.add_argument("--new", action="store_true",
                   help="start from the default workcell if the file does not exist")  # fmt: skip
    p.add_argument("--out", type=Path, metavar="TOML",
                   help="write the result here instead of updating --workcell in place")  # fmt: skip
    p.add_argument("--overwrite", action="store_true", help="with --out: replace that file")


def _board_options(p: argparse.ArgumentParser) -> None:
    g = p.add_argument_group("board (default: 7x5 squares of 40 mm, 30 mm DICT_5X5_100 markers)")
    g.add_argument("--board", type=Path, metavar="TOML",
                   help="board file (keys of CharucoBoardSpec, top level or [board])")  # fmt: skip
    g.add_argument("--squares", type=_squares, metavar="XxY", help="squares across x down")
    g.add_argument("--square", type=float, metavar="M", help="square side in metres")
    g.add_argument("--marker", type=float, metavar="M", help="marker side in metres")
    g.add_argument("--dictionary", metavar="NAME", help="ArUco dictionary, e.g. DICT_5X5_100")


def _placement_options(p: argparse.ArgumentParser) -> None:
    g = p.add_argument_group("where the board lies on the table (table frame, metres)")
    g.add_argument("--board-origin", type=_pair, default=(0.0, 0.0), metavar="X,Y",
                   help="table position of the board's centre (default 0,0: the table centre; "
                   "a negative X needs the = form: --board-origin=-0.1,0.2)")  # fmt: skip
    g.add_argument("--board-yaw", type=float, default=0.0, metavar="DEG",
                   help="board x (along the squares_x columns) from table x, degrees, "
                   "counter-clockwise seen from above (default 0; the page's top edge faces "
                   "+y)")  # fmt: skip
    g.add_argument("--board-thickness", type=float, default=0.0, metavar="M",
                   help="height of the printed surface above the table top (default 0)")  # fmt: skip


def _squares(text: str) -> tuple[int, int]:
    x, sep, y = text.lower().partition("x")
    if not sep or not x.isdigit() or not y.isdigit():
        raise argparse.ArgumentTypeError(f"expected XxY such as 7x5, got {text!r}")
    return int(x), int(y)


def _pair(text: str) -> tuple[float, float]:
    try:
        x, y = (float(v) for v in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected X,Y such as 0.1,-0.05, got {text!r}") from None
    return x, y


def board_spec(args: argparse.Namespace):
    """The board from --board, then the individual options on top."""
    import dataclasses

    from forehand.hrc.calibration.board import CharucoBoardSpec

    spec = CharucoBoardSpec.from_toml(args.board) if args.board else CharucoBoardSpec()
    changes = {}
    if args.squares:
        changes["squares_x"], changes["squares_y"] = args.squares
    for name, option in (("square_length", "square"), ("marker_length", "marker")):
        if getattr(args, option) is not None:
            changes[name] = getattr(args, option)
    if args.dictionary:
        changes["dictionary"] = args.dictionary
    return dataclasses.replace(spec, **changes)


def _placement(args: argparse.Namespace):
    from forehand.hrc.calibration.placement import BoardPlacement

    return BoardPlacement(args.board_origin, args.board_yaw, args.board_thickness)


def _update(args: argparse.Namespace, change) -> None:
    from forehand.hrc.calibration.write import update_workcell

    report = update_workcell(args.workcell, change, args.out, args.new, args.overwrite)
    kept = f" (previous file kept as {report.backup})" if report.backup else ""
    print(f"wrote {report.path}{kept}")


def run_board(args: argparse.Namespace) -> int:
    from forehand.atomic import write_atomic
    from forehand.hrc.calibration.board import board_image, png_with_dpi

    spec = board_spec(args)
    image = board_image(spec, args.dpi, args.margin)
    write_atomic(args.out, png_with_dpi(image, args.dpi), overwrite=args.overwrite)
    width, height = spec.size
    print(f"wrote {args.out}: {image.shape[1]}x{image.shape[0]} px at {args.dpi:g} dpi "
          f"({(width + 2 * args.margin) * 1000:.0f} x {(height + 2 * args.margin) * 1000:.0f} mm), "
          f"{spec.squares_x}x{spec.squares_y} squares of {spec.square_length * 1000:g} mm, "
          f"{spec.marker_length * 1000:g} mm {spec.dictionary} markers; print at 100 % scale "
          "and measure a square")  # fmt: skip
    return 0


def run_camera(args: argparse.Namespace) -> int:
    import dataclasses

    from forehand.hrc.calibration.detect import detect_corners, load_gray
    from forehand.hrc.calibration.intrinsics import calibrate_intrinsics
    from forehand.hrc.calibration.write import load_workcell

    spec = board_spec(args)
    load_workcell(args.workcell, args.new)  # a missing or bad file fails before the images
    detections = [detect_corners(load_gray(p), spec, str(p)) for p in args.images]
    result = calibrate_intrinsics(detections, spec, args.min_corners, args.min_images)
    for name, count, why in result.skipped:
        print(f"warning: skipped {name}: {count} corners ({why})", file=sys.stderr)
    fx, fy, cx, cy = result.intrinsics
    k = ", ".join(f"{v:.5g}" for v in result.distortion)
    print(f"{len(result.images)} images, RMS reprojection error {result.rms:.3f} px")
    for fit in result.images:
        print(f"  {fit.name}: {fit.corners} corners, {fit.rms:.3f} px")
    print(f"fx {fx:.2f}  fy {fy:.2f}  cx {cx:.2f}  cy {cy:.2f} px (+- {result.std[0]:.2f}, "
          f"{result.std[1]:.2f}, {result.std[2]:.2f}, {result.std[3]:.2f}); "
          f"distortion k1, k2, p1, p2, k3 = {k}")  # fmt: skip
    width, height = result.image_size

    def change(workcell):
        camera = dataclasses.replace(
            workcell.camera,
            width=width,
            height=height,
            intrinsics=result.intrinsics,
            distortion=tuple(float(v) for v in result.distortion),
            fovy_degrees=result.fovy_degrees,
        )
        return dataclasses.replace(workcell, camera=camera)

    _update(args, change)
    return 0


def run_table(args: argparse.Namespace) -> int:
    import dataclasses

    from forehand.hrc.calibration.detect import detect_corners, load_gray
    from forehand.hrc.calibration.table_pose import calibrate_table, viewing_angles
    from forehand.hrc.calibration.write import load_workcell

    spec, placement = board_spec(args), _placement(args)
    camera = load_workcell(args.workcell, args.new).camera
    detection = detect_corners(load_gray(args.image), spec, str(args.image))
    pose = calibrate_table(detection, camera, spec, placement)
    tilt, heading = viewing_angles(pose.R)
    x, y, z = pose.position
    print(f"{pose.corners} corners, RMS reprojection error {pose.rms:.3f} px")
    print(f"camera at ({x:.4f}, {y:.4f}, {z:.4f}) m in the table frame, {tilt:.2f} degrees "
          f"from straight down, image up towards {heading:.1f} degrees")  # fmt: skip
    _update(args, lambda w: dataclasses.replace(w, camera=pose.apply(w.camera)))
    return 0


def run_robot(args: argparse.Namespace) -> int:
    import dataclasses
    import math

    from forehand.hrc.calibration import tcp_points
    from forehand.hrc.calibration.robot_base import fit_base
    from forehand.hrc.calibration.write import load_workcell

    spec, placement = board_spec(args), _placement(args)
    load_workcell(args.workcell, args.new)  # before the robot is asked for anything
    points = _touched_points(args, tcp_points)
    tcp_points.check_distinct(points)
    ids, tcp = tcp_points.as_arrays(points)
    fit = fit_base(placement.corner_positions(spec, ids), tcp)
    print(f"{len(points)} points, RMS residual {fit.rms * 1000:.2f} mm (free fit "
          f"{fit.free_rms * 1000:.2f} mm, tilt {fit.tilt_degrees:.3f} degrees)")  # fmt: skip
    for point, residual in zip(points, fit.residuals):
        print(f"  corner {point.corner}: {residual * 1000:.2f} mm")
    if fit.rms * 1000 > args.max_residual:
        raise ValueError(
            f"RMS residual {fit.rms * 1000:.1f} mm exceeds --max-residual {args.max_residual:g} "
            "mm: check the corner ids, the board placement options and the TCP offset"
        )
    x, y, z = fit.translation
    mounting = (f"level, base_yaw {math.degrees(fit.yaw):.3f} degrees" if fit.level else
                f"tilted {fit.tilt_degrees:.3f} degrees, written as base_rotation")  # fmt: skip
    print(f"robot base at ({x:.4f}, {y:.4f}, {z:.4f}) m in the table frame, {mounting}")
    _update(args, lambda w: dataclasses.replace(w, robot=fit.apply(w.robot)))
    return 0


def _touched_points(args: argparse.Namespace, tcp_points) -> list:
    if args.corners and not args.robot:
        raise ValueError("--corners goes with --robot (a points file names its corners)")
    if args.points:
        return tcp_points.read_points_file(args.points)
    if args.point:
        return [tcp_points.parse_point(text) for text in args.point]
    host = _rtde_host(args.robot)
    if not args.corners:
        raise ValueError("--robot needs --corners ID,ID,... (the corners you will touch)")
    try:
        corners = [int(v) for v in args.corners.split(",")]
    except ValueError:
        raise ValueError(f"--corners: expected ids such as 0,5,23, got {args.corners!r}") from None
    receive = tcp_points.connect_receive(host)
    try:
        return tcp_points.touch_points_over_rtde(receive, corners)
    finally:
        disconnect = getattr(receive, "disconnect", None)
        if disconnect is not None:
            disconnect()


def _rtde_host(url: str) -> str:
    address = url[len("ur://") :].rstrip("/") if url.startswith("ur://") else ""
    if not address or "/" in address or any(c.isspace() for c in address):
        raise ValueError(f"--robot {url!r} must be ur://HOST, e.g. ur://10.0.0.2")
    return address
