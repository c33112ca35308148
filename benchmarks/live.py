"""The live runtime on rendered episodes: hand tracking against the truth, and stage latencies.

    python benchmarks/live.py                  # 3 held-out episodes of 20 s, 320x240 and 640x480

Renders simulated episodes of the paper's cell (``forehand sim replay``), then

* hand tracking: MediaPipe's models through LiteRT (``CameraHandSource``) on every frame, scored
  against the episode's truth: the share of frames with a hand in view where it was reported
  (recall), the reports with no true hand within 0.15 m (false), the reports given to the wrong
  hand (identity swaps), and the palm-centre error on the table plane (m);
* ``forehand run`` in real time on the first 320x240 episode (the capture, perception and
  forecast threads, the simulated arm on the wall clock): the latency of every stage.

The rendered hands are the simulator's, not real ones: the detector was trained on photographs,
so these rates say how the pipeline behaves, not how well it tracks a person.
Writes ``benchmarks/results/live.md`` and ``live.json``.
"""

from __future__ import annotations

import argparse
import json
import tempfile
import time
from pathlib import Path

import numpy as np
from _results import RESULTS, parse_args, provenance, write_report

NEAR = 0.15  # m: a report this close to a true hand is a detection of it


def track_episode(video: Path, episode, workcell) -> dict:
    """Score the tracker on one rendered episode against its truth."""
    from forehand.hrc.live.frames import open_frames
    from forehand.hrc.perception.camera_hands import mediapipe_hand_source

    source = mediapipe_hand_source(workcell)
    frames = open_frames(str(video))
    present = found = false = swaps = 0
    errors, seconds = [], []
    while (frame := frames.read()) is not None:
        tic = time.perf_counter()
        report = source.process(frame.image, frame.time)
        seconds.append(time.perf_counter() - tic)
        truth = episode.positions[frame.index]
        seen = episode.present[frame.index]
        for h in range(2):
            if seen[h]:
                present += 1
            if not report.visible[h]:
                continue
            distances = [np.linalg.norm(report.positions_m[h, :2] - truth[k, :2]) if seen[k]
                         else np.inf for k in range(2)]  # fmt: skip
            nearest = int(np.argmin(distances))
            if distances[nearest] > NEAR:
                false += 1
                continue
            found += 1
            swaps += nearest != h
            errors.append(distances[nearest])
    frames.close()
    return {"present": present, "found": found, "false": false, "swaps": swaps,
            "errors": errors, "seconds": seconds}  # fmt: skip


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=int, default=3)
    # The tracker's identity settings were tuned on episode seeds 0-2 (development); the
    # default scores it on seeds it never saw.
    parser.add_argument("--first-seed", type=int, default=100, help="held out: 100 on")
    parser.add_argument("--seconds", type=float, default=20.0)
    args = parse_args(parser)
    meta = provenance(args.allow_dirty)

    from forehand.cli.main import main as forehand
    from forehand.hrc.cell.workcell import Workcell
    from forehand.hrc.sim.episode import save_episode
    from forehand.hrc.sim.people import generate_episode
    from forehand.hrc.sim.replay import replay_episode

    workcell = Workcell()
    rows, result = [], {"tracking": {}, "live": {}}
    with tempfile.TemporaryDirectory() as folder:
        folder = Path(folder)
        videos = {}
        for size in ((320, 240), (640, 480)):
            total: dict = {"present": 0, "found": 0, "false": 0, "swaps": 0, "errors": [],
                           "seconds": []}  # fmt: skip
            for seed in range(args.first_seed, args.first_seed + args.episodes):
                episode = generate_episode(workcell, duration_s=args.seconds, fps=15.0, rng=seed)
                save_episode(folder / f"ep{seed}.npz", episode, overwrite=True)
                video = folder / f"ep{seed}_{size[0]}.mp4"
                replay_episode(folder / f"ep{seed}.npz", video, workcell, size=size)
                videos[(seed, size)] = video
                score = track_episode(video, episode, workcell.__class__(
                    workcell.table, workcell.workpieces, workcell.robot,
                    _camera(workcell, size)))  # fmt: skip
                for key in total:
                    total[key] += score[key]
            errors, seconds = np.array(total["errors"]), np.array(total["seconds"]) * 1000
            row = {
                "size": f"{size[0]}x{size[1]}",
                "recall": total["found"] / max(1, total["present"]),
                "false_per_100_frames": 100 * total["false"] / max(1, len(seconds)),
                "swaps": total["swaps"] / max(1, total["found"]),
                "median_error_m": float(np.median(errors)) if errors.size else None,
                "p90_error_m": float(np.percentile(errors, 90)) if errors.size else None,
                "median_ms": float(np.median(seconds)), "p90_ms": float(np.percentile(seconds, 90)),
            }  # fmt: skip
            rows.append(row)
            result["tracking"][row["size"]] = row
        out = folder / "live.mcap"
        summary_file = folder / "summary.json"
        import contextlib
        import io

        buffer = io.StringIO()
        with contextlib.redirect_stdout(buffer):
            forehand(["run", "--camera", str(videos[(args.first_seed, (320, 240))]), "--seconds",
                      str(args.seconds), "--record", str(out), "--json"])  # fmt: skip
        summary = json.loads(buffer.getvalue())
        summary_file.write_text(json.dumps(summary))
        result["live"] = summary

    lines = [
        f"Hand tracking on {args.episodes} rendered episodes, seeds {args.first_seed}-"
        f"{args.first_seed + args.episodes - 1} (held out: the identity settings were tuned on "
        "seeds 0-2; the simulator's hands, not photographs):",
        "",
        "| frame | recall | false / 100 frames | identity swaps | median error (m) | p90 error (m) "
        "| detector median (ms) | p90 (ms) |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        lines.append(
            f"| {r['size']} | {r['recall']:.1%} | {r['false_per_100_frames']:.1f} | "
            f"{r['swaps']:.1%} | {_m(r['median_error_m'])} | {_m(r['p90_error_m'])} | "
            f"{r['median_ms']:.1f} | {r['p90_ms']:.1f} |"
        )
    live = result["live"]
    lines += [
        "", f"`forehand run` in real time, {args.seconds:.0f} s, 320x240 at 15 fps, "
        f"proactive:track, simulated arm on the wall clock: {live['frames']} frames "
        f"({live['frames_skipped']} skipped), {live['forecasts']} forecasts, {live['plans']} "
        f"plans, {live['skipped_steps']} loop steps skipped.", "",
        "| stage | count | median (ms) | p90 (ms) | max (ms) |", "|---|---|---|---|---|",
    ]  # fmt: skip
    for s in live["latency_ms"]:
        lines.append(f"| {s['stage']} | {s['count']} | {s['median_ms']:.1f} | {s['p90_ms']:.1f} "
                     f"| {s['max_ms']:.1f} |")  # fmt: skip
    body = "\n".join(lines)
    print(body)
    RESULTS.mkdir(parents=True, exist_ok=True)
    (RESULTS / "live.json").write_text(json.dumps({"meta": meta, **result}, indent=2))
    write_report("live", "Live runtime: hand tracking and stage latencies", body, meta=meta)


def _camera(workcell, size):
    from dataclasses import replace

    return replace(workcell.camera, width=size[0], height=size[1])


def _m(value) -> str:
    return "-" if value is None else f"{value:.3f}"


if __name__ == "__main__":
    main()
