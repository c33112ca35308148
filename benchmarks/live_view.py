"""The live Foxglove view: what a viewer receives, and what serving it costs the loop.

    python benchmarks/live_view.py              # 3 pairs of 15 s runs at 15 fps, 320x240

Renders one simulated 15 s episode at 15 fps (``forehand sim replay``), then runs ``forehand
run`` on it in real time (the capture, perception and forecast threads, the simulated arm on
the wall clock, ``--record``) alternately without and with ``--foxglove``, each run in its own
process; with the view a headless Foxglove client (:mod:`forehand.hrc.live.foxglove_probe`, in
a third process, as a viewer would be) subscribes to every channel before the loop starts.

Measured per run: the loop's step time (the main thread's time between two clock waits:
observe, plan when due, dispatch, supervise; median) and its CPU time (``time.thread_time``:
without the time spent waiting for a core or the GIL), the loop interval and perception medians;
with the view, the messages the client received per channel over those the recording holds
(the same run, so the ratio is the rate ratio) and the view's drop count. The machine is shared
and noisy: the pairs alternate their order and the table gives medians over runs.
Writes ``benchmarks/results/live_view.md``.
"""

from __future__ import annotations

import argparse
import contextlib
import io
import json
import socket
import statistics
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

from _results import parse_args, provenance, write_report

PROBE = """
import json, sys, threading
from forehand.hrc.live.foxglove_probe import probe
got = probe(sys.argv[1], threading.Event(), connect_seconds=120.0)
json.dump({"counts": got.counts()}, open(sys.argv[2], "w"))
"""


def worker(args: argparse.Namespace) -> None:
    """One run (in this process): ``forehand run`` with the step time measured."""
    from forehand.cli.main import main as forehand
    from forehand.hrc.runtime.clock import WallClock

    busy: list[float] = []
    cpu: list[float] = []
    main_thread = threading.get_ident()
    left_wait = [None, None]
    real_wait = WallClock.wait_until

    def timed_wait(self, t: float) -> float:
        if threading.get_ident() == main_thread and left_wait[0] is not None:
            busy.append(time.perf_counter() - left_wait[0])
            cpu.append(time.thread_time() - left_wait[1])
        woke = real_wait(self, t)
        if threading.get_ident() == main_thread:
            left_wait[:] = [time.perf_counter(), time.thread_time()]
        return woke

    WallClock.wait_until = timed_wait
    out = Path(args.out)
    argv = ["run", "--camera", args.video, "--seconds", str(args.seconds), "--record",
            str(out.with_suffix(".mcap")), "--overwrite", "--json"]  # fmt: skip
    probe = None
    if args.worker == "on":
        with socket.socket() as s:
            s.bind(("127.0.0.1", 0))
            port = s.getsockname()[1]
        argv += ["--foxglove", f"127.0.0.1:{port}"]
        probe = subprocess.Popen([sys.executable, "-c", PROBE, f"ws://127.0.0.1:{port}",
                                  str(out.with_suffix(".probe.json"))])  # fmt: skip
    buffer = io.StringIO()
    with contextlib.redirect_stdout(buffer):
        code = forehand(argv)
    if code != 0:
        raise SystemExit(f"forehand run exited {code}")
    summary = json.loads(buffer.getvalue())
    from forehand.hrc.recording.reader import SessionReader

    recorded = {t: info.messages for t, info in SessionReader(out.with_suffix(".mcap"))
                .channels.items()}  # fmt: skip
    result = {"mode": args.worker, "step_ms": [1000 * b for b in busy],
              "step_cpu_ms": [1000 * c for c in cpu], "summary": summary,
              "recorded": recorded}  # fmt: skip
    if probe is not None:
        probe.wait(60)
        result["received"] = json.loads(out.with_suffix(".probe.json").read_text())["counts"]
    out.write_text(json.dumps(result))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--pairs", type=int, default=3, help="runs without and with the view")
    parser.add_argument("--seconds", type=float, default=15.0)
    parser.add_argument("--fps", type=float, default=15.0)
    parser.add_argument("--seed", type=int, default=100)
    parser.add_argument("--worker", choices=("on", "off"), help=argparse.SUPPRESS)
    parser.add_argument("--video", help=argparse.SUPPRESS)
    parser.add_argument("--out", help=argparse.SUPPRESS)
    args = parse_args(parser)
    if args.worker:
        return worker(args)
    meta = provenance(args.allow_dirty)

    from forehand.hrc.cell.workcell import Workcell
    from forehand.hrc.sim.episode import save_episode
    from forehand.hrc.sim.people import generate_episode
    from forehand.hrc.sim.replay import replay_episode

    runs: list[dict] = []
    with tempfile.TemporaryDirectory() as folder:
        folder = Path(folder)
        workcell = Workcell()
        episode = generate_episode(workcell, duration_s=args.seconds, fps=args.fps, rng=args.seed)
        save_episode(folder / "ep.npz", episode)
        video = folder / "ep.mp4"
        replay_episode(folder / "ep.npz", video, workcell, size=(320, 240))
        for pair in range(args.pairs):
            order = ("off", "on") if pair % 2 == 0 else ("on", "off")
            for mode in order:
                out = folder / f"run{len(runs)}.json"
                command = [sys.executable, __file__, "--worker", mode, "--video", str(video),
                           "--seconds", str(args.seconds), "--out", str(out)]  # fmt: skip
                subprocess.run(command, check=True)
                runs.append(json.loads(out.read_text()))
                print(f"pair {pair} {mode}: step median "
                      f"{statistics.median(runs[-1]['step_ms']):.2f} ms", file=sys.stderr)

    body = report(runs, args)
    print(body)
    write_report("live_view", "Live view: a Foxglove client during forehand run", body, meta=meta)


