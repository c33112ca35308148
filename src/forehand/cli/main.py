"""``forehand`` entry point. Only argparse is imported here so ``forehand --help`` is instant."""

from __future__ import annotations

import argparse
import sys

from . import bench, calibrate, demo, fhp, hands, models, recording, robot, run, sim, solve, tracks, warmup


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="forehand",
        description="Proactive human-robot collaboration: task sequencing around forecast hands.",
    )
    parser.add_argument("--version", action="store_true", help="print the version and exit")
    commands = parser.add_subparsers(dest="command", metavar="COMMAND")
    demo.add_parser(commands)
    solve.add_parser(commands)
    bench.add_parser(commands)
    fhp.add_parser(commands)
    sim.add_parser(commands)
    tracks.add_parser(commands)
    run.add_parser(commands)
    calibrate.add_parser(commands)
    models.add_parser(commands)
    robot.add_parser(commands)
    hands.add_parser(commands)
    recording.add_parser(commands)
    warmup.add_parser(commands)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if args.version:
        from forehand import __version__

        print(f"forehand {__version__}")
        return 0
    if args.command is None:
        parser.print_help()
        return 0
    try:
        return int(args.run(args) or 0)
    except (ValueError, FileNotFoundError, FileExistsError, ImportError, ConnectionError) as error:
        print(f"forehand {args.command}: error: {error}", file=sys.stderr)
        if isinstance(error, ModuleNotFoundError) and error.name in ("torch", "av"):
            print("the hand forecaster needs: pip install -e '.[forecast]'", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
