"""``forehand sim``: the simulated workcell (MuJoCo).

Each command is a thin wrapper over a library function in ``forehand.hrc``; mujoco is imported
only when a command runs.
"""

from __future__ import annotations

import argparse
from pathlib import Path


def add_parser(commands: argparse._SubParsersAction) -> None:
    sim = commands.add_parser(
        "sim",
        help="the simulated workcell: pictures, clips",
        description="The MuJoCo workcell: a UR10e, a table with workpieces and the person's hands.",
    )
    sub = sim.add_subparsers(dest="sim_command", metavar="COMMAND", required=True)

    p = sub.add_parser("snapshot", help="a PNG of the overhead and side views")
    p.add_argument("--workcell", type=Path, metavar="TOML", help="workcell file (default: paper's)")
    p.add_argument("--out", type=Path, default=Path("scene.png"), help="PNG to write")
    p.add_argument("--size", type=_size, default=(640, 480), metavar="WxH", help="of each view")
    p.add_argument("--overwrite", action="store_true", help="replace a file already there")
    p.set_defaults(run=run_snapshot)

    p = sub.add_parser(
        "replay",
        help="render a recorded episode (.npz) or a session recording (.mcap) to an mp4",
        description="An episode file (.npz, forehand sim export-fhp writes them) is rendered by "
        "the simulator; a session recording (.mcap, forehand run writes them) shows its camera "
        "frames with the tracked palms, the forecast paths, the robot's target and planned "
        "order, and the supervisor's holds drawn on them.",
    )
    p.add_argument("episode", type=Path, help="episode file (.npz) or session recording (.mcap)")
    p.add_argument("--out", type=Path, default=Path("episode.mp4"), help="video to write")
    p.add_argument("--workcell", type=Path, metavar="TOML",
                   help="workcell file (default: the paper's; for a .mcap, the recording's own)")  # fmt: skip
    p.add_argument("--size", type=_size, default=None, metavar="WxH", help="frame size")
    p.add_argument("--overwrite", action="store_true", help="replace a file already there")
    p.set_defaults(run=run_replay)
    _add_export_fhp(sub)


def _size(text: str) -> tuple[int, int]:
    width, sep, height = text.lower().partition("x")
    if not sep or not width.isdigit() or not height.isdigit() or not int(width) or not int(height):
        raise argparse.ArgumentTypeError(f"expected WIDTHxHEIGHT such as 640x480, got {text!r}")
    return int(width), int(height)


def _workcell(path: Path | None):
    from forehand.hrc.cell.workcell import Workcell

    return Workcell.from_toml(path) if path else Workcell()


def run_snapshot(args: argparse.Namespace) -> int:
    from forehand.hrc.sim.snapshot import snapshot

    path = snapshot(_workcell(args.workcell), args.out, size=args.size, overwrite=args.overwrite)
    print(f"wrote {path} (overhead | side, each {args.size[0]}x{args.size[1]})")
    return 0


def run_replay(args: argparse.Namespace) -> int:
    if args.episode.suffix.lower() == ".mcap":
        return _replay_recording(args)
    from forehand.hrc.sim.replay import replay_episode

    path = replay_episode(
        args.episode, args.out, _workcell(args.workcell), args.size, overwrite=args.overwrite
    )
    print(f"wrote {path}")
    return 0


def _replay_recording(args: argparse.Namespace) -> int:
    from forehand.hrc.recording.render import render_session

    workcell = _workcell(args.workcell) if args.workcell else None
    path = render_session(
        args.episode, args.out, workcell=workcell, size=args.size, overwrite=args.overwrite
    )
    print(f"wrote {path}")
    return 0


# ---------------------------------------------------------------------------------------------
# export-fhp


def _add_export_fhp(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "export-fhp",
        help="render episodes and export them as an Ego4D FHP dataset",
        description="Simulate the person's hands and the robot, render every frame with the "
        "overhead camera (30 fps, simulation time) and write Ego4D FHP clips and annotations: "
        "contact samples under DIR, planning-loop samples under DIR/loop.",
    )
    p.add_argument("--out", type=Path, required=True, metavar="DIR", help="dataset folder")
    p.add_argument("--episodes", type=int, required=True, metavar="N", help="episodes to make")
    p.add_argument("--seed", type=int, default=0, metavar="S", help="random seed (default 0)")
    p.add_argument("--size", type=_size, default=(320, 240), metavar="WxH", help="frame size")
    p.add_argument("--episode-seconds", type=float, default=20.0, metavar="SECONDS",
                   help="length of each episode (default 20)")  # fmt: skip
    p.add_argument("--workcell", type=Path, metavar="TOML", help="workcell file (default: paper's)")
    p.add_argument("--overwrite", action="store_true", help="replace a dataset already there")
    p.set_defaults(run=run_export_fhp)


def run_export_fhp(args: argparse.Namespace) -> int:
    from forehand.hrc.sim.export import ExportConfig, export_fhp

    width, height = args.size
    config = ExportConfig(width=width, height=height, episode_seconds=args.episode_seconds)
    report = export_fhp(
        args.out,
        args.episodes,
        seed=args.seed,
        workcell=_workcell(args.workcell),
        config=config,
        overwrite=args.overwrite,
    )
    samples = ", ".join(f"{k} {v}" for k, v in report.samples.items())
    loop = ", ".join(f"{k} {v}" for k, v in report.loop_samples.items())
    print(f"wrote {report.out_dir}: {report.episodes} episodes, {report.frames_rendered} frames "
          f"rendered at {report.frames_per_second:.1f} frames/s")  # fmt: skip
    print(f"contact samples: {samples}; loop samples (under loop/): {loop}")
    return 0
