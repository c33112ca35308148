"""``forehand robot``: the real UR10e over RTDE (receive only: nothing here moves the arm)."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path


def add_parser(commands: argparse._SubParsersAction) -> None:
    robot = commands.add_parser(
        "robot",
        help="the real UR10e over RTDE: status",
        description="Talks to a UR controller's RTDE interface (port 30004), receive only.",
    )
    sub = robot.add_subparsers(dest="robot_command", metavar="COMMAND", required=True)

    s = sub.add_parser("status", help="joints, tool pose, robot and safety mode, controller version",
                       description="Connects to the robot's RTDE interface (receive only), reads one "
                       "data package and prints the joints (deg and rad), the TCP pose (base frame; "
                       "also the table frame with --workcell), the robot and safety modes by name and "
                       "the controller version. A robot that does not answer within --timeout is an "
                       "error (exit 2).")  # fmt: skip
    s.add_argument("robot", metavar="ur://HOST", help="the robot, e.g. ur://192.168.0.10")
    s.add_argument("--json", action="store_true", help="print JSON instead of text")
    s.add_argument("--timeout", type=float, default=3.0, metavar="S",
                   help="give up after S seconds without an answer (default 3)")  # fmt: skip
    s.add_argument("--workcell", type=Path, default=None, metavar="TOML",
                   help="also give the tool pose in this workcell's table frame")  # fmt: skip
    s.add_argument("--port", type=int, default=30004, help="RTDE port (default 30004)")
    s.set_defaults(run=run_status)


def robot_host(url: str) -> str:
    """The host of ``ur://HOST``; ValueError for anything else."""
    if not url.startswith("ur://"):
        raise ValueError(f"the robot is ur://HOST (e.g. ur://192.168.0.10), got {url!r}")
    host = url[len("ur://") :].rstrip("/")
    if not host or "/" in host or any(c.isspace() for c in host):
        raise ValueError(f"robot URL {url!r} must be ur://HOST, e.g. ur://192.168.0.10")
    return host


def run_status(args: argparse.Namespace) -> int:
    from forehand.hrc.arm.status import read_status
    from forehand.hrc.cell.workcell import Workcell

    host = robot_host(args.robot)
    if not args.timeout > 0:
        raise ValueError(f"--timeout must be positive, got {args.timeout}")
    workcell = Workcell.from_toml(args.workcell) if args.workcell is not None else None
    try:
        status = read_status(host, port=args.port, timeout=args.timeout)
    except ConnectionError as error:  # the robot did not answer: one line, exit 2
        print(f"forehand robot: error: {error}", file=sys.stderr)
        return 2
    if args.json:
        print(json.dumps(status.to_dict(workcell), indent=2))
    else:
        print(status.format(workcell))
    return 0