def _stage(summary: dict, stage: str) -> float | None:
    row = next((r for r in summary["latency_ms"] if r["stage"] == stage), None)
    return None if row is None else row["median_ms"]


def report(runs: list[dict], args: argparse.Namespace) -> str:
    lines = [
        f"`forehand run` in real time on a rendered {args.seconds:.0f} s episode (seed "
        f"{args.seed}) at {args.fps:.0f} fps, 320x240, proactive:track, the simulated arm on the "
        f"wall clock, `--record` in every run; {args.pairs} pairs without / with `--foxglove`, "
        "alternating which goes first, each run its own process; with the view one headless "
        "client (another process) subscribed to every channel.",
        "",
        "| run | view | frames | step median (ms) | step p90 (ms) | step CPU median (ms) "
        "| loop interval median (ms) | perception median (ms) "
        "| received / recorded, worst channel | dropped |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for k, run in enumerate(runs):
        steps = sorted(run["step_ms"])
        p90 = steps[int(0.9 * (len(steps) - 1))]
        summary = run["summary"]
        worst, dropped = "-", "-"
        if run["mode"] == "on":
            ratios = {t: run["received"].get(t, 0) / n for t, n in run["recorded"].items() if n}
            topic = min(ratios, key=ratios.get)
            worst = f"{ratios[topic]:.1%} ({topic})"
            dropped = str(summary["live_view"]["dropped"])
        lines.append(
            f"| {k} | {run['mode']} | {summary['frames']} | {statistics.median(steps):.2f} | "
            f"{p90:.2f} | {statistics.median(run['step_cpu_ms']):.2f} | "
            f"{_stage(summary, 'loop_interval'):.1f} | "
            f"{_stage(summary, 'perception'):.1f} | {worst} | {dropped} |"
        )
    medians = {mode: statistics.median(statistics.median(r["step_ms"]) for r in runs
                                       if r["mode"] == mode) for mode in ("off", "on")}  # fmt: skip
    cpu = {mode: statistics.median(statistics.median(r["step_cpu_ms"]) for r in runs
                                   if r["mode"] == mode) for mode in ("off", "on")}  # fmt: skip
    on = [r for r in runs if r["mode"] == "on"]
    per_channel: dict[str, list[float]] = {}
    for run in on:
        for topic, n in run["recorded"].items():
            if n:
                per_channel.setdefault(topic, []).append(run["received"].get(topic, 0) / n)
    lines += [
        "",
        f"Median over runs of the step-time median: without the view {medians['off']:.2f} ms, "
        f"with it {medians['on']:.2f} ms ({medians['on'] / medians['off'] - 1:+.1%}; target: "
        f"within 10 %). The loop thread's CPU time a step: {cpu['off']:.2f} ms without, "
        f"{cpu['on']:.2f} ms with ({cpu['on'] / cpu['off'] - 1:+.1%}); the rest of a step's "
        "time is waiting for a core or the GIL on this shared machine.",
        "",
        "Received / recorded per channel with the view (worst run; target >= 90 %):",
        "",
        "| channel | recorded (last run) | received / recorded, worst run |",
        "|---|---|---|",
    ]
    for topic in sorted(per_channel):
        lines.append(f"| `{topic}` | {on[-1]['recorded'][topic]} | {min(per_channel[topic]):.1%} |")
    return "\n".join(lines)


if __name__ == "__main__":
    main()
