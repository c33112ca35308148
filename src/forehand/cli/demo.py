"""``forehand demo``: the collaboration loop, every planner, on the default scenario suite."""

from __future__ import annotations

import argparse
from pathlib import Path


def add_parser(commands: argparse._SubParsersAction) -> None:
    p = commands.add_parser(
        "demo",
        help="every planner on the default scenario suite: comparison table and report folder",
        description=(
            "Runs static, reactive, paper, proactive and oracle planners on seeded hand "
            "episodes in the simulated workcell, prints the comparison and writes a report "
            "folder (summary JSON/CSV, Gantt plots, key-frame panels, an annotated MP4)."
        ),
    )
    p.add_argument("--out", type=Path, default=Path("forehand_demo"), help="report folder")
    p.add_argument("--config", type=Path, metavar="TOML", help="demo settings ([demo] table)")
    p.add_argument("--workcell", type=Path, metavar="TOML", help="workcell file (default: paper's)")
    p.add_argument("--episodes", type=int, help="number of seeded episodes")
    p.add_argument("--seconds", type=float, help="length of each episode (s)")
    p.add_argument(
        "--forecaster", metavar="CKPT|default|perfect",
        help="forecaster checkpoint, the shipped default, or perfect (true) forecasts",
    )  # fmt: skip
    p.add_argument("--safety", default=None, metavar="MODE",
                   help="safety mode: pfl, ssm or strict (default: the workcell's [safety] mode)")
    p.add_argument("--overwrite", action="store_true", help="replace a report already there")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.set_defaults(run=run_demo)


def run_demo(args: argparse.Namespace) -> int:
    import dataclasses

    from forehand.hrc.cell.safety_mode import parse_mode
    from forehand.hrc.cell.workcell import Workcell
    from forehand.hrc.reports.demo import DemoConfig
    from forehand.hrc.reports.demo import run_demo as demo
    from forehand.hrc.safety.modes import with_safety_mode

    mode = None if args.safety is None else parse_mode(args.safety)  # before anything is written
    config = DemoConfig()
    if args.config:
        from forehand.settings import load_toml

        config = load_toml(DemoConfig, args.config, table="demo")
    changes = {
        name: value
        for name, value in (
            ("episodes", args.episodes),
            ("seconds", args.seconds),
            ("forecaster", args.forecaster),
        )  # fmt: skip
        if value is not None
    }
    config = dataclasses.replace(config, **changes)
    workcell = Workcell.from_toml(args.workcell) if args.workcell else None
    if mode is not None:
        workcell = with_safety_mode(workcell or Workcell(), mode)
    demo(args.out, config, workcell, overwrite=args.overwrite, progress=not args.no_progress)
    return 0
