"""``forehand run``: the collaboration loop live, over a camera, a hand detector and a robot."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

HANDS = ("mediapipe", "recorded")


def add_parser(commands: argparse._SubParsersAction) -> None:
    p = commands.add_parser(
        "run",
        help="run the loop live: camera -> hands -> forecast -> plan -> robot, supervised",
        description=(
            "The simulation's collaboration loop over real interfaces in wall-clock time: a "
            "capture thread, hand tracking at camera rate, forecasts at >= 1 Hz with a replan "
            "on each, the safety supervisor every frame, stage latencies logged. Ctrl-C or an "
            "error stops the arm first, then closes the recording. forehand's supervisor is "
            "NOT a safety function: the cell's safety comes from the robot's certified safety "
            "configuration."
        ),
    )
    p.add_argument("--workcell", type=Path, metavar="TOML",
                   help="the cell (calibrated with forehand calibrate); default: the paper's")  # fmt: skip
    p.add_argument("--camera", required=True, metavar="SRC",
                   help="0 | /dev/videoN | rtsp://... | file.mp4 | session.mcap")  # fmt: skip
    p.add_argument("--robot", default="sim", metavar="ROBOT",
                   help="sim (the simulated UR10e) or ur://HOST (a UR over RTDE); default sim")  # fmt: skip
    p.add_argument("--dry-run", action="store_true",
                   help="with ur://HOST: read the arm, log every command it would send, send none "
                        "(a simulated arm executes them)")  # fmt: skip
    p.add_argument("--planner", default="proactive:track", metavar="SPEC",
                   help="static, reactive or proactive:track (default) / proactive:CKPT.pt")  # fmt: skip
    p.add_argument("--hands", choices=HANDS, default=None,
                   help="hand tracking: mediapipe (default for cameras and files) or recorded "
                        "(replay a session's reports; default for .mcap)")  # fmt: skip
    p.add_argument("--safety", default=None, metavar="MODE",
                   help="safety mode: pfl, ssm or strict (default: the workcell's [safety] mode)")
    p.add_argument("--record", type=Path, metavar="MCAP", help="record the session to this file")
    p.add_argument("--overwrite", action="store_true", help="replace a recording already there")
    p.add_argument("--seconds", type=float, default=120.0, metavar="S",
                   help="stop after S seconds (default 120)")  # fmt: skip
    p.add_argument("--fast", action="store_true",
                   help="a file or recording as fast as it decodes, on its own times, with the "
                        "simulated robot (reproducible)")  # fmt: skip
    p.add_argument("--json", action="store_true", help="print the summary as JSON")
    p.add_argument("--foxglove", metavar="[HOST:]PORT",
                   help="serve the session's channels live over the Foxglove WebSocket protocol "
                        "(host default 127.0.0.1; 0.0.0.0:PORT for other machines); layout: "
                        "configs/foxglove_layout.json")  # fmt: skip
    p.set_defaults(run=_run)


def _run(args: argparse.Namespace) -> int:
    from forehand.hrc.cell.safety_mode import parse_mode
    from forehand.hrc.cell.workcell import Workcell
    from forehand.hrc.live.frames import open_frames
    from forehand.hrc.live.runtime import LiveConfig, run_live
    from forehand.hrc.runtime.clock import WallClock
    from forehand.hrc.safety.modes import with_safety_mode

    mode = None if args.safety is None else parse_mode(args.safety)  # before anything is written
    workcell = Workcell.from_toml(args.workcell) if args.workcell else Workcell()
    workcell = with_safety_mode(workcell, mode)
    config = LiveConfig(seconds=args.seconds, realtime=not args.fast)
    if args.record is not None and args.record.exists() and not args.overwrite:
        raise FileExistsError(f"{args.record}: a recording is already there (--overwrite "
                              "replaces it)")  # fmt: skip
    if args.foxglove is not None:
        from forehand.hrc.live.foxglove_view import parse_address

        address = parse_address(args.foxglove)  # a bad HOST:PORT before anything opens
    camera = str(args.camera)
    is_recording = camera.lower().endswith(".mcap")
    hands_kind = args.hands or ("recorded" if is_recording else "mediapipe")
    if hands_kind == "recorded" and not is_recording:
        raise ValueError("--hands recorded needs --camera session.mcap")
    if args.fast and args.robot != "sim":
        raise ValueError("--fast runs on the frames' own times: it needs --robot sim")
    if args.dry_run and args.robot == "sim":
        print("note: --dry-run with the simulated robot changes nothing", file=sys.stderr)

    frames = open_frames(camera)
    try:
        if frames.live and args.fast:
            raise ValueError(f"--fast needs a file or a recording, not the camera {camera!r}")
        hands = _hands(hands_kind, camera, workcell)
        if args.fast:
            from forehand.hrc.arm.robot import SimulatedUR10e
            from forehand.hrc.runtime.clock import SimulatedClock

            robot = SimulatedUR10e(workcell)
            clock = SimulatedClock(robot)
        else:
            clock = WallClock.from_now()
            robot = _robot(args, workcell, clock)
    except BaseException:
        frames.close()
        raise
    view = None
    if args.foxglove is not None:  # before the recording: a port in use leaves nothing behind
        from forehand.hrc.live.foxglove_view import start_view

        view = start_view(address, on_error=frames.close)
    recorder = None
    if args.record is not None:
        from forehand.hrc.recording.writer import SessionRecorder

        try:
            recorder = SessionRecorder(
                args.record, workcell, overwrite=args.overwrite,
                metadata={"camera": camera, "robot": args.robot, "planner": args.planner,
                          "hands": hands_kind, "fast": str(bool(args.fast)),
                          "dry_run": str(bool(args.dry_run)), "fps": repr(float(frames.fps))},
            )  # fmt: skip
        except BaseException:
            if view is not None:
                view.close()
            raise
    if view is not None:
        from forehand.hrc.live.foxglove_view import publish_to

        recorder = publish_to(view, recorder, workcell)
        print(f"live view: {view.url} (Foxglove: open connection, Foxglove WebSocket)",
              file=sys.stderr)  # fmt: skip
    print(f"forehand run: {args.planner} on {camera} ({frames.fps:.1f} fps), robot "
          f"{args.robot}{' (dry run)' if args.dry_run else ''}; Ctrl-C stops the arm",
          file=sys.stderr)  # fmt: skip
    run = run_live(workcell, frames, hands, robot, args.planner, config, recorder=recorder,
                   clock=clock, say=lambda text: print(text, file=sys.stderr))  # fmt: skip
    summary = _summary(run, args)
    if view is not None:
        summary["live_view"] = {"url": view.url, **view.counts.summary()}
    if args.json:
        print(json.dumps(summary, indent=2))
    else:
        print(_text(summary, run))
    if run.interrupted:
        return 130
    # a camera (not a file) whose stream ended before the work was done: the run did not finish
    return 1 if run.camera_ended and frames.live else 0


def _hands(kind: str, camera: str, workcell):
    if kind == "recorded":
        from forehand.hrc.live.recorded_hands import RecordedHands

        return RecordedHands.from_recording(camera)
    from forehand.hrc.perception.camera_hands import mediapipe_hand_source

    return mediapipe_hand_source(workcell)


def _robot(args, workcell, clock):
    if args.robot == "sim":
        from forehand.hrc.live.wall_robot import WallClockSimulatedRobot

        return WallClockSimulatedRobot(workcell, clock.now)
    if not args.robot.startswith("ur://"):
        raise ValueError(f"--robot {args.robot!r}: expected sim or ur://HOST")
    host = args.robot[len("ur://") :].rstrip("/")
    if args.dry_run:
        from forehand.hrc.arm.dry_run import make_dry_run_robot

        return make_dry_run_robot(host, workcell, clock=clock.now,
                                  log=lambda text: print(f"dry run: {text}", file=sys.stderr))  # fmt: skip
    from forehand.hrc.arm.robot import make_robot

    return make_robot(args.robot, workcell, clock=clock.now)  # stamps on the session clock


def _summary(run, args) -> dict:
    log = run.log
    return {
        "planner": args.planner,
        "camera": str(args.camera),
        "robot": args.robot,
        "finished": bool(log is not None and log.finished),
        "interrupted": run.interrupted,
        "seconds": None if log is None or not len(log.times) else float(log.times[-1]),
        "visits": [v.workpiece for v in run.visits],
        "makespan": None if log is None or log.makespan != log.makespan else float(log.makespan),
        "frames": run.frames,
        "frames_skipped": run.frames_skipped,
        "forecasts": run.forecasts,
        "plans": run.plans,
        "safety_stops": None if log is None else int(log.safety_stops),
        "paused_seconds": None if log is None else float(log.paused_seconds),
        "skipped_steps": None if log is None else int(log.skipped_steps),
        "late_steps": run.late_steps,
        "warm_up_seconds": run.warm_up_seconds,
        "camera_ended": run.camera_ended,
        "stalls": run.stalls,
        "stalled_seconds": run.stalled_seconds,
        "fallback": run.fallback or None,
        "warnings": list(run.warnings),
        "latency_ms": run.latency.summary(),
        "record": None if args.record is None else str(args.record),
    }


def _text(summary: dict, run) -> str:
    lines = [
        f"finished: {summary['finished']}   visits: {summary['visits']}   makespan: "
        f"{summary['makespan'] if summary['makespan'] is None else round(summary['makespan'], 2)} s",
        f"frames: {summary['frames']} ({summary['frames_skipped']} skipped)   forecasts: "
        f"{summary['forecasts']}   plans: {summary['plans']}   safety stops: "
        f"{summary['safety_stops']}   loop steps skipped: {summary['skipped_steps']}, late: "
        f"{summary['late_steps']}",
    ]
    if summary["stalls"]:
        lines.append(f"perception stalls: {summary['stalls']} (arm held "
                     f"{summary['stalled_seconds']:.1f} s)")  # fmt: skip
    if summary["fallback"]:
        lines.append(f"fallback: {summary['fallback']}")
    lines += ["", run.latency.table()]
    if summary["record"]:
        lines += ["", f"recorded: {summary['record']}"]
    if summary.get("live_view"):
        view = summary["live_view"]
        lines += [f"live view: {view['sent']} messages sent to {view['clients']} client(s), "
                  f"{view['dropped']} dropped"]  # fmt: skip
    return "\n".join(lines)
